//! The paper's sampling strategies of Section 4.3 (eqs. 61–63), seeded.
//!
//! All draw u ~ U[0, 1) from a ChaCha8 stream, so a seed fixes the samples on
//! every machine. Output is structure-of-arrays for [`super::batch`].

use super::robot::RobotModel;
use core::f64::consts::PI;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Reduced parameter samples (p_red, λ) as structure of arrays (eq. 22).
#[derive(Clone, Debug, Default)]
pub struct ParamSamples {
    /// r_ref \[m\].
    pub r_ref_m: Vec<f64>,
    /// β_ref \[rad\].
    pub beta_ref_rad: Vec<f64>,
    /// γ_EE \[rad\].
    pub gamma_ee_rad: Vec<f64>,
    /// β_EE \[rad\].
    pub beta_ee_rad: Vec<f64>,
    /// λ \[rad\].
    pub lambda_rad: Vec<f64>,
}

impl ParamSamples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.r_ref_m.len()
    }
    /// True if there are none.
    pub fn is_empty(&self) -> bool {
        self.r_ref_m.is_empty()
    }
    /// Empty arrays with room for `n` samples, on huge pages where the OS
    /// offers them (see [`super::batch::batch_buffer`]).
    fn with_capacity(n: usize) -> Self {
        let v = || super::batch::huge_capacity(n);
        ParamSamples {
            r_ref_m: v(),
            beta_ref_rad: v(),
            gamma_ee_rad: v(),
            beta_ee_rad: v(),
            lambda_rad: v(),
        }
    }
}

/// The range of r_ref sampled: from the q4 limit (eq. 52) to the stretched arm.
pub fn r_ref_range_m(robot: &RobotModel) -> (f64, f64) {
    let q4 = robot.limits.position_rad[3].min(PI);
    (robot.r_ref_at_q4(q4), robot.r_ref_max_m())
}

#[inline]
fn angle(u: f64) -> f64 {
    -PI + 2.0 * PI * u
}

/// Joint-space uniform sampling (eq. 61): q_i = −π + 2πu, i = 1..7, flattened
/// row-major (7 values per sample).
pub fn joint_uniform(n: usize, seed: u64) -> Vec<[f64; 7]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| core::array::from_fn(|_| angle(rng.gen::<f64>())))
        .collect()
}

/// Naive parameter sampling (eq. 62): r_ref uniform in its range, the four
/// angles β_ref, γ_EE, β_EE, λ uniform in [−π, π).
pub fn naive_parameter(robot: &RobotModel, n: usize, seed: u64) -> ParamSamples {
    let (rmin, rmax) = r_ref_range_m(robot);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = ParamSamples::with_capacity(n);
    for _ in 0..n {
        s.r_ref_m.push(rmin + (rmax - rmin) * rng.gen::<f64>()); // 62a
        s.beta_ref_rad.push(angle(rng.gen())); // 62b
        s.gamma_ee_rad.push(angle(rng.gen()));
        s.beta_ee_rad.push(angle(rng.gen()));
        s.lambda_rad.push(angle(rng.gen()));
    }
    s
}

/// Uniform parameter sampling (eq. 63): r_ref = sqrt(r_min² + (r_max² − r_min²)u)
/// (63a), β_ref and γ_EE uniform in [−π, π) (63b, c), β_EE = acos(1 − 2u)
/// (63d, Kuffner), λ uniform (63e). Taken as printed: 63a/b make (r_ref, β_ref)
/// uniform over the disc sector of the arm plane.
pub fn uniform_parameter(robot: &RobotModel, n: usize, seed: u64) -> ParamSamples {
    let (rmin, rmax) = r_ref_range_m(robot);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = ParamSamples::with_capacity(n);
    for _ in 0..n {
        s.r_ref_m
            .push((rmin * rmin + (rmax * rmax - rmin * rmin) * rng.gen::<f64>()).sqrt());
        s.beta_ref_rad.push(angle(rng.gen()));
        s.gamma_ee_rad.push(angle(rng.gen()));
        s.beta_ee_rad.push((1.0 - 2.0 * rng.gen::<f64>()).acos());
        s.lambda_rad.push(angle(rng.gen()));
    }
    s
}
