//! Unit tests of the search on small grids.

use super::planner::Planner;
use super::types::{PlanEnd, PlanParams, Start};
use crate::kinematics::{RobotModel, SweepGrid};
use core::f64::consts::PI;

fn planner(m: usize, cap: usize) -> Planner {
    let grid = SweepGrid::new(2.0 * PI / m as f64).unwrap();
    Planner::new(
        &RobotModel::kuka_iiwa14_r820(),
        &grid,
        cap,
        PlanParams::default(),
    )
    .unwrap()
}

#[test]
fn a_step_across_pi_is_one_cell() {
    let mut p = planner(8, 4);
    let step = 2.0 * PI / 8.0;
    let rate = [step * 1.01; 8];
    let mut a0 = [false; 8];
    a0[7] = true;
    let mut a1 = [false; 8];
    a1[0] = true;
    p.set_row(0, 0.0, 1.0, &[1.0; 8], &a0, &rate);
    p.set_row(1, 1.0, 1.0, &[1.0; 8], &a1, &rate);
    let r = p.plan(0, 2, Start::Free).unwrap();
    assert_eq!(r.end, PlanEnd::Completed);
    assert_eq!(p.cells(), &[7, 0]);
    assert_eq!(r.motion_cells, 1);
    // too slow for the step: blocked at the second sample
    let slow = [step * 0.99; 8];
    p.set_row(0, 0.0, 1.0, &[1.0; 8], &a0, &slow);
    let r = p.plan(0, 2, Start::Free).unwrap();
    assert!(matches!(r.end, PlanEnd::Blocked { sample: 1, .. }), "{r:?}");
    assert_eq!(p.cells(), &[7]);
}

#[test]
fn ties_go_to_the_least_motion_and_the_ring_wraps() {
    let mut p = planner(8, 3);
    let rate = [10.0; 8];
    let adm = [true; 8];
    // flat μ: staying put is the plan; rows 2, 0, 1 in ring order
    for r in 0..3 {
        p.set_row(r, r as f64, 1.0, &[0.5; 8], &adm, &rate);
    }
    let r = p.plan(2, 3, Start::Lambda(p.lambda_of(3))).unwrap();
    assert_eq!(r.end, PlanEnd::Completed);
    assert_eq!(p.cells(), &[3, 3, 3]);
    assert_eq!(p.s(), &[2.0, 0.0, 1.0]);
    assert_eq!(r.score, 1.5);
    assert!(p.plan(0, 4, Start::Free).is_err());
}
