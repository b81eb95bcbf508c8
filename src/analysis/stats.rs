//! Statistics of manipulability over sampled poses (Sections 4.3–4.5):
//! the CDF of normalized μ for the three sampling strategies (eqs. 61–63,
//! Figure 7), the bivariate histograms of μ against each parameter (Figure 8)
//! and the distribution of the number of local optima of μ(λ) per pose
//! (Table 1).
//!
//! Pure and seeded; work is split into blocks of samples so a caller can
//! report progress between blocks ([`Progress`]). Allocates (offline use).

use crate::kinematics::batch::{evaluate_mu, BatchInput};
use crate::kinematics::manipulability::{mu_from_joints, NullSpaceCoeffs};
use crate::kinematics::sampling::{
    joint_uniform, naive_parameter, uniform_parameter, ParamSamples,
};
use crate::kinematics::sweep::{sweep, PeakKind};
use crate::kinematics::{AdmissibleSet, Joints, RobotModel, SweepGrid, SweepResult, TaskParams};
use core::f64::consts::PI;
use rayon::prelude::*;
use serde::Serialize;

/// Called between blocks of work with (stage name, done, total).
pub type Progress<'a> = &'a (dyn Fn(&str, usize, usize) + Sync);

/// A progress sink that reports nothing.
pub fn no_progress(_: &str, _: usize, _: usize) {}

/// Samples per progress block.
const BLOCK: usize = 1 << 16;

/// The sampling strategies of Section 4.3.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    /// q_i uniform in [−π, π) (eq. 61).
    JointUniform,
    /// p_red and λ uniform component-wise (eq. 62).
    NaiveParameter,
    /// p_red uniform in task space, λ uniform (eq. 63).
    UniformParameter,
}

impl Strategy {
    /// All three, in the paper's order.
    pub const ALL: [Strategy; 3] = [
        Strategy::JointUniform,
        Strategy::NaiveParameter,
        Strategy::UniformParameter,
    ];

    /// Human-readable name with the equation number.
    pub fn label(self) -> &'static str {
        match self {
            Strategy::JointUniform => "uniform joint space (61)",
            Strategy::NaiveParameter => "naive parameter space (62)",
            Strategy::UniformParameter => "uniform parameter space (63)",
        }
    }

    /// The paper's average normalized manipulability [%] (Section 4.3).
    pub fn paper_mean_percent(self) -> f64 {
        match self {
            Strategy::JointUniform => 37.0,
            Strategy::NaiveParameter => 43.0,
            Strategy::UniformParameter => 50.0,
        }
    }
}

/// μ of `n` samples of `strategy` (seeded), joint limits ignored (Section
/// 4.3: "without consideration of possible limits"). Parameter samples take
/// r_ref in the range allowed by the q4 limit of `robot`
/// ([`crate::kinematics::sampling::r_ref_range_m`]). Unreachable samples
/// (none in that range) are NaN.
pub fn sample_mu(
    robot: &RobotModel,
    strategy: Strategy,
    n: usize,
    seed: u64,
    progress: Progress,
) -> Vec<f64> {
    // NaN written once (not zeros, then NaN), on huge pages as the batch's
    let mut mu = crate::kinematics::batch::huge_capacity(n);
    mu.resize(n, f64::NAN);
    match strategy {
        Strategy::JointUniform => {
            let q = joint_uniform(n, seed);
            for (b, (mo, qs)) in mu.chunks_mut(BLOCK).zip(q.chunks(BLOCK)).enumerate() {
                mo.par_iter_mut()
                    .zip(qs.par_iter())
                    .for_each(|(m, q)| *m = mu_from_joints(robot, &Joints::from(*q)));
                progress(strategy.label(), (b * BLOCK + mo.len()).min(n), n);
            }
        }
        Strategy::NaiveParameter | Strategy::UniformParameter => {
            let s = if strategy == Strategy::NaiveParameter {
                naive_parameter(robot, n, seed)
            } else {
                uniform_parameter(robot, n, seed)
            };
            for (b, mo) in mu.chunks_mut(BLOCK).enumerate() {
                let a = b * BLOCK;
                let e = a + mo.len();
                let inp = BatchInput {
                    r_ref_m: &s.r_ref_m[a..e],
                    beta_ref_rad: &s.beta_ref_rad[a..e],
                    gamma_ee_rad: &s.gamma_ee_rad[a..e],
                    beta_ee_rad: &s.beta_ee_rad[a..e],
                    lambda_rad: &s.lambda_rad[a..e],
                };
                // Equal lengths by construction.
                let _ = evaluate_mu(robot, inp, mo);
                progress(strategy.label(), e, n);
            }
        }
    }
    mu
}

