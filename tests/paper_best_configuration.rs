//! Section 5.1.1 (eq. 64, Figure 9a): the best overall configuration of the
//! LWR4+ has μ_max = 0.1429 (the paper: 0.143), in the xz-plane with
//! λ ∈ {0, ±180°}.

use armangle::analysis::optimize::best_overall_configuration;
use armangle::kinematics::reference::mu_reference;
use armangle::kinematics::{fk, RobotModel};

#[test]
fn lwr4plus_best_overall_manipulability_is_0_1429_in_the_xz_plane() {
    let robot = RobotModel::kuka_lwr4plus();
    let res = best_overall_configuration(&robot, 200, 64);
    let best = res[0];
    eprintln!(
        "μ_max = {:.6} at q = {:?}",
        best.mu,
        best.q_rad.map(f64::to_degrees)
    );
    assert!((best.mu - 0.1429).abs() < 5e-5, "μ_max {}", best.mu);
    // the closed form agrees with the Jacobian at the optimum
    assert!((mu_reference(&robot, &best.q_rad) - best.mu).abs() < 1e-10);
    // every run that reached the global value lies in the xz-plane
    let globals: Vec<_> = res.iter().filter(|r| r.mu > best.mu - 1e-6).collect();
    assert!(globals.len() > 20);
    for g in &globals {
        let s = fk(&robot, &g.q_rad, 0.0).unwrap();
        let lam = s.lambda_rad.to_degrees();
        let d = [0.0f64, 180.0, -180.0]
            .iter()
            .map(|c| (lam - c).abs())
            .fold(f64::INFINITY, f64::min);
        assert!(d < 0.05, "optimum with λ = {lam}°");
        // q3, q5 ∈ {0, π}: the arm plane contains the base z axis (xz-plane up to q1)
        for j in [2, 4] {
            let a = g.q_rad[j].rem_euclid(std::f64::consts::PI);
            assert!(
                a.min(std::f64::consts::PI - a) < 1e-3,
                "q{} = {}",
                j + 1,
                g.q_rad[j]
            );
        }
    }
    // distinct optima (up to 1e-2 rad): the paper finds 8
    let mut distinct: Vec<[f64; 5]> = Vec::new();
    for g in &globals {
        let v = [g.q_rad[1], g.q_rad[2], g.q_rad[3], g.q_rad[4], g.q_rad[5]];
        if !distinct.iter().any(|d| {
            d.iter()
                .zip(&v)
                .all(|(a, b)| armangle::kinematics::rotation::wrap_angle(a - b).abs() < 1e-2)
        }) {
            distinct.push(v);
        }
    }
    eprintln!("{} distinct global optima", distinct.len());
}
