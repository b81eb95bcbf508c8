//! Sections 4.3–5.1 reproduced for the LWR4+: the average normalized
//! manipulability of the three sampling strategies (Sec. 4.3, Figure 7),
//! Table 1 (Sec. 4.5) and the best overall configuration and placements
//! (Sec. 5.1).

use armangle::analysis::placement::{
    best_overall, place_for_box, place_for_poses, PlacementConfig,
};
use armangle::analysis::stats::{
    compare_strategies, local_optima_distribution, no_progress, sample_mu, Strategy,
};
use armangle::kinematics::admissible::admissible_set;
use armangle::kinematics::{Branch, RobotModel, TaskParams};

#[test]
fn uniform_parameter_sampling_averages_50_percent_of_the_maximum() {
    let robot = RobotModel::kuka_lwr4plus();
    let n = 1_000_000;
    let mu =
        [0u64, 1, 2].map(|i| sample_mu(&robot, Strategy::ALL[i as usize], n, 7 + i, &no_progress));
    let c = compare_strategies(&mu, 200);
    eprintln!("normalizer (largest μ encountered) {:.5}", c.normalizer);
    for s in &c.strategies {
        eprintln!(
            "{:<30} {:5.1} %  (paper {} %)",
            s.strategy.label(),
            s.mean_normalized_percent,
            s.paper_mean_percent
        );
    }
    // the largest μ of 1e6 samples approaches μ_max = 0.1429 (eq. 64)
    assert!(c.normalizer > 0.14 && c.normalizer < 0.1430);
    let uni = &c.strategies[2];
    assert_eq!(uni.strategy, Strategy::UniformParameter);
    assert!(
        (uni.mean_normalized_percent - 50.0).abs() <= 3.0,
        "{}",
        uni.mean_normalized_percent
    );
    // What is guaranteed: the paper's ordering of the three strategies (its
    // joint-space and naive averages differ from ours, as the README's
    // limitations state).
    let (joint, naive) = (&c.strategies[0], &c.strategies[1]);
    assert!(joint.mean_normalized_percent < naive.mean_normalized_percent);
    assert!(naive.mean_normalized_percent < uni.mean_normalized_percent);
    // the CDFs are monotone and end at 1
    for s in &c.strategies {
        assert!(s.cdf.windows(2).all(|w| w[0] <= w[1]));
        assert!((s.cdf.last().unwrap() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn table_1_local_optima_within_6_points() {
    let robot = RobotModel::kuka_lwr4plus();
    let d = local_optima_distribution(&robot, 200_000, 11, &no_progress);
    eprintln!(
        "local optima 0..8: {:.1?} (paper 1:20 2:41 3:27 4:12)",
        d.percent
    );
    for k in 1..=4 {
        let paper = d.paper_percent_1_to_4[k - 1];
        assert!(
            (d.percent[k] - paper).abs() <= 6.0,
            "{k}: {:.1} % vs {paper} %",
            d.percent[k]
        );
    }
}

#[test]
fn best_overall_configuration_is_0_1429_with_8_equivalent_optima() {
    let robot = RobotModel::kuka_lwr4plus();
    let b = best_overall(&robot, 300, 100_000, 5, &no_progress);
    eprintln!(
        "μ_max {:.5} ({} runs, {:.0} % converged), {} configurations ({} joint vectors), parameter space {:.5}",
        b.mu_max,
        b.starts,
        100.0 * b.converged_fraction,
        b.distinct_configurations.len(),
        b.optima_rad.len(),
        b.mu_max_parameter_space
    );
    assert!((b.mu_max - 0.1429).abs() < 5e-5);
    assert!((b.mu_max_parameter_space - b.mu_max).abs() < 1e-6);
    assert_eq!(b.distinct_configurations.len(), 8);
}

fn feasible(robot: &RobotModel, ps: &[TaskParams], lambda: f64) -> bool {
    ps.iter().all(|p| {
        admissible_set(robot, p, Branch::STANDARD, 0.0)
            .ok()
            .and_then(|s| s.containing(lambda))
            .is_some()
    })
}

#[test]
fn placements_for_task_poses_and_a_box_are_feasible_and_good() {
    let robot = RobotModel::kuka_lwr4plus();
    let cfg = PlacementConfig {
        candidates: 50_000,
        starts: 8,
        box_grid: [3, 3, 2],
        ..PlacementConfig::default()
    };
    let poses: Vec<TaskParams> = [
        [0.6, 0.7, 1.4, 0.7],
        [0.55, 0.9, 1.2, 0.9],
        [0.65, 0.8, 1.0, 1.1],
    ]
    .into_iter()
    .map(TaskParams::from_reduced)
    .collect();
    let t = place_for_poses(&robot, &poses, &cfg, &no_progress).unwrap();
    eprintln!(
        "tasks: mean μ {:.4}, min {:.4}, λ {:.1}°",
        t.mean_mu,
        t.min_mu,
        t.lambda_rad.to_degrees()
    );
    assert!(feasible(&robot, &t.params, t.lambda_rad));
    // the offsets Δp are kept
    for (a, b) in t.params.iter().zip(&poses) {
        assert!(((a.r_ref_m - t.params[0].r_ref_m) - (b.r_ref_m - poses[0].r_ref_m)).abs() < 1e-12);
    }
    assert!(t.mean_mu > 0.12 && t.mean_mu <= 0.1430, "{}", t.mean_mu);
    let b = place_for_box(&robot, [0.2, 0.2, 0.1], &cfg, &no_progress).unwrap();
    eprintln!(
        "box: mean μ {:.4}, min {:.4}, λ {:.1}°",
        b.mean_mu,
        b.min_mu,
        b.lambda_rad.to_degrees()
    );
    assert_eq!(b.params.len(), 18);
    assert!(feasible(&robot, &b.params, b.lambda_rad));
    assert!(b.mean_mu > 0.08, "{}", b.mean_mu);
}