/// Summary of one strategy's μ samples.
#[derive(Clone, Debug, Serialize)]
pub struct StrategyStats {
    /// Which strategy.
    pub strategy: Strategy,
    /// Number of finite samples.
    pub n: usize,
    /// Largest μ of this strategy's samples.
    pub mu_max: f64,
    /// Mean μ.
    pub mu_mean: f64,
    /// Mean of μ / `normalizer` [%] (the paper's "average normalized
    /// manipulability").
    pub mean_normalized_percent: f64,
    /// Mean of μ / `mu_max` (this strategy's own maximum) [%].
    pub mean_self_normalized_percent: f64,
    /// The paper's value [%].
    pub paper_mean_percent: f64,
    /// Empirical CDF of μ / normalizer at `cdf_x` (fraction in [0, 1]).
    pub cdf: Vec<f64>,
}

/// The Figure 7 analysis of all three strategies.
#[derive(Clone, Debug, Serialize)]
pub struct SamplingComparison {
    /// The common normalizer: the largest μ encountered over all samples of
    /// all strategies.
    pub normalizer: f64,
    /// CDF abscissae: normalized μ in [0, 1].
    pub cdf_x: Vec<f64>,
    /// One entry per strategy, in [`Strategy::ALL`] order.
    pub strategies: Vec<StrategyStats>,
}

/// Computes the Figure 7 CDFs and the average normalized manipulability of
/// the three strategies from their μ samples (`mu[i]` for `Strategy::ALL[i]`),
/// all normalized by the largest μ encountered in any of them. `bins` CDF
/// points.
pub fn compare_strategies(mu: &[Vec<f64>; 3], bins: usize) -> SamplingComparison {
    let finite_max = |v: &[f64]| {
        v.iter()
            .copied()
            .filter(|x| x.is_finite())
            .fold(0.0f64, f64::max)
    };
    let normalizer = mu
        .iter()
        .map(|v| finite_max(v))
        .fold(0.0f64, f64::max)
        .max(1e-300);
    let bins = bins.max(2);
    let cdf_x: Vec<f64> = (0..=bins).map(|k| k as f64 / bins as f64).collect();
    let strategies = Strategy::ALL
        .iter()
        .zip(mu.iter())
        .map(|(&strategy, v)| {
            let mut hist = vec![0usize; bins + 1];
            let (mut n, mut sum) = (0usize, 0.0);
            for &m in v.iter().filter(|m| m.is_finite()) {
                let x = m / normalizer;
                hist[((x * bins as f64).ceil() as usize).min(bins)] += 1;
                n += 1;
                sum += m;
            }
            let mut acc = 0usize;
            let cdf = hist
                .iter()
                .map(|&h| {
                    acc += h;
                    acc as f64 / n.max(1) as f64
                })
                .collect();
            let own_max = finite_max(v).max(1e-300);
            let mean = sum / n.max(1) as f64;
            StrategyStats {
                strategy,
                n,
                mu_max: own_max,
                mu_mean: mean,
                mean_normalized_percent: 100.0 * mean / normalizer,
                mean_self_normalized_percent: 100.0 * mean / own_max,
                paper_mean_percent: strategy.paper_mean_percent(),
                cdf,
            }
        })
        .collect();
    SamplingComparison {
        normalizer,
        cdf_x,
        strategies,
    }
}

/// Most local optima counted separately; more go into the last bucket.
pub const MAX_OPTIMA_BUCKET: usize = 8;

/// Distribution of the number of local maxima of μ(λ) per pose (Table 1).
#[derive(Clone, Debug, Serialize)]
pub struct LocalOptimaDistribution {
    /// Poses examined.
    pub n: usize,
    /// `counts[k]` poses with k interior maxima over the full circle
    /// (k = [`MAX_OPTIMA_BUCKET`] holds k ≥ 8).
    pub counts: Vec<usize>,
    /// The same in percent.
    pub percent: Vec<f64>,
    /// The paper's Table 1 [%] for 1, 2, 3, 4 optima.
    pub paper_percent_1_to_4: [f64; 4],
}

