//! PNG / SVG pictures of the analyses with `plotters` (the paper's Figures 7,
//! 8, 9, 10 and 11). The output format follows the file extension (`.png`
//! or `.svg`).
//!
//! Text needs a TrueType font, loaded at run time (no fontconfig): the file
//! named by `$ARMANGLE_FONT`, else [`DEFAULT_FONT`]. [`init_font`] registers
//! it once per process; every plot function calls it.

use super::path::{LimitCurve, PathEnd, PathMap, TrackedPath};
use super::placement::{OverallBest, Placement};
use super::stats::{BivariateHistogram, LocalOptimaDistribution, SamplingComparison};
use crate::kinematics::admissible::admissible_set;
use crate::kinematics::reference::chain;
use crate::kinematics::sweep::{sweep, PeakKind};
use crate::kinematics::{
    AdmissibleSet, Branch, Joints, NullSpaceCoeffs, Peak, RobotModel, SweepGrid, SweepResult,
    TaskParams,
};
use core::f64::consts::PI;
use nalgebra::Vector3;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use std::path::Path;
use std::sync::OnceLock;

/// The font used when `$ARMANGLE_FONT` is not set.
pub const DEFAULT_FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

static FONT: OnceLock<Result<(), String>> = OnceLock::new();

/// Loads the TTF named by `$ARMANGLE_FONT` (else [`DEFAULT_FONT`]) and
/// registers it as "sans-serif" (and "serif", "monospace"). Idempotent; the
/// error says which file was tried and how to choose another.
pub fn init_font() -> Result<(), String> {
    FONT.get_or_init(|| {
        let path = std::env::var("ARMANGLE_FONT").unwrap_or_else(|_| DEFAULT_FONT.to_string());
        let bytes = std::fs::read(&path).map_err(|e| {
            format!(
                "cannot read font '{path}' ({e}); set ARMANGLE_FONT to a .ttf file \
                 (e.g. apt-get install fonts-dejavu-core)"
            )
        })?;
        // Registered fonts must live for the whole process.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        for name in ["sans-serif", "serif", "monospace"] {
            plotters::style::register_font(name, FontStyle::Normal, bytes)
                .map_err(|_| format!("'{path}' is not a usable TrueType font"))?;
        }
        Ok(())
    })
    .clone()
}

fn e2s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Renders with `$draw(&root)` on a PNG or SVG backend chosen by the
/// extension of `$path`.
macro_rules! render {
    ($path:expr, $size:expr, $draw:expr) => {{
        init_font()?;
        let path: &Path = $path;
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
        {
            Some(e) if e == "png" => {
                let root = BitMapBackend::new(path, $size).into_drawing_area();
                root.fill(&WHITE).map_err(e2s)?;
                $draw(&root)?;
                root.present()
                    .map_err(|e| format!("writing {}: {e}", path.display()))?;
            }
            Some(e) if e == "svg" => {
                let root = SVGBackend::new(path, $size).into_drawing_area();
                root.fill(&WHITE).map_err(e2s)?;
                $draw(&root)?;
                root.present()
                    .map_err(|e| format!("writing {}: {e}", path.display()))?;
            }
            _ => {
                return Err(format!(
                    "output '{}' must end in .png or .svg",
                    path.display()
                ))
            }
        }
        Ok(())
    }};
}

/// Checks an output name before any work is done.
pub fn check_output(path: &Path) -> Result<(), String> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
    {
        Some(e) if e == "png" || e == "svg" => Ok(()),
        _ => Err(format!(
            "output '{}' must end in .png or .svg",
            path.display()
        )),
    }
}

/// `A3-`, `A5+` (the `JointBound` label), or "" for no bound.
fn bound_label(b: Option<crate::kinematics::JointBound>) -> String {
    b.map(|b| b.to_string()).unwrap_or_default()
}

// ---------------------------------------------------------------- profile

/// μ(λ) of one pose with its admissible set and peaks (Figure 10).
#[derive(Clone, Debug)]
pub struct ProfileData {
    /// Title line.
    pub title: String,
    /// λ grid \[rad\], from −π.
    pub lambda_rad: Vec<f64>,
    /// μ on the grid, joint limits ignored.
    pub mu: Vec<f64>,
    /// The admissible set.
    pub set: AdmissibleSet,
    /// The local maxima inside the admissible set.
    pub peaks: Vec<Peak>,
    /// Index of the global one in `peaks`.
    pub global: Option<usize>,
}

