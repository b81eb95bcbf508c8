//! The joint filter off its reference: started a little off a moving
//! (sinusoidal) reference, it must converge onto the reference and stay
//! there, within the robot's limits. (A plain time-optimal re-plan toward
//! the reference's current state lags ever further behind a moving one.)

use armangle::control::trajectory::JointFilter;
use armangle::kinematics::{Joints, RobotModel};

#[test]
fn filter_started_off_a_moving_reference_converges_onto_it() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let q_box = robot.limits.position_rad.map(|q| q - 0.035);
    let dt = 1e-3;
    // per-joint amplitudes 0.3-0.48 rad at 1.5 rad/s: within every joint's
    // velocity (<= 0.72 rad/s) and acceleration limits
    let r = |t: f64| Joints::from_fn(|i, _| 0.3 * (1.0 + i as f64 * 0.1) * (1.5 * t).sin());
    let v = |t: f64| Joints::from_fn(|i, _| 0.45 * (1.0 + i as f64 * 0.1) * (1.5 * t).cos());
    let a = |t: f64| Joints::from_fn(|i, _| -0.675 * (1.0 + i as f64 * 0.1) * (1.5 * t).sin());
    for offset_rad in [0.002, -0.01, 0.05] {
        let mut f = JointFilter::new(
            &robot.limits,
            q_box,
            dt,
            &(r(0.0) + Joints::repeat(offset_rad)),
        );
        let mut q_prev = f.state().q_rad;
        let mut worst_late = 0.0f64;
        for k in 1..4000 {
            let t = k as f64 * dt;
            f.track(&r(t), &v(t), &a(t));
            let s = f.state();
            for i in 0..7 {
                let v_lim = robot.limits.velocity_rad_s[i];
                assert!(
                    ((s.q_rad[i] - q_prev[i]) / dt).abs() <= v_lim * (1.0 + 1e-9),
                    "offset {offset_rad}: joint {i} faster than its limit at k = {k}"
                );
                assert!(s.q_rad[i].abs() <= q_box[i] + 1e-12);
            }
            q_prev = s.q_rad;
            if t >= 1.0 {
                worst_late = worst_late.max((s.q_rad - r(t)).amax());
            }
        }
        assert!(
            worst_late < 1e-6,
            "offset {offset_rad}: still {:.4} deg off the reference after 1 s",
            worst_late.to_degrees()
        );
    }
}
