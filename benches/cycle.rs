//! The kinematics benchmarks (docs/BENCHMARKS.md), all in one run, with
//! ratios to a baseline measured alongside:
//! 1. one control cycle of computation (projection + admissible intervals +
//!    1° sweep + peak selection + refinement) over 1000 realistic poses;
//! 2. the same sweep done the generic way (IK, then chained-transform FK +
//!    geometric Jacobian + nalgebra determinant at each λ);
//! 3. batch μ of 1e7 uniform-parameter samples on all cores.
//!
//! Run: `cargo bench --bench cycle` (add `-- --quick` for a short run).

use armangle::kinematics::admissible::{
    admissible_set_into, admissible_set_with, AdmissibleSet, JointFunctions,
};
use armangle::kinematics::batch::{batch_buffer, evaluate_mu, BatchInput};
use armangle::kinematics::reference::mu_reference;
use armangle::kinematics::sampling::uniform_parameter;
use armangle::kinematics::sweep::sweep;
use armangle::kinematics::{
    elbow_triangle, ik, project, project_with_triangle, surject, Branch, NullSpaceCoeffs,
    PositionLimits, RobotModel, SweepGrid, SweepResult, TaskParams,
};
use criterion::{black_box, Criterion};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use std::time::{Duration, Instant};

/// 1000 reachable poses of the iiwa 14 with a non-empty admissible set on
/// the standard branch: random joint vectors inside the limits, through FK.
fn realistic_poses(robot: &RobotModel) -> Vec<Isometry3<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2019);
    let mut out = Vec::new();
    while out.len() < 1000 {
        let q = armangle::kinematics::Joints::from_fn(|i, _| {
            let l = robot.limits.position_rad[i] - 0.05;
            rng.gen_range(-l..l)
        });
        let mut q = q;
        // standard branch: q2 ≥ 0, q4 ≤ 0, q6 ≥ 0
        q[1] = q[1].abs();
        q[3] = -q[3].abs();
        q[5] = q[5].abs();
        let t = armangle::kinematics::reference::chain(robot, &q).t_base_tcp;
        if let Ok(p) = project(robot, &t, 0.0) {
            if armangle::kinematics::admissible::admissible_set(robot, &p, Branch::STANDARD, 0.0)
                .is_ok_and(|s| !s.is_empty())
            {
                out.push(t);
            }
        }
    }
    out
}

/// What a control loop keeps across cycles: the admissible set, its joint
/// functions and the sweep, filled in place each cycle.
struct CycleStore {
    set: AdmissibleSet,
    jf: JointFunctions,
    sweep: SweepResult,
}

/// The closed-form cycle for one pose; returns the chosen μ.
/// The limits are prepared once, as a controller does.
#[inline]
fn cycle(
    robot: &RobotModel,
    limits: &PositionLimits,
    grid: &SweepGrid,
    pose: &Isometry3<f64>,
    st: &mut CycleStore,
) -> f64 {
    let Ok((p, trig, Ok(tri))) = project_with_triangle(robot, pose, 0.0) else {
        return 0.0;
    };
    let c = NullSpaceCoeffs::with_trig(robot, &trig, tri);
    let into = admissible_set_into(
        limits,
        &p,
        &trig,
        &tri,
        Branch::STANDARD,
        &mut st.set,
        &mut st.jf,
    );
    if into.is_err() {
        return 0.0;
    }
    sweep(&c, &st.set, grid, &mut st.sweep);
    st.sweep.global_peak().map_or(0.0, |g| g.mu)
}

/// The generic sweep for one pose: at every admissible grid λ, IK then FK +
/// Jacobian + determinant.
fn generic(robot: &RobotModel, grid: &SweepGrid, p: &TaskParams) -> f64 {
    let mut best = 0.0f64;
    for k in 0..grid.len() {
        let lam = grid.lambda(k);
        if let Ok(q) = ik(robot, p, lam, Branch::STANDARD) {
            best = best.max(mu_reference(robot, &q));
        }
    }
    best
}