/// Sweeps pose p on `branch` (grid `step_rad`, limits less `margin_rad`).
pub fn profile_data(
    robot: &RobotModel,
    p: &TaskParams,
    branch: Branch,
    margin_rad: f64,
    step_rad: f64,
    title: String,
) -> Result<ProfileData, String> {
    let grid = SweepGrid::new(step_rad).map_err(|_| {
        format!(
            "grid step {}° must divide 360° into 4..1440 steps",
            step_rad.to_degrees()
        )
    })?;
    let coeffs = NullSpaceCoeffs::new(robot, p).map_err(e2s)?;
    let set = admissible_set(robot, p, branch, margin_rad).map_err(e2s)?;
    let mut res = Box::<SweepResult>::default();
    sweep(&coeffs, &set, &grid, &mut res);
    let n = grid.len();
    let lambda_rad: Vec<f64> = (0..=n)
        .map(|k| -PI + 2.0 * PI * k as f64 / n as f64)
        .collect();
    let mu = lambda_rad.iter().map(|&l| coeffs.mu_at(l)).collect();
    Ok(ProfileData {
        title,
        lambda_rad,
        mu,
        set,
        peaks: res.peaks().to_vec(),
        global: res.global.map(|g| g as usize),
    })
}

/// The inadmissible λ ranges \[deg\] within [−180, 180] of a set, each with
/// the labels of the joints bounding it (left end, right end).
pub fn inadmissible_ranges_deg(set: &AdmissibleSet) -> Vec<(f64, f64, String, String)> {
    let iv = set.intervals();
    if iv.is_empty() {
        return vec![(-180.0, 180.0, String::new(), String::new())];
    }
    if iv.len() == 1 && iv[0].is_full_circle() {
        return vec![];
    }
    let mut out = Vec::new();
    for k in 0..iv.len() {
        let a = iv[k];
        let b = iv[(k + 1) % iv.len()];
        let lo = a.hi_rad.to_degrees();
        let mut hi = b.lo_rad.to_degrees();
        while hi < lo {
            hi += 360.0;
        }
        let (l1, l2) = (bound_label(a.hi_bound), bound_label(b.lo_bound));
        // Split at ±180° into pieces within [−180, 180].
        let mut x = lo;
        while x >= 180.0 {
            x -= 360.0;
        }
        let (mut s, mut e) = (x, x + (hi - lo));
        if e > 180.0 {
            out.push((s, 180.0, l1.clone(), String::new()));
            s = -180.0;
            e -= 360.0;
            out.push((s, e, String::new(), l2));
        } else {
            out.push((s, e, l1, l2));
        }
    }
    out
}

/// Figure 10: μ(λ), inadmissible ranges shaded and labelled by their
/// bounding joints, local maxima marked, the global one highlighted.
pub fn plot_profile(out: &Path, d: &ProfileData) -> Result<(), String> {
    render!(out, (1000, 600), |root: &DrawingArea<_, Shift>| {
        draw_profile(root, d)
    })
}

