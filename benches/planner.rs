//! The arm-angle planner (`control::plan`), one core, and ratios to
//! baselines measured alongside:
//!
//! - (1) plan only: 200 path samples × the 1° grid (a 2 s horizon sampled
//!   every 10 ms), tables filled beforehand; also on a 361-point grid;
//! - (2) map + plan: the planner's 100 × 360 tables filled from the poses
//!   (μ, closed-form admissibility, rate bounds) and the plan, as
//!   `armangle plot path` runs it;
//! - baselines: the analysis map `compute_map` (100 × 361 μ and
//!   admissibility) and the greedy rule along it (`hysteresis_path`).
//!
//! The path is the LWR4+ example of the README (`armangle plot path
//! --robot kuka_lwr4plus --start 0.47,-1.7,0.8,-2.64,1.62,0.49 --end
//! 0.7,0.82,2.34,-3.11,1.0,0.92`), 2 s long, margin 2°.
//!
//! `cargo bench --bench planner`

use armangle::analysis::path::{compute_map, hysteresis_path, interpolate, MapConfig};
use armangle::control::plan::{PlanParams, Planner, Start};
use armangle::kinematics::{RobotModel, SweepGrid, TaskParams};
use criterion::{black_box, Criterion};
use std::f64::consts::PI;
use std::time::Duration;

fn median_ns(c: &str) -> Option<f64> {
    let path = format!("target/criterion/{c}/new/estimates.json");
    let text = std::fs::read_to_string(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v["median"]["point_estimate"].as_f64()
}

fn fill(pl: &mut Planner, robot: &RobotModel, wps: &[TaskParams], n: usize, seconds: f64) {
    let dt = seconds / (n - 1) as f64;
    for k in 0..n {
        let s = k as f64 / (n - 1) as f64;
        pl.set_sample(robot, k, &interpolate(wps, s), s, dt);
    }
}

fn main() {
    let robot = RobotModel::kuka_lwr4plus();
    let p = |v: [f64; 6]| TaskParams {
        r_ref_m: v[0],
        gamma_ref_rad: v[1],
        beta_ref_rad: v[2],
        gamma_ee_rad: v[3],
        beta_ee_rad: v[4],
        psi_ee_rad: v[5],
    };
    let wps = [
        p([0.47, -1.7, 0.8, -2.64, 1.62, 0.49]),
        p([0.7, 0.82, 2.34, -3.11, 1.0, 0.92]),
    ];
    let par = PlanParams::default();
    let grid = SweepGrid::one_degree();
    let grid361 = SweepGrid::new(2.0 * PI / 361.0).unwrap();
    let mut crit = Criterion::default()
        .configure_from_args()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));

    let mut pl200 = Planner::new(&robot, &grid, 200, par).unwrap();
    fill(&mut pl200, &robot, &wps, 200, 2.0);
    let r = pl200.plan(0, 200, Start::Free).unwrap();
    println!("plan 200 × {}: {:?}", grid.len(), r.end);
    let mut pl361 = Planner::new(&robot, &grid361, 200, par).unwrap();
    fill(&mut pl361, &robot, &wps, 200, 2.0);
    let mut pl100 = Planner::new(&robot, &grid, 100, par).unwrap();
    let cfg = MapConfig {
        n_s: 100,
        n_lambda: 361,
        margin_rad: par.margin_rad,
        ..MapConfig::default()
    };
    {
        let mut g = crit.benchmark_group("planner");
        g.bench_function("plan_200x360", |b| {
            b.iter(|| black_box(pl200.plan(0, 200, Start::Free)))
        });
        g.bench_function("plan_200x361", |b| {
            b.iter(|| black_box(pl361.plan(0, 200, Start::Free)))
        });
        g.bench_function("map_and_plan_100x360", |b| {
            b.iter(|| {
                fill(&mut pl100, &robot, &wps, 100, 2.0);
                black_box(pl100.plan(0, 100, Start::Free))
            })
        });
        g.bench_function("baseline_compute_map_100x361", |b| {
            b.iter(|| black_box(compute_map(&robot, &wps, cfg)))
        });
        let map = compute_map(&robot, &wps, cfg).unwrap();
        g.bench_function("baseline_greedy_on_map_100", |b| {
            b.iter(|| black_box(hysteresis_path(&robot, &map, 0.05, 3)))
        });
        g.finish();
    }
    let get = |k: &str| median_ns(&format!("planner/{k}"));
    println!();
    let (p1, p1b, p2, m, h) = (
        get("plan_200x360"),
        get("plan_200x361"),
        get("map_and_plan_100x360"),
        get("baseline_compute_map_100x361"),
        get("baseline_greedy_on_map_100"),
    );
    if let (Some(p1), Some(p1b)) = (p1, p1b) {
        println!(
            "(1) plan, 200 samples × 360 / 361 λ:   {:>8.3} / {:.3} ms   (goal ≤ 0.5 ms)",
            p1 / 1e6,
            p1b / 1e6
        );
    }
    if let Some(p2) = p2 {
        println!(
            "(2) map + plan, 100 samples × 360 λ:   {:>8.3} ms   (goal ≤ 1 ms)",
            p2 / 1e6
        );
    }
    if let (Some(p2), Some(m)) = (p2, m) {
        println!(
            "    baseline compute_map 100 × 361:    {:>8.3} ms   ratio (2) / map {:.2}",
            m / 1e6,
            p2 / m
        );
    }
    if let (Some(p2), Some(h)) = (p2, h) {
        println!(
            "    baseline greedy rule along the map: {:>8.3} ms   ratio (2) / greedy {:.2}",
            h / 1e6,
            p2 / h
        );
    }
}