/// Table 1: p_red drawn by uniform parameter sampling (eq. 63) with r_ref in
/// the range limited by the q4 limit of `limited`, the local maxima of μ(λ)
/// counted on a 1° grid over the full circle with every joint limit ignored
/// ([`RobotModel::without_position_limits`]), as in the paper. Seeded, on
/// all cores.
pub fn local_optima_distribution(
    limited: &RobotModel,
    n: usize,
    seed: u64,
    progress: Progress,
) -> LocalOptimaDistribution {
    let robot = limited.without_position_limits();
    let s = uniform_parameter(limited, n, seed);
    let grid = SweepGrid::one_degree();
    let full = AdmissibleSet::full_circle();
    let mut counts = vec![0usize; MAX_OPTIMA_BUCKET + 1];
    let mut done = 0;
    for a in (0..n).step_by(BLOCK) {
        let e = (a + BLOCK).min(n);
        let block: Vec<usize> = (a..e)
            .into_par_iter()
            .map_init(
                || Box::new(SweepResult::default()),
                |out, i| {
                    let p = TaskParams::from_reduced([
                        s.r_ref_m[i],
                        s.beta_ref_rad[i],
                        s.gamma_ee_rad[i],
                        s.beta_ee_rad[i],
                    ]);
                    match NullSpaceCoeffs::new(&robot, &p) {
                        Ok(c) => {
                            sweep(&c, &full, &grid, out);
                            out.peaks()
                                .iter()
                                .filter(|pk| pk.kind == PeakKind::Interior)
                                .count()
                        }
                        Err(_) => 0,
                    }
                },
            )
            .collect();
        for k in block {
            counts[k.min(MAX_OPTIMA_BUCKET)] += 1;
        }
        done = e;
        progress("local optima (Table 1)", done, n);
    }
    let percent = counts
        .iter()
        .map(|&c| 100.0 * c as f64 / done.max(1) as f64)
        .collect();
    LocalOptimaDistribution {
        n: done,
        counts,
        percent,
        paper_percent_1_to_4: [20.0, 41.0, 27.0, 12.0],
    }
}

/// A bivariate histogram of μ (rows) against one parameter (columns), each
/// column normalized to its maximum as in Figure 8.
#[derive(Clone, Debug, Serialize)]
pub struct BivariateHistogram {
    /// Parameter name.
    pub parameter: &'static str,
    /// Unit of the parameter axis.
    pub unit: &'static str,
    /// Parameter range [lo, hi].
    pub x_range: [f64; 2],
    /// μ range [0, mu_max].
    pub mu_range: [f64; 2],
    /// Number of parameter bins (columns).
    pub nx: usize,
    /// Number of μ bins (rows).
    pub ny: usize,
    /// Column-major counts: `counts[ix * ny + iy]`.
    pub counts: Vec<u64>,
    /// `counts` divided by each column's maximum, in [0, 1].
    pub column_normalized: Vec<f64>,
    /// Per column: the μ at the mode (the bin centre with the most samples).
    pub mode_mu: Vec<f64>,
}