fn draw_profile<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: &ProfileData,
) -> Result<(), String> {
    let mu_max =
        d.mu.iter()
            .copied()
            .filter(|m| m.is_finite())
            .fold(1e-9, f64::max)
            * 1.12;
    let mut chart = ChartBuilder::on(root)
        .caption(&d.title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(-180f64..180f64, 0f64..mu_max)
        .map_err(e2s)?;
    chart
        .configure_mesh()
        .x_desc("arm angle λ [°]")
        .y_desc("manipulability μ")
        .x_labels(13)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(e2s)?;
    draw_inadmissible(&mut chart, &d.set, mu_max)?;
    let pts: Vec<(f64, f64)> = d
        .lambda_rad
        .iter()
        .zip(&d.mu)
        .map(|(l, m)| (l.to_degrees(), *m))
        .collect();
    chart
        .draw_series(LineSeries::new(pts, BLUE.stroke_width(2)))
        .map_err(e2s)?
        .label("μ(λ)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    draw_peaks(&mut chart, d, mu_max)?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(e2s)?;
    Ok(())
}

/// The cartesian λ \[°\] × μ and s × λ \[°\] charts of the profile and path plots.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Shades the inadmissible λ ranges of `set`, each labelled by its bounding
/// joints.
fn draw_inadmissible<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    set: &AdmissibleSet,
    mu_max: f64,
) -> Result<(), String> {
    let shade = RGBColor(230, 80, 60).mix(0.22);
    for (lo, hi, l1, l2) in inadmissible_ranges_deg(set) {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(lo, 0.0), (hi, mu_max)],
                shade.filled(),
            )))
            .map_err(e2s)?;
        let label = match (l1.is_empty(), l2.is_empty()) {
            (false, false) if l1 == l2 => l1,
            (false, false) => format!("{l1}/{l2}"),
            (false, true) => l1,
            (true, false) => l2,
            _ => "limits".into(),
        };
        let x = if hi - lo < 25.0 {
            lo
        } else {
            0.5 * (lo + hi) - 6.0
        };
        chart
            .draw_series(std::iter::once(Text::new(
                label,
                (x, mu_max * 0.96),
                ("sans-serif", 15).into_font().color(&RGBColor(170, 30, 20)),
            )))
            .map_err(e2s)?;
    }
    Ok(())
}

/// Marks the local maxima of the profile, the global one highlighted and
/// labelled.
fn draw_peaks<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    d: &ProfileData,
    mu_max: f64,
) -> Result<(), String> {
    let wrap = |l: f64| {
        let mut x = l.to_degrees();
        while x > 180.0 {
            x -= 360.0;
        }
        while x < -180.0 {
            x += 360.0;
        }
        x
    };
    chart
        .draw_series(
            d.peaks
                .iter()
                .enumerate()
                .filter(|(i, _)| Some(*i) != d.global)
                .map(|(_, p)| {
                    let style = if p.kind == PeakKind::Interior {
                        BLACK.filled()
                    } else {
                        BLACK.stroke_width(2)
                    };
                    Circle::new((wrap(p.lambda_rad), p.mu), 5, style)
                }),
        )
        .map_err(e2s)?
        .label("local maximum")
        .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.filled()));
    if let Some(g) = d.global.and_then(|g| d.peaks.get(g)) {
        let (x, y) = (wrap(g.lambda_rad), g.mu);
        chart
            .draw_series([EmptyElement::at((x, y)) + Circle::new((0, 0), 9, RED.filled())])
            .map_err(e2s)?
            .label("global maximum")
            .legend(|(x, y)| Circle::new((x + 10, y), 6, RED.filled()));
        chart
            .draw_series(std::iter::once(Text::new(
                format!("λ* = {x:.1}°, μ = {y:.4}"),
                // left of the point when it sits in the right third, so the label stays inside
                (if x > 60.0 { x - 75.0 } else { x + 3.0 }, y + mu_max * 0.03),
                ("sans-serif", 15).into_font().color(&RED),
            )))
            .map_err(e2s)?;
    }
    Ok(())
}

// ---------------------------------------------------------------- path map

fn viridis(v: f64) -> RGBColor {
    ViridisRGB::get_color(v.clamp(0.0, 1.0))
}

/// Figure 11(b): the heat map μ(s, λ) (inadmissible cells dimmed), the
/// joint-limit boundaries labelled by joint, and the tracked paths.
pub fn plot_path(
    out: &Path,
    title: &str,
    map: &PathMap,
    curves: &[LimitCurve],
    paths: &[TrackedPath],
) -> Result<(), String> {
    render!(out, (1100, 700), |root: &DrawingArea<_, Shift>| draw_path(
        root, title, map, curves, paths
    ))
}

fn draw_path<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    map: &PathMap,
    curves: &[LimitCurve],
    paths: &[TrackedPath],
) -> Result<(), String> {
    let (main, bar) = root.split_horizontally(root.dim_in_pixel().0.saturating_sub(110));
    let mut chart = ChartBuilder::on(&main)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..1f64, -180f64..180f64)
        .map_err(e2s)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("path parameter s")
        .y_desc("arm angle λ [°]")
        .y_labels(13)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(e2s)?;
    let mu_max = map.mu_max().max(1e-12);
    chart.draw_series(map_cells(map, mu_max)).map_err(e2s)?;
    draw_limit_curves(&mut chart, curves)?;
    draw_tracked_paths(&mut chart, paths)?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(e2s)?;
    draw_colorbar(&bar, 0.0, mu_max, "μ")
}

