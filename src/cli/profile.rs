//! `armangle profile`: μ(λ) of one pose as text, CSV or JSON.

use super::args::ProfileArgs;
use super::pose::{bound_text, check_margin, check_step, kind, resolve_pose};
use crate::kinematics::admissible::admissible_set;
use crate::kinematics::sweep::sweep;
use crate::kinematics::{
    AdmissibleSet, Branch, KinError, NullSpaceCoeffs, RobotModel, SweepGrid, SweepResult,
    TaskParams,
};
use serde::Serialize;

#[derive(Serialize)]
struct JsonBound {
    joint: u8,
    side: &'static str,
}

#[derive(Serialize)]
struct JsonInterval {
    lo_deg: f64,
    hi_deg: f64,
    lo_bound: Option<JsonBound>,
    hi_bound: Option<JsonBound>,
}

#[derive(Serialize)]
struct JsonPeak {
    lambda_deg: f64,
    mu: f64,
    interval: u8,
    kind: &'static str,
}

#[derive(Serialize)]
struct JsonProfile {
    robot: String,
    branch: &'static str,
    p: [f64; 6],
    q4_deg: f64,
    intervals: Vec<JsonInterval>,
    peaks: Vec<JsonPeak>,
    global: Option<JsonPeak>,
    lambda_deg: Vec<f64>,
    mu: Vec<Option<f64>>,
}

fn bound(b: Option<crate::kinematics::JointBound>) -> Option<JsonBound> {
    b.map(|b| JsonBound {
        joint: b.joint,
        side: if b.side == crate::kinematics::LimitSide::Upper {
            "+"
        } else {
            "-"
        },
    })
}

/// One pose's μ(λ), computed once for every output form.
struct Profile {
    robot: RobotModel,
    p: TaskParams,
    branch: Branch,
    coeffs: NullSpaceCoeffs,
    set: AdmissibleSet,
    grid: SweepGrid,
    res: SweepResult,
    /// The grid's λ \[deg\].
    lam_deg: Vec<f64>,
    /// μ on the grid, admissible or not.
    mu_all: Vec<f64>,
    /// Whether each grid λ is admissible.
    admissible: Vec<bool>,
}

/// Runs `armangle profile`.
pub fn profile(a: ProfileArgs) -> Result<(), String> {
    check_step(a.step_deg)?;
    if !(a.table_every_deg.is_finite() && a.table_every_deg > 0.0 && a.table_every_deg <= 360.0) {
        return Err(format!(
            "--table-every-deg {} must be in (0, 360]",
            a.table_every_deg
        ));
    }
    let pr = compute(&a)?;
    if a.csv {
        print_csv(&pr);
        return Ok(());
    }
    if a.json {
        return print_json(pr);
    }
    print_text(&pr, a.table_every_deg);
    Ok(())
}

/// The pose, its admissible set and the sweep of the options `a`.
fn compute(a: &ProfileArgs) -> Result<Profile, String> {
    let (robot, p, branch) = resolve_pose(&a.pose, a.no_limits)?;
    let margin = check_margin(a.margin_deg, &robot)?;
    let grid = SweepGrid::new(a.step_deg.to_radians())
        .map_err(|_| format!("--step-deg {}: no grid", a.step_deg))?;
    let coeffs = NullSpaceCoeffs::new(&robot, &p).map_err(|e: KinError| e.to_string())?;
    let set = admissible_set(&robot, &p, branch, margin).map_err(|e| {
        if a.margin_deg > 0.0 {
            format!("{e} (the limits less --margin-deg {})", a.margin_deg)
        } else {
            e.to_string()
        }
    })?;
    let mut res = SweepResult::default();
    sweep(&coeffs, &set, &grid, &mut res);
    let n = grid.len();
    let lam_deg: Vec<f64> = (0..n).map(|k| grid.lambda(k).to_degrees()).collect();
    let mu_all: Vec<f64> = (0..n).map(|k| coeffs.mu_at(grid.lambda(k))).collect();
    let admissible: Vec<bool> = (0..n).map(|k| res.mu_at_grid(k).is_finite()).collect();
    Ok(Profile {
        robot,
        p,
        branch,
        coeffs,
        set,
        grid,
        res,
        lam_deg,
        mu_all,
        admissible,
    })
}

/// `lambda_deg,mu,admissible`, one line per grid point.
fn print_csv(pr: &Profile) {
    println!("lambda_deg,mu,admissible");
    for k in 0..pr.grid.len() {
        println!(
            "{:.6},{:.9},{}",
            pr.lam_deg[k], pr.mu_all[k], pr.admissible[k] as u8
        );
    }
}