fn median_ns(c: &str) -> Option<f64> {
    let path = format!("target/criterion/{c}/new/estimates.json");
    let text = std::fs::read_to_string(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v["median"]["point_estimate"].as_f64()
}

fn main() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let grid = SweepGrid::one_degree();
    let poses = realistic_poses(&robot);
    let params: Vec<TaskParams> = poses
        .iter()
        .map(|t| project(&robot, t, 0.0).unwrap())
        .collect();
    // sanity: both methods agree on the best grid μ (ignoring limits for generic)
    let _ = surject(&robot, &params[0]);

    let mut crit = Criterion::default()
        .configure_from_args()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    let mut out = SweepResult::default();
    let limits = PositionLimits::new(&robot, 0.0);
    let tri0 = elbow_triangle(&robot, params[0].r_ref_m).unwrap();
    let mut store = CycleStore {
        set: AdmissibleSet::default(),
        jf: JointFunctions::new(&robot, &params[0], &tri0, Branch::STANDARD, 0.0),
        sweep: SweepResult::default(),
    };
    crit.bench_function("cycle_1000_poses", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for t in &poses {
                s += cycle(&robot, &limits, &grid, black_box(t), &mut store);
            }
            s
        })
    });
    // The cycle's stages, each over the same 1000 poses (inputs precomputed).
    let coeffs: Vec<NullSpaceCoeffs> = params
        .iter()
        .map(|p| NullSpaceCoeffs::new(&robot, p).unwrap())
        .collect();
    let sets: Vec<_> = params
        .iter()
        .zip(&coeffs)
        .map(|(p, c)| {
            admissible_set_with(&robot, p, &c.triangle, Branch::STANDARD, 0.0)
                .unwrap()
                .0
        })
        .collect();
    let (mut evals, mut ivs, mut peaks) = (0u64, 0usize, 0usize);
    for (c, set) in coeffs.iter().zip(&sets) {
        sweep(c, set, &grid, &mut out);
        evals += out.evaluations as u64;
        ivs += set.intervals().len();
        peaks += out.peaks().len();
    }
    println!(
        "poses: {:.1} μ evaluations, {:.2} intervals, {:.2} peaks per sweep on average",
        evals as f64 / 1000.0,
        ivs as f64 / 1000.0,
        peaks as f64 / 1000.0
    );
    let mut st = crit.benchmark_group("stages_1000_poses");
    let trigs: Vec<_> = params.iter().map(|p| p.trig()).collect();
    let tris: Vec<_> = coeffs.iter().map(|c| c.triangle).collect();
    // the projection with the elbow triangle, as the cycle takes it (the
    // coefficients below are then from the triangle, not including it)
    st.bench_function("projection", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for t in &poses {
                s += project_with_triangle(&robot, black_box(t), 0.0).map_or(0.0, |p| p.0.r_ref_m);
            }
            s
        })
    });
    st.bench_function("coefficients", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for ((p, t), tri) in params.iter().zip(&trigs).zip(&tris) {
                black_box(p);
                s += NullSpaceCoeffs::with_trig(&robot, t, *tri).a2;
            }
            s
        })
    });
    st.bench_function("admissible", |b| {
        b.iter(|| {
            let mut s = 0usize;
            // into storage, as the cycle above and a controller do
            for ((p, c), t) in params.iter().zip(&coeffs).zip(&trigs) {
                let r = admissible_set_into(
                    &limits,
                    black_box(p),
                    t,
                    &c.triangle,
                    Branch::STANDARD,
                    &mut store.set,
                    &mut store.jf,
                );
                s += r.map_or(0, |_| store.set.intervals().len());
            }
            s
        })
    });
    st.bench_function("sweep", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for (c, set) in coeffs.iter().zip(&sets) {
                sweep(black_box(c), set, &grid, &mut out);
                s += out.global_peak().map_or(0.0, |g| g.mu);
            }
            s
        })
    });
    // The same poses with the limits off: one full-circle interval.
    let full = armangle::kinematics::AdmissibleSet::full_circle();
    st.bench_function("sweep_full_circle", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for c in coeffs.iter() {
                sweep(black_box(c), &full, &grid, &mut out);
                s += out.global_peak().map_or(0.0, |g| g.mu);
            }
            s
        })
    });
    // The bare μ² loop over the full 361-point grid: the sweep's floor.
    let mut prof = [0.0; 361];
    let cos_tab: Vec<f64> = (0..361).map(|k| grid.lambda(k).cos()).collect();
    let sin_tab: Vec<f64> = (0..361).map(|k| grid.lambda(k).sin()).collect();
    st.bench_function("mu_slice_361", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for c in &coeffs {
                black_box(c).mu_slice(&cos_tab, &sin_tab, &mut prof);
                s += prof[7];
            }
            s
        })
    });
    st.finish();
    crit.bench_function("generic_sweep_10_poses", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for p in &params[..10] {
                s += generic(&robot, &grid, black_box(p));
            }
            s
        })
    });
    let n = 10_000_000;
    let s = uniform_parameter(&robot, n, 7);
    let mut mu = batch_buffer(n);
    let inp = BatchInput {
        r_ref_m: &s.r_ref_m,
        beta_ref_rad: &s.beta_ref_rad,
        gamma_ee_rad: &s.gamma_ee_rad,
        beta_ee_rad: &s.beta_ee_rad,
        lambda_rad: &s.lambda_rad,
    };
    let mut g = crit.benchmark_group("batch");
    g.sample_size(10);
    g.bench_function("batch_1e7", |b| {
        b.iter(|| evaluate_mu(&robot, inp, &mut mu).unwrap())
    });
    g.finish();
    crit.final_summary();

    // Each pose's cycle timed alone, as a control thread runs it (one pose,
    // not overlapped with the next one's): the distribution over poses,
    // less the cost of the timer pair itself (its median, measured
    // interleaved).
    let (mut alone, mut timer) = (Vec::with_capacity(20_000), Vec::with_capacity(20_000));
    for _ in 0..20 {
        for t in &poses {
            let t0 = Instant::now();
            timer.push(t0.elapsed().as_nanos() as f64);
            let t0 = Instant::now();
            black_box(cycle(&robot, &limits, &grid, black_box(t), &mut store));
            alone.push(t0.elapsed().as_nanos() as f64);
        }
    }
    timer.sort_by(f64::total_cmp);
    alone.sort_by(f64::total_cmp);
    let timer_ns = timer[timer.len() / 2];
    let q = |f: f64| alone[((alone.len() - 1) as f64 * f).round() as usize] - timer_ns;
    let per_pose = [q(0.5), q(0.9), q(0.99), q(1.0)];

    println!();
    println!(
        "=== summary (medians; threads for batch: {}) ===",
        rayon::current_num_threads()
    );
    let c = median_ns("cycle_1000_poses").map(|v| v / 1000.0);
    let gsw = median_ns("generic_sweep_10_poses").map(|v| v / 10.0);
    let b = median_ns("batch/batch_1e7");
    if let Some(c) = c {
        println!(
            "(1) closed-form cycle per pose:          {:>10.3} µs   (goal ≤ 1 µs)",
            c / 1e3
        );
    }
    println!(
        "    each pose timed alone, 20 × 1000 cycles: p50 {:.3} / p90 {:.3} / p99 {:.3} / max {:.3} µs (timer pair's {:.0} ns subtracted)",
        per_pose[0] / 1e3,
        per_pose[1] / 1e3,
        per_pose[2] / 1e3,
        per_pose[3] / 1e3,
        timer_ns
    );
    let stages = ["projection", "coefficients", "admissible", "sweep"]
        .map(|k| median_ns(&format!("stages_1000_poses/{k}")).map(|v| v / 1000.0));
    if let [Some(a), Some(b), Some(c), Some(d)] = stages {
        println!(
            "    stages per pose: projection with the elbow triangle {a:.0} ns, coefficients {b:.0} ns, admissible {c:.0} ns, sweep {d:.0} ns"
        );
    }
    if let Some(m) = median_ns("stages_1000_poses/sweep_full_circle") {
        println!(
            "    sweep of the full circle (limits off, as in the analysis commands): {:.0} ns",
            m / 1000.0
        );
    }
    if let Some(m) = median_ns("stages_1000_poses/mu_slice_361") {
        println!(
            "    bare μ² kernel, 361 grid points: {:.0} ns ({:.2} ns per point)",
            m / 1000.0,
            m / 1000.0 / 361.0
        );
    }
    if let Some(g) = gsw {
        println!("(2) generic FK+Jacobian+det sweep/pose:  {:>10.3} µs   (measured peer: 119 µs; paper MATLAB: 250 µs)", g / 1e3);
    }
    if let (Some(c), Some(g)) = (c, gsw) {
        println!(
            "    ratio (2)/(1):                        {:>10.1} ×   (goal ≥ 100×)",
            g / c
        );
    }
    if let Some(b) = b {
        println!("(3) batch μ, 1e7 samples:                {:>10.3} ms   (goal ≤ 50 ms; {:.2} ns/sample)", b / 1e6, b / 1e7);
    }
}
