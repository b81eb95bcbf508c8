//! Elementary rotations and the ZYZ Euler extraction (eqs. 23–24).
//!
//! The paper writes passive matrices A_XY (coordinates of Y expressed in X);
//! here every matrix is *active*: `R_b_x` maps coordinates in frame x to frame
//! b, so `R_b_x = A_xb^T`. The paper's `A_z(a)` is our `rot_z(a)^T`.

use super::trig::atan2;
use nalgebra::{Matrix3, Rotation3};

/// Active rotation about z by `a` \[rad\].
#[inline]
pub fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = super::trig::sin_cos_any(a);
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Active rotation about y by `a` \[rad\].
#[inline]
pub fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = super::trig::sin_cos_any(a);
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Wrap an angle to (−π, π].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    use core::f64::consts::PI;
    // fmod is a libm call; below 2π it returns a itself, exactly,
    // so the usual sum of two wrapped angles skips it with the same bits.
    let mut w = if a.abs() < 2.0 * PI {
        a
    } else {
        a % (2.0 * PI)
    };
    if w > PI {
        w -= 2.0 * PI;
    } else if w <= -PI {
        w += 2.0 * PI;
    }
    w
}

/// Euler angles (a, b, c) with `R = rot_z(a) · rot_y(b) · rot_z(c)`, b ∈ [0, π]
/// (eq. 24, active form). When sin b < `SINGULAR_SIN` only a + c is defined:
/// then `a = a_hint` and c takes the rest, so the result still reproduces R.
#[inline]
pub fn zyz_from_matrix(r: &Matrix3<f64>, a_hint: f64) -> (f64, f64, f64) {
    let sb = (r[(0, 2)] * r[(0, 2)] + r[(1, 2)] * r[(1, 2)]).sqrt();
    let b = atan2(sb, r[(2, 2)]);
    if sb > SINGULAR_SIN {
        let a = atan2(r[(1, 2)], r[(0, 2)]);
        let c = atan2(r[(2, 1)], -r[(2, 0)]);
        (a, b, c)
    } else if r[(2, 2)] > 0.0 {
        // R ≈ rot_z(a + c). The hint wrapped first: a huge one would leave
        // c = sum − a with no precision.
        let a = wrap_angle(a_hint);
        let sum = atan2(r[(1, 0)], r[(0, 0)]);
        (a, b, wrap_angle(sum - a))
    } else {
        // R ≈ rot_z(a) rot_y(π) rot_z(c) = [[-cos(a-c), ., .], [-sin(a-c)...]]
        let a = wrap_angle(a_hint);
        let diff = atan2(-r[(1, 0)], -r[(0, 0)]);
        (a, b, wrap_angle(a - diff))
    }
}

/// Below this sin(b), ZYZ angles a and c are not separable (gimbal lock).
///
/// Just above it, a and c each carry an error of about ε/sin b (from entries
/// rounded to ε), so a TCP computed from them can be off by ~ε/sin b · link
/// (about 3 µm at sin q2 = 1.3e-12). A larger threshold such as √ε would
/// break the agreement between IK's split and the closed-form admissible
/// intervals there (a q1 past its limit), which matters more.
pub const SINGULAR_SIN: f64 = 1e-12;

/// `rot_z(a) · rot_y(b) · rot_z(c)` (eq. 23, active form).
#[inline]
pub fn zyz_matrix(a: f64, b: f64, c: f64) -> Matrix3<f64> {
    rot_z(a) * rot_y(b) * rot_z(c)
}

/// Checks that `r` is a rotation to within `tol` (orthonormal, det +1).
pub fn is_rotation(r: &Matrix3<f64>, tol: f64) -> bool {
    let e = r.transpose() * r - Matrix3::identity();
    e.iter().all(|v| v.abs() < tol) && (r.determinant() - 1.0).abs() < tol
}

/// Converts a nalgebra rotation into its matrix (helper for callers).
#[inline]
pub fn matrix_of(r: &Rotation3<f64>) -> Matrix3<f64> {
    *r.matrix()
}

#[cfg(test)]
mod wrap_tests {
    use super::wrap_angle;
    use core::f64::consts::PI;
    use rand::{Rng, SeedableRng};

    fn reference(a: f64) -> f64 {
        let mut w = a % (2.0 * PI);
        if w > PI {
            w -= 2.0 * PI;
        } else if w <= -PI {
            w += 2.0 * PI;
        }
        w
    }

    /// The fmod-free path for |a| < 2π gives the fmod version's bits.
    #[test]
    fn wrap_angle_equals_the_fmod_version_bit_for_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        // each edge and its two neighbouring doubles
        let edges = [PI, -PI, 2.0 * PI, -2.0 * PI, 3.0 * PI, 1e300];
        let near = |x: f64| {
            [
                x,
                f64::from_bits(x.to_bits() + 1),
                f64::from_bits(x.to_bits() - 1),
            ]
        };
        let mut cases: Vec<f64> = edges.iter().flat_map(|&e| near(e)).collect();
        cases.extend([0.0, -0.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
        cases.extend((0..200_000).map(|_| rng.gen_range(-20.0..20.0)));
        for a in cases {
            assert_eq!(wrap_angle(a).to_bits(), reference(a).to_bits(), "{a:e}");
        }
    }
}