/// The heat map of μ(s, λ): one cell per map sample, coloured by μ / `mu_max`
/// (grey where μ is undefined), dimmed where the λ is inadmissible.
fn map_cells(map: &PathMap, mu_max: f64) -> Vec<Rectangle<(f64, f64)>> {
    let (ns, nl) = (map.config.n_s, map.config.n_lambda);
    let ds = 1.0 / (ns - 1) as f64;
    let dl = 360.0 / (nl - 1) as f64;
    let mut cells = Vec::with_capacity(ns * nl);
    for i in 0..ns {
        for k in 0..nl {
            let m = map.mu_at(i, k);
            let c = if m.is_finite() {
                viridis(m / mu_max)
            } else {
                RGBColor(128, 128, 128)
            };
            let c = if map.admissible[i * nl + k] {
                c.to_rgba()
            } else {
                // dim toward white: the region the elbow cannot pass
                RGBColor(
                    ((c.0 as u16 + 255) / 2) as u8,
                    ((c.1 as u16 + 255) / 2) as u8,
                    ((c.2 as u16 + 255) / 2) as u8,
                )
                .to_rgba()
            };
            let s0 = (map.s[i] - 0.5 * ds).max(0.0);
            let s1 = (map.s[i] + 0.5 * ds).min(1.0);
            let l = map.lambda_rad[k].to_degrees();
            let (l0, l1) = ((l - 0.5 * dl).max(-180.0), (l + 0.5 * dl).min(180.0));
            cells.push(Rectangle::new([(s0, l0), (s1, l1)], c.filled()));
        }
    }
    cells
}

/// Draws the joint-limit curves λ(s, q_max), each labelled by its joint.
fn draw_limit_curves<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    curves: &[LimitCurve],
) -> Result<(), String> {
    let red = RGBColor(220, 20, 20);
    let mut labelled = false;
    for c in curves {
        let pts: Vec<(f64, f64)> = c.points.iter().map(|&(s, l)| (s, l.to_degrees())).collect();
        let series = chart
            .draw_series(LineSeries::new(pts.clone(), red.stroke_width(2)))
            .map_err(e2s)?;
        if !labelled {
            series
                .label("joint limit λ(s, q_max)")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], red.stroke_width(2))
                });
            labelled = true;
        }
        if let Some(&(s, l)) = pts.get(pts.len() / 2) {
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("A{}", c.joint),
                    (s, l + 3.0),
                    ("sans-serif", 17).into_font().color(&red),
                )))
                .map_err(e2s)?;
        }
    }
    Ok(())
}

/// Draws the tracked paths (broken where λ wraps across ±180°) with their
/// mean μ and how they ended, and marks their ends.
fn draw_tracked_paths<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    paths: &[TrackedPath],
) -> Result<(), String> {
    let styles = [
        RGBColor(30, 90, 255),
        RGBColor(255, 140, 0),
        RGBColor(255, 255, 255),
    ];
    // Later paths underneath: the first (local optimization) stays visible.
    for (pi, p) in paths.iter().enumerate().rev() {
        let col = styles[pi % styles.len()];
        let width = if pi == 0 { 4 } else { 2 };
        // Break the polyline where λ wraps across ±180°.
        let mut segs: Vec<Vec<(f64, f64)>> = vec![vec![]];
        for w in p.points.iter() {
            let pt = (w.0, w.1.to_degrees());
            if let Some(last) = segs.last().and_then(|s| s.last()) {
                if (last.1 - pt.1).abs() > 180.0 {
                    segs.push(vec![]);
                }
            }
            if let Some(s) = segs.last_mut() {
                s.push(pt);
            }
        }
        for (si, seg) in segs.into_iter().enumerate() {
            let series = chart
                .draw_series(LineSeries::new(seg, col.stroke_width(width)))
                .map_err(e2s)?;
            if si == 0 {
                let end = match p.end {
                    PathEnd::Completed => String::new(),
                    PathEnd::JointLimit { s, joint, .. } => {
                        format!(" (stops at the A{joint} limit, s = {s:.2})")
                    }
                    PathEnd::NoAdmissible { s } => format!(" (stops, s = {s:.2})"),
                };
                series
                    .label(format!("{}: mean μ {:.4}{}", p.rule, p.mean_mu, end))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(width))
                    });
            }
        }
        let marks: Vec<_> = [p.points.first(), p.points.last()]
            .into_iter()
            .flatten()
            .map(|w| Circle::new((w.0, w.1.to_degrees()), 7, col.stroke_width(2)))
            .collect();
        chart.draw_series(marks).map_err(e2s)?;
    }
    Ok(())
}

