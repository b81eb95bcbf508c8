//! Branch-free sine and cosine for the hot loops.
//!
//! Cody–Waite reduction by π/2 (three-part constant from Cephes, the first
//! part with 24 significant bits so q·P1 is exact) and Taylor polynomials of
//! degree 15 / 16 on [−π/4, π/4], whose truncation error is below 2e-17.
//! Agrees with `f64::sin_cos` to ~1e-16 for |x| ≤ 1e5 (tested); the
//! kinematics only feeds it angles of a few turns. Being branch-free, loops
//! over it vectorize.

/// (sin x, cos x), absolute error ≤ 2e-15 for |x| ≤ 1e5 (tested). No alloc.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    const P1: f64 = 1.570_796_310_901_641_845_703_125;
    const P2: f64 = 1.589_325_471_229_585_673_428e-8;
    const P3: f64 = 6.123_233_995_736_766e-17;
    let q = (x * core::f64::consts::FRAC_2_PI).round();
    let r = ((x - q * P1) - q * P2) - q * P3;
    let r2 = r * r;
    let s = r + r
        * r2
        * (-0.166_666_666_666_666_66
            + r2 * (0.008_333_333_333_333_333
                + r2 * (-0.000_198_412_698_412_698_4
                    + r2 * (2.755_731_922_398_589_3e-6
                        + r2 * (-2.505_210_838_544_172e-8
                            + r2 * (1.605_904_383_682_161_3e-10
                                + r2 * -7.647_163_731_819_816e-13))))));
    let c = 1.0
        + r2 * (-0.5
            + r2 * (0.041_666_666_666_666_664
                + r2 * (-0.001_388_888_888_888_889
                    + r2 * (2.480_158_730_158_73e-5
                        + r2 * (-2.755_731_922_398_589e-7
                            + r2 * (2.087_675_698_786_81e-9
                                + r2 * (-1.147_074_559_772_972_5e-11
                                    + r2 * 4.779_477_332_387_385e-14)))))));
    let qi = q as i64;
    let (s0, c0) = if qi & 1 != 0 { (c, s) } else { (s, c) };
    (
        if qi & 2 != 0 { -s0 } else { s0 },
        if qi.wrapping_add(1) & 2 != 0 { -c0 } else { c0 },
    )
}

/// Beyond this |x| [rad] [`sin_cos`] is not accurate (and for huge x it
/// returns NaN): [`sin_cos_any`] reduces such arguments first.
pub const FAST_RANGE_RAD: f64 = 1e5;

/// (sin x, cos x) for any finite x: [`sin_cos`] after reducing arguments
/// beyond [`FAST_RANGE_RAD`] by `x % TAU` (exact fmod by the f64 2π; the
/// angle error, |x|·4e-17, is below x's own resolution of |x|·2.2e-16). For the scalar entry
/// points that take caller-supplied angles (IK's λ, the elementary
/// rotations, μ(λ)); the hot loops keep the branch-free [`sin_cos`]. No alloc.
#[inline(always)]
pub fn sin_cos_any(x: f64) -> (f64, f64) {
    if x.abs() <= FAST_RANGE_RAD {
        sin_cos(x)
    } else {
        sin_cos(x % core::f64::consts::TAU)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn any_argument_gives_a_point_on_the_unit_circle() {
        // found by the kinematics fuzz target: IK at λ ≈ -5e190 gave NaN joints
        for x in [-4.98e190, 1e300, f64::MAX, -f64::MAX, 1e17, -1e16] {
            let (s, c) = super::sin_cos_any(x);
            assert!((s * s + c * c - 1.0).abs() < 1e-12, "x={x:e}: ({s}, {c})");
        }
        for x in [123456.789, -1e5 - 0.5, 3.3e7, -9.9e8] {
            let (s, c) = super::sin_cos_any(x);
            let (s0, c0) = x.sin_cos();
            assert!(
                (s - s0).abs() < 1e-6 && (c - c0).abs() < 1e-6,
                "x={x:e}: ({s}, {c}) vs ({s0}, {c0})"
            );
        }
        assert!(super::sin_cos_any(f64::NAN).0.is_nan());
    }

    #[test]
    fn agrees_with_std() {
        let mut worst = 0.0f64;
        let mut x = -1e5;
        while x < 1e5 {
            let (s, c) = super::sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
            x += 0.012_345_678_9;
        }
        for k in -2000..2000 {
            // near the quadrant boundaries
            for d in [-1e-12, 0.0, 1e-12] {
                let x = k as f64 * core::f64::consts::FRAC_PI_4 + d;
                let (s, c) = super::sin_cos(x);
                worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
            }
        }
        assert!(worst < 2e-15, "worst {worst:e}");
        let (s, c) = super::sin_cos(0.0);
        assert_eq!((s, c), (0.0, 1.0));
    }
}
