//! The null-space scene behind `~/markers`: colours follow μ, inadmissible
//! points are grey, the elbow circle and the current elbow are where the
//! kinematics puts them.

use armangle::kinematics::admissible::admissible_set;
use armangle::kinematics::reference::chain;
use armangle::kinematics::sweep::sweep;
use armangle::kinematics::*;
use armangle::viz::{build_scene, elbow_at, mu_color, INADMISSIBLE};

#[test]
fn scene_matches_the_kinematics() {
    let robot = RobotModel::kuka_lwr4plus();
    let p = TaskParams::from_reduced([0.6, 0.7, 1.4, 0.7]);
    let set = admissible_set(&robot, &p, Branch::STANDARD, 0.0).unwrap();
    let c = NullSpaceCoeffs::new(&robot, &p).unwrap();
    let grid = SweepGrid::one_degree();
    let mut res = SweepResult::default();
    sweep(&c, &set, &grid, &mut res);
    let profile: Vec<(f64, f64)> = (0..grid.len())
        .map(|k| (grid.lambda(k), res.mu_at_grid(k)))
        .collect();
    let q = ik(&robot, &p, 0.3, Branch::STANDARD).unwrap();
    let g = res.global_peak().unwrap();
    let scene = build_scene(
        &robot,
        &p,
        &q,
        &profile,
        Some(0.3),
        Some(g.lambda_rad),
        "test".into(),
    )
    .unwrap();
    assert_eq!(scene.circle_m.len(), grid.len() + 1);
    // every circle point is the elbow of IK at that λ
    for (k, pt) in scene.circle_m.iter().take(grid.len()).enumerate() {
        let qk = ik(&robot, &p, grid.lambda(k), Branch::STANDARD).unwrap();
        assert!((chain(&robot, &qk).p_elbow_m - pt).norm() < 1e-9);
    }
    // colours: grey where inadmissible, green rising with μ elsewhere
    let mut pairs: Vec<(f64, f32)> = Vec::new();
    for (k, col) in scene.circle_colors.iter().take(grid.len()).enumerate() {
        let mu = res.mu_at_grid(k);
        if mu.is_nan() {
            assert_eq!(*col, INADMISSIBLE);
        } else {
            assert_eq!(col.a, 1.0);
            pairs.push((mu, col.g));
        }
    }
    assert!(
        scene.circle_colors.contains(&INADMISSIBLE),
        "the Fig. 10 pose has inadmissible arcs"
    );
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(
        pairs.windows(2).all(|w| w[1].1 >= w[0].1),
        "green follows μ"
    );
    assert_eq!(mu_color(1.0, 1.0).g, 0.8);
    assert!(mu_color(0.0, 1.0).r > 0.4 && mu_color(0.0, 1.0).g == 0.0);
    // the current elbow is FK(q), the goal is on the circle, the arm is FK's chain
    assert!((scene.elbow_current_m - chain(&robot, &q).p_elbow_m).norm() < 1e-12);
    assert!((scene.elbow_goal_m.unwrap() - elbow_at(&robot, &p, 0.3).unwrap()).norm() < 1e-12);
    assert!(scene.elbow_global_m.is_some());
    assert!((scene.arm_m[4] - chain(&robot, &q).p_flange_m).norm() < 1e-12);
}