/// The profile as pretty JSON.
fn print_json(pr: Profile) -> Result<(), String> {
    let Profile {
        robot,
        p,
        branch,
        coeffs,
        set,
        grid,
        res,
        lam_deg,
        ..
    } = pr;
    let n = grid.len();
    let pv = p.to_array();
    let jpeak = |pk: &crate::kinematics::Peak| JsonPeak {
        lambda_deg: pk.lambda_rad.to_degrees(),
        mu: pk.mu,
        interval: pk.interval,
        kind: kind(pk.kind),
    };
    let j = JsonProfile {
        robot: robot.name.clone(),
        branch: branch.label(),
        p: pv,
        q4_deg: -coeffs.triangle.q4_abs_rad.to_degrees()
            * if branch.elbow_flipped() { -1.0 } else { 1.0 },
        intervals: set
            .intervals()
            .iter()
            .map(|iv| JsonInterval {
                lo_deg: iv.lo_rad.to_degrees(),
                hi_deg: iv.hi_rad.to_degrees(),
                lo_bound: bound(iv.lo_bound),
                hi_bound: bound(iv.hi_bound),
            })
            .collect(),
        peaks: res.peaks().iter().map(jpeak).collect(),
        global: res.global_peak().as_ref().map(jpeak),
        lambda_deg: lam_deg,
        mu: (0..n)
            .map(|k| Some(res.mu_at_grid(k)).filter(|v| v.is_finite()))
            .collect(),
    };
    println!(
        "{}",
        serde_json::to_string_pretty(&j).map_err(|e| e.to_string())?
    );
    Ok(())
}

/// The text report: the pose, the admissible intervals, the local maxima
/// and a μ(λ) table every `table_every_deg`.
fn print_text(pr: &Profile, table_every_deg: f64) {
    let Profile {
        robot,
        p,
        branch,
        coeffs,
        set,
        grid,
        res,
        lam_deg,
        mu_all,
        admissible,
    } = pr;
    let n = grid.len();
    println!(
        "robot   {}   branch {} (signs of q2, q4, q6)",
        robot.name,
        branch.label()
    );
    println!(
        "p       r_ref {:.4} m  γ_ref {:.2}°  β_ref {:.2}°  γ_EE {:.2}°  β_EE {:.2}°  ψ_EE {:.2}°",
        p.r_ref_m,
        p.gamma_ref_rad.to_degrees(),
        p.beta_ref_rad.to_degrees(),
        p.gamma_ee_rad.to_degrees(),
        p.beta_ee_rad.to_degrees(),
        p.psi_ee_rad.to_degrees()
    );
    println!("|q4|    {:.2}°", coeffs.triangle.q4_abs_rad.to_degrees());
    println!();
    print_intervals(set);
    println!();
    println!("local maxima of μ:");
    println!("  {:>9} {:>9} {:>8}  where", "λ °", "μ", "interval");
    let g = res.global;
    for (i, pk) in res.peaks().iter().enumerate() {
        let star = if Some(i as u8) == g {
            "  <- global"
        } else {
            ""
        };
        println!(
            "  {:>9.3} {:>9.6} {:>8}  {}{}",
            pk.lambda_rad.to_degrees(),
            pk.mu,
            pk.interval,
            kind(pk.kind),
            star
        );
    }
    println!();
    println!("μ(λ) every {}° ('x' = inadmissible):", table_every_deg);
    let every = ((table_every_deg / grid.step_rad().to_degrees()).round() as usize).max(1);
    let mx = mu_all.iter().cloned().fold(1e-12, f64::max);
    for k in (0..n).step_by(every) {
        let bar = "#".repeat((40.0 * mu_all[k] / mx).round() as usize);
        println!(
            "  {:>8.1}  {:.6} {} {}",
            lam_deg[k],
            mu_all[k],
            if admissible[k] { ' ' } else { 'x' },
            bar
        );
    }
}

/// The admissible intervals with their bounding joints.
fn print_intervals(set: &AdmissibleSet) {
    if set.is_empty() {
        println!("admissible λ: none (every arm angle violates a joint limit on this branch)");
        return;
    }
    println!(
        "admissible λ intervals ({:.2}° in all):",
        set.total_width_rad().to_degrees()
    );
    println!(
        "  {:>9} {:>9} {:>8}  bounded by",
        "from °", "to °", "width °"
    );
    for iv in set.intervals() {
        println!(
            "  {:>9.3} {:>9.3} {:>8.3}  {} / {}",
            iv.lo_rad.to_degrees(),
            iv.hi_rad.to_degrees(),
            iv.width_rad().to_degrees(),
            bound_text(iv.lo_bound),
            bound_text(iv.hi_bound)
        );
    }
}