fn draw_colorbar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lo: f64,
    hi: f64,
    desc: &str,
) -> Result<(), String> {
    let mut cb = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(45)
        .margin_right(10)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..1f64, lo..hi)
        .map_err(e2s)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(desc)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(e2s)?;
    let n = 100;
    cb.draw_series((0..n).map(|i| {
        let a = lo + (hi - lo) * i as f64 / n as f64;
        let b = lo + (hi - lo) * (i + 1) as f64 / n as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            viridis((i as f64 + 0.5) / n as f64).filled(),
        )
    }))
    .map_err(e2s)?;
    Ok(())
}

// ---------------------------------------------------------------- stats

/// Figure 7: the CDFs of normalized μ of the three strategies.
pub fn plot_cdf(out: &Path, c: &SamplingComparison) -> Result<(), String> {
    render!(out, (900, 600), |root: &DrawingArea<_, Shift>| draw_cdf(
        root, c
    ))
}

fn draw_cdf<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    c: &SamplingComparison,
) -> Result<(), String> {
    let mut chart = ChartBuilder::on(root)
        .caption(
            "CDF of normalized manipulability (Fig. 7)",
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..1f64, 0f64..1f64)
        .map_err(e2s)?;
    chart
        .configure_mesh()
        .x_desc(format!(
            "μ / μ_max  (μ_max = {:.4}, max encountered)",
            c.normalizer
        ))
        .y_desc("P(μ/μ_max ≤ x)")
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(e2s)?;
    let cols = [
        RGBColor(200, 30, 30),
        RGBColor(30, 140, 30),
        RGBColor(30, 60, 220),
    ];
    for (s, col) in c.strategies.iter().zip(cols) {
        let pts: Vec<(f64, f64)> = c.cdf_x.iter().copied().zip(s.cdf.iter().copied()).collect();
        chart
            .draw_series(LineSeries::new(pts, col.stroke_width(2)))
            .map_err(e2s)?
            .label(format!(
                "{}: mean {:.1} % (paper {:.0} %)",
                s.strategy.label(),
                s.mean_normalized_percent,
                s.paper_mean_percent
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(e2s)?;
    Ok(())
}

/// Figure 8: one column-normalized bivariate histogram per parameter.
pub fn plot_histograms(out: &Path, hists: &[BivariateHistogram]) -> Result<(), String> {
    render!(out, (1500, 900), |root: &DrawingArea<_, Shift>| {
        draw_histograms(root, hists)
    })
}

fn draw_histograms<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    hists: &[BivariateHistogram],
) -> Result<(), String> {
    let root = root
        .titled(
            "μ against each parameter, columns normalized (Fig. 8)",
            ("sans-serif", 24),
        )
        .map_err(e2s)?;
    let areas = root.split_evenly((2, 3));
    for (h, area) in hists.iter().zip(areas.iter()) {
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(h.x_range[0]..h.x_range[1], h.mu_range[0]..h.mu_range[1])
            .map_err(e2s)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(format!("{} [{}]", h.parameter, h.unit))
            .y_desc("μ")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(e2s)?;
        let (wx, wy) = (
            (h.x_range[1] - h.x_range[0]) / h.nx as f64,
            (h.mu_range[1] - h.mu_range[0]) / h.ny as f64,
        );
        chart
            .draw_series((0..h.nx).flat_map(|ix| {
                (0..h.ny).map(move |iy| {
                    let v = h.column_normalized[ix * h.ny + iy];
                    let x0 = h.x_range[0] + ix as f64 * wx;
                    let y0 = h.mu_range[0] + iy as f64 * wy;
                    Rectangle::new([(x0, y0), (x0 + wx, y0 + wy)], viridis(v).filled())
                })
            }))
            .map_err(e2s)?;
    }
    if let Some(area) = areas.get(5) {
        let (bar, _) = area.split_horizontally(150);
        draw_colorbar(&bar, 0.0, 1.0, "fraction of column maximum")?;
    }
    Ok(())
}

/// Table 1 as a bar chart: the share of poses with k local optima.
pub fn plot_local_optima(out: &Path, d: &LocalOptimaDistribution) -> Result<(), String> {
    render!(out, (800, 500), |root: &DrawingArea<_, Shift>| {
        draw_local_optima(root, d)
    })
}

fn draw_local_optima<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: &LocalOptimaDistribution,
) -> Result<(), String> {
    let top = d.percent.iter().copied().fold(45.0, f64::max) * 1.1;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("Local optima of μ(λ) per pose (Table 1, {} poses)", d.n),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(0.5f64..6.5f64, 0f64..top)
        .map_err(e2s)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_desc("number of local optima")
        .y_desc("poses [%]")
        .x_labels(6)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(e2s)?;
    chart
        .draw_series((1..=6).map(|k| {
            let v = d.percent.get(k).copied().unwrap_or(0.0);
            Rectangle::new(
                [(k as f64 - 0.35, 0.0), (k as f64, v)],
                BLUE.mix(0.7).filled(),
            )
        }))
        .map_err(e2s)?
        .label("this run")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], BLUE.mix(0.7).filled()));
    chart
        .draw_series(d.paper_percent_1_to_4.iter().enumerate().map(|(i, &v)| {
            let k = (i + 1) as f64;
            Rectangle::new([(k, 0.0), (k + 0.35, v)], RGBColor(150, 150, 150).filled())
        }))
        .map_err(e2s)?
        .label("paper")
        .legend(|(x, y)| {
            Rectangle::new(
                [(x, y - 5), (x + 15, y + 5)],
                RGBColor(150, 150, 150).filled(),
            )
        });
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(e2s)?;
    Ok(())
}

