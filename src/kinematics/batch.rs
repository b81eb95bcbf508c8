//! Batch evaluation of μ for N samples on all cores (Sec. 4.2, eq. 60).
//!
//! Structure-of-arrays in, one μ per sample out; rayon splits the work into
//! chunks. Each sample costs one [`NullSpaceCoeffs`] and one μ²: no matrices.

use super::admissible::JointFunctions;
use super::ik::{elbow_triangle, Branch};
use super::manipulability::NullSpaceCoeffs;
use super::robot::RobotModel;
use super::tsp::TaskParams;
use rayon::prelude::*;

/// Samples per rayon task.
const CHUNK: usize = 4096;

/// Reduced-parameter inputs (eq. 22), all slices of equal length.
#[derive(Clone, Copy, Debug)]
pub struct BatchInput<'a> {
    /// r_ref [m].
    pub r_ref_m: &'a [f64],
    /// β_ref [rad].
    pub beta_ref_rad: &'a [f64],
    /// γ_EE [rad].
    pub gamma_ee_rad: &'a [f64],
    /// β_EE [rad].
    pub beta_ee_rad: &'a [f64],
    /// λ [rad].
    pub lambda_rad: &'a [f64],
}

/// Slices of unequal length.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LengthMismatch;

impl<'a> BatchInput<'a> {
    fn len(&self) -> Result<usize, LengthMismatch> {
        let n = self.r_ref_m.len();
        let all = [self.beta_ref_rad.len(), self.gamma_ee_rad.len(), self.beta_ee_rad.len(), self.lambda_rad.len()];
        if all.iter().all(|&l| l == n) {
            Ok(n)
        } else {
            Err(LengthMismatch)
        }
    }
}

#[inline]
fn one(robot: &RobotModel, inp: &BatchInput, i: usize, branch: Option<Branch>) -> (f64, bool) {
    let p = TaskParams::from_reduced([inp.r_ref_m[i], inp.beta_ref_rad[i], inp.gamma_ee_rad[i], inp.beta_ee_rad[i]]);
    let Ok(tri) = elbow_triangle(robot, p.r_ref_m) else {
        return (f64::NAN, false);
    };
    let c = NullSpaceCoeffs::with_triangle(robot, &p, tri);
    let (s, cl) = inp.lambda_rad[i].sin_cos();
    let mu = c.mu_squared(cl, s).max(0.0).sqrt();
    let adm = branch.is_some_and(|b| {
        tri.q4_abs_rad <= robot.limits.position_rad[3] && JointFunctions::new(robot, &p, &tri, b, 0.0).admissible_at(cl, s)
    });
    (mu, adm)
}

/// μ for every sample into `mu_out` (NaN where r_ref is unreachable), on all
/// cores. With γ_ref = ψ_EE = 0, which μ does not depend on.
pub fn evaluate_mu(robot: &RobotModel, inp: BatchInput, mu_out: &mut [f64]) -> Result<(), LengthMismatch> {
    let n = inp.len()?;
    if mu_out.len() != n {
        return Err(LengthMismatch);
    }
    mu_out.par_chunks_mut(CHUNK).enumerate().for_each(|(ci, chunk)| {
        let base = ci * CHUNK;
        for (j, o) in chunk.iter_mut().enumerate() {
            *o = one(robot, &inp, base + j, None).0;
        }
    });
    Ok(())
}

/// μ and admissibility (all seven joint limits on `branch`, γ_ref = ψ_EE = 0)
/// for every sample, on all cores.
pub fn evaluate_mu_admissible(
    robot: &RobotModel,
    inp: BatchInput,
    branch: Branch,
    mu_out: &mut [f64],
    admissible_out: &mut [bool],
) -> Result<(), LengthMismatch> {
    let n = inp.len()?;
    if mu_out.len() != n || admissible_out.len() != n {
        return Err(LengthMismatch);
    }
    mu_out.par_chunks_mut(CHUNK).zip(admissible_out.par_chunks_mut(CHUNK)).enumerate().for_each(|(ci, (m, a))| {
        let base = ci * CHUNK;
        for j in 0..m.len() {
            let (mu, adm) = one(robot, &inp, base + j, Some(branch));
            m[j] = mu;
            a[j] = adm;
        }
    });
    Ok(())
}