/// Figure 8: histograms of μ against r_ref, β_ref, γ_EE, β_EE and λ of the
/// uniform parameter samples `s` with μ `mu`. `nx` × `ny` bins each; r_ref's
/// range is `r_range`.
pub fn bivariate_histograms(
    s: &ParamSamples,
    mu: &[f64],
    r_range: (f64, f64),
    nx: usize,
    ny: usize,
) -> Vec<BivariateHistogram> {
    let mu_max = mu
        .iter()
        .copied()
        .filter(|m| m.is_finite())
        .fold(0.0f64, f64::max)
        .max(1e-300);
    let cols: [(&'static str, &'static str, &[f64], [f64; 2]); 5] = [
        ("r_ref", "m", &s.r_ref_m, [r_range.0, r_range.1]),
        ("beta_ref", "rad", &s.beta_ref_rad, [-PI, PI]),
        ("gamma_EE", "rad", &s.gamma_ee_rad, [-PI, PI]),
        ("beta_EE", "rad", &s.beta_ee_rad, [0.0, PI]),
        ("lambda", "rad", &s.lambda_rad, [-PI, PI]),
    ];
    let (nx, ny) = (nx.max(1), ny.max(1));
    cols.iter()
        .map(|&(name, unit, xs, range)| {
            let mut counts = vec![0u64; nx * ny];
            let w = (range[1] - range[0]).max(1e-300);
            for (&x, &m) in xs.iter().zip(mu) {
                if !(m.is_finite() && x.is_finite()) {
                    continue;
                }
                let ix = (((x - range[0]) / w * nx as f64).floor().max(0.0) as usize).min(nx - 1);
                let iy = ((m / mu_max * ny as f64).floor().max(0.0) as usize).min(ny - 1);
                counts[ix * ny + iy] += 1;
            }
            let mut column_normalized = vec![0.0; nx * ny];
            let mut mode_mu = vec![f64::NAN; nx];
            for ix in 0..nx {
                let col = &counts[ix * ny..(ix + 1) * ny];
                let (mut best, mut bi) = (0u64, 0usize);
                for (iy, &c) in col.iter().enumerate() {
                    if c > best {
                        best = c;
                        bi = iy;
                    }
                }
                if best > 0 {
                    mode_mu[ix] = (bi as f64 + 0.5) / ny as f64 * mu_max;
                    for iy in 0..ny {
                        column_normalized[ix * ny + iy] = col[iy] as f64 / best as f64;
                    }
                }
            }
            BivariateHistogram {
                parameter: name,
                unit,
                x_range: range,
                mu_range: [0.0, mu_max],
                nx,
                ny,
                counts,
                column_normalized,
                mode_mu,
            }
        })
        .collect()
}

/// Everything `armangle stats` computes.
#[derive(Clone, Debug, Serialize)]
pub struct StatsReport {
    /// Robot name.
    pub robot: String,
    /// Samples per strategy.
    pub samples: usize,
    /// Seed.
    pub seed: u64,
    /// Figure 7 and the average normalized manipulabilities.
    pub sampling: SamplingComparison,
    /// Table 1.
    pub local_optima: LocalOptimaDistribution,
    /// Figure 8 (not serialized into the summary: large).
    #[serde(skip)]
    pub histograms: Vec<BivariateHistogram>,
    /// Figure 8's per-parameter modes, compact: (parameter, x of the column
    /// with the highest mode, that mode's μ).
    pub histogram_peaks: Vec<(String, f64, f64)>,
}

/// Runs Sections 4.3–4.5 on `n` samples per strategy (and `n_optima` poses
/// for Table 1), seeded. `robot` is the limited model (its q4 limit sets the
/// r_ref range); μ is evaluated without joint limits.
pub fn run_stats(
    robot: &RobotModel,
    n: usize,
    n_optima: usize,
    seed: u64,
    progress: Progress,
) -> StatsReport {
    let mu: [Vec<f64>; 3] = [0, 1, 2].map(|i| {
        sample_mu(
            robot,
            Strategy::ALL[i],
            n,
            seed.wrapping_add(i as u64),
            progress,
        )
    });
    let sampling = compare_strategies(&mu, 200);
    // Figure 8 uses the uniform parameter samples (same seed as above).
    let s = uniform_parameter(robot, n, seed.wrapping_add(2));
    let histograms = bivariate_histograms(
        &s,
        &mu[2],
        crate::kinematics::sampling::r_ref_range_m(robot),
        60,
        60,
    );
    let histogram_peaks = histograms
        .iter()
        .map(|h| {
            let (mut bx, mut bm) = (f64::NAN, f64::NEG_INFINITY);
            for (ix, &m) in h.mode_mu.iter().enumerate() {
                if m > bm {
                    bm = m;
                    bx = h.x_range[0]
                        + (ix as f64 + 0.5) / h.nx as f64 * (h.x_range[1] - h.x_range[0]);
                }
            }
            (h.parameter.to_string(), bx, bm)
        })
        .collect();
    let local_optima = local_optima_distribution(robot, n_optima, seed.wrapping_add(3), progress);
    StatsReport {
        robot: robot.name.clone(),
        samples: n,
        seed,
        sampling,
        local_optima,
        histograms,
        histogram_peaks,
    }
}