// ---------------------------------------------------------------- placement

/// The arm's joint points in the base frame [m]: base, shoulder, elbow,
/// wrist, flange, TCP.
fn arm_points(robot: &RobotModel, q: &Joints) -> Vec<Vector3<f64>> {
    let c = chain(robot, q);
    vec![
        Vector3::zeros(),
        c.p_shoulder_m,
        c.p_elbow_m,
        c.p_wrist_m,
        c.p_flange_m,
        c.t_base_tcp.translation.vector,
    ]
}

/// One panel of the placement picture.
pub struct PlacementPanel<'a> {
    /// Title.
    pub title: String,
    /// Joint vector of the drawn arm \[rad\].
    pub q_rad: Joints,
    /// Task points to mark (base frame \[m\]).
    pub points: Vec<Vector3<f64>>,
    /// Box edges to draw (pairs of base-frame points \[m\]).
    pub edges: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// The placement, for the legend.
    pub placement: Option<&'a Placement>,
}

/// The panels for the overall best configuration and optional placements.
pub fn placement_panels<'a>(
    robot: &RobotModel,
    overall: &OverallBest,
    tasks: Option<&'a Placement>,
    boxed: Option<(&'a Placement, [f64; 3])>,
) -> Vec<PlacementPanel<'a>> {
    let mut v = Vec::new();
    if let Some(q) = overall.optima_rad.first() {
        v.push(PlacementPanel {
            title: format!("(a) best overall, μ_max = {:.4} (eq. 64)", overall.mu_max),
            q_rad: Joints::from(*q),
            points: vec![],
            edges: vec![],
            placement: None,
        });
    }
    let tcp = |robot: &RobotModel, p: &TaskParams| {
        crate::kinematics::surject(robot, p).translation.vector
    };
    if let Some(t) = tasks {
        v.push(PlacementPanel {
            title: format!("(b) task poses, mean μ = {:.4} (eq. 66)", t.mean_mu),
            q_rad: Joints::from(t.q_reference_rad),
            points: t.params.iter().map(|p| tcp(robot, p)).collect(),
            edges: vec![],
            placement: Some(t),
        });
    }
    if let Some((b, size)) = boxed {
        let o = tcp(
            robot,
            &TaskParams {
                r_ref_m: b.p[0],
                gamma_ref_rad: b.p[1],
                beta_ref_rad: b.p[2],
                gamma_ee_rad: b.p[3],
                beta_ee_rad: b.p[4],
                psi_ee_rad: b.p[5],
            },
        );
        let corner = |i: usize| {
            o + Vector3::new(
                size[0] * (if i & 1 == 1 { 0.5 } else { -0.5 }),
                size[1] * (if i & 2 == 2 { 0.5 } else { -0.5 }),
                size[2] * (if i & 4 == 4 { 1.0 } else { 0.0 }),
            )
        };
        let mut edges = Vec::new();
        for a in 0..8usize {
            for bit in [1usize, 2, 4] {
                if a & bit == 0 {
                    edges.push((corner(a), corner(a | bit)));
                }
            }
        }
        v.push(PlacementPanel {
            title: format!(
                "(c) box {:.2}×{:.2}×{:.2} m, mean μ = {:.4} (eq. 68)",
                size[0], size[1], size[2], b.mean_mu
            ),
            q_rad: Joints::from(b.q_reference_rad),
            points: b.params.iter().map(|p| tcp(robot, p)).collect(),
            edges,
            placement: Some(b),
        });
    }
    v
}

/// Figure 9 style: side views (base x–z plane, looking along −y) of the arm
/// in each panel's configuration, with the task points and box edges.
pub fn plot_placement(
    out: &Path,
    robot: &RobotModel,
    panels: &[PlacementPanel],
) -> Result<(), String> {
    let w = 520 * panels.len().max(1) as u32;
    render!(
        out,
        (w, 560),
        |root: &DrawingArea<_, Shift>| draw_placement(root, robot, panels)
    )
}

fn draw_placement<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    robot: &RobotModel,
    panels: &[PlacementPanel],
) -> Result<(), String> {
    let areas = root.split_evenly((1, panels.len().max(1)));
    let reach = robot.d_bs_m + robot.r_ref_max_m() + robot.d_wt_m();
    for (p, area) in panels.iter().zip(areas.iter()) {
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(-reach..reach, -0.3 * reach..(reach * 1.15))
            .map_err(e2s)?;
        chart
            .configure_mesh()
            .x_desc("x [m]")
            .y_desc("z [m]")
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(e2s)?;
        for (a, b) in &p.edges {
            chart
                .draw_series(LineSeries::new(
                    vec![(a.x, a.z), (b.x, b.z)],
                    RGBColor(120, 120, 120).stroke_width(1),
                ))
                .map_err(e2s)?;
        }
        chart
            .draw_series(
                p.points
                    .iter()
                    .map(|v| Circle::new((v.x, v.z), 3, RGBColor(0, 150, 0).filled())),
            )
            .map_err(e2s)?;
        let pts = arm_points(robot, &p.q_rad);
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|v| (v.x, v.z)),
                RGBColor(255, 120, 0).stroke_width(5),
            ))
            .map_err(e2s)?;
        chart
            .draw_series(
                pts.iter()
                    .map(|v| Circle::new((v.x, v.z), 5, BLACK.filled())),
            )
            .map_err(e2s)?;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(-0.08, -0.05), (0.08, 0.0)],
                RGBColor(60, 60, 60).filled(),
            )))
            .map_err(e2s)?;
        let qd: Vec<String> = p
            .q_rad
            .iter()
            .map(|q| format!("{:.0}", q.to_degrees()))
            .collect();
        chart
            .draw_series(std::iter::once(Text::new(
                format!("q = [{}]°", qd.join(", ")),
                (-reach * 0.95, -0.2 * reach),
                ("sans-serif", 13),
            )))
            .map_err(e2s)?;
        if let Some(pl) = p.placement {
            chart
                .draw_series(std::iter::once(Text::new(
                    format!(
                        "λ = {:.1}°, min μ = {:.4}",
                        pl.lambda_rad.to_degrees(),
                        pl.min_mu
                    ),
                    (-reach * 0.95, -0.27 * reach),
                    ("sans-serif", 13),
                )))
                .map_err(e2s)?;
        }
    }
    Ok(())
}
