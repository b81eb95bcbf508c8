//! Branch-free sine and cosine for the hot loops.
//!
//! Cody–Waite reduction by π/2 (three-part constant from Cephes, the first
//! part with 24 significant bits so q·P1 is exact) and Taylor polynomials of
//! degree 15 / 16 on [−π/4, π/4], whose truncation error is below 2e-17.
//! Agrees with `f64::sin_cos` to ~1e-16 for |x| ≤ 1e5 (tested); the
//! kinematics only feeds it angles of a few turns. Being branch-free, loops
//! over it vectorize. [`sin_cos_fma`] is the same with minimax polynomials
//! and fused operations, for the FMA-compiled kernels; [`atan2`] replaces
//! libm's (correctly rounded, several times slower) one on the hot paths;
//! [`cos_fma`] is a cosine alone for the batch kernel. The FMA forms are
//! written for latency (two-part reduction, Estrin's scheme): the batch
//! loop is bound by its dependency chains, not its operation count.

use super::lanes::Lanes;

// π/2 in three parts (Cody–Waite), the first with 24 significant bits.
// The literals are the exact decimal values of the f64 parts (P1 exact in
// 24 bits is the point), hence the allow.
#[allow(clippy::excessive_precision)]
const P1: f64 = 1.570_796_310_901_641_845_703_125;
#[allow(clippy::excessive_precision)]
const P2: f64 = 1.589_325_471_229_585_673_428e-8;
const P3: f64 = 6.123_233_995_736_766e-17;

/// (sin x, cos x), absolute error ≤ 2e-15 for |x| ≤ 1e5 (tested). No alloc.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    // Adding 1.5·2^52 rounds to an integer (ties to even) and leaves it, as
    // 2^51 + q, in the low mantissa bits: the quadrant without a float→int
    // conversion, which does not vectorize (and `round` is a libm call on
    // baseline x86-64).
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let t = x * core::f64::consts::FRAC_2_PI + SHIFT;
    let q = t - SHIFT;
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
    // 2^51 is a multiple of 4, so the low two bits are q mod 4; the sign
    // flips are bit operations (branch-free, vectorizable)
    <f64 as Lanes>::quadrant(t, s, c)
}

/// (sin x, cos x) as [`sin_cos`] (same quadrants, same accuracy bound),
/// but with Cephes' minimax polynomials (degree 13 / 14) evaluated by fused
/// multiply-adds in Estrin's scheme, and the reduction in two parts: about
/// half the operations, in chains about half as long, for the batch
/// kernels. `f64::mul_add` rounds once wherever it runs, so
/// the result is the same bit for bit on every target; it is only fast
/// where FMA is in hardware (the batch kernels' AVX2/AVX-512 paths), so
/// the scalar hot paths keep [`sin_cos`]. No alloc.
#[inline(always)]
pub fn sin_cos_fma(x: f64) -> (f64, f64) {
    sin_cos_fma_lanes(x)
}

/// [`sin_cos_fma`] on every lane of `x`, the same bits per lane.
#[inline(always)]
pub(crate) fn sin_cos_fma_lanes<L: Lanes>(x: L) -> (L, L) {
    let (k, isa) = (L::splat, x.isa());
    let shift = k(isa, 6_755_399_441_055_744.0);
    let t = x.mul_add(k(isa, core::f64::consts::FRAC_2_PI), shift);
    let q = t.sub(shift);
    let nq = q.neg();
    // Two parts suffice with fused operations: q·(π/2 in f64) is exact in
    // the FMA, and x − q·(π/2) is a multiple of 2^-53 below 1 in magnitude,
    // so exact too; P3 is the rest of π/2 (P1 + P2 is π/2 in f64). One
    // dependent operation less than Cody–Waite's three.
    let r = nq.mul_add(
        k(isa, P3),
        nq.mul_add(k(isa, core::f64::consts::FRAC_PI_2), x),
    );
    let z = r.mul(r);
    // Estrin's scheme for both polynomials (degree 5 in z): the same five
    // fused operations each as Horner's, in a chain of three instead of
    // five, for the batch loops bound by their chains' latency
    let z2 = z.mul(z);
    let sp = z2.mul_add(
        z2.mul_add(
            z.mul_add(
                k(isa, 1.589_623_015_765_465_6e-10),
                k(isa, -2.505_074_776_285_780_7e-8),
            ),
            z.mul_add(
                k(isa, 2.755_731_362_138_572_2e-6),
                k(isa, -1.984_126_982_958_954e-4),
            ),
        ),
        z.mul_add(
            k(isa, 8.333_333_333_322_118e-3),
            k(isa, -0.166_666_666_666_666_3),
        ),
    );
    let cp = z2.mul_add(
        z2.mul_add(
            z.mul_add(
                k(isa, -1.135_853_652_138_768_2e-11),
                k(isa, 2.087_570_084_197_473e-9),
            ),
            z.mul_add(
                k(isa, -2.755_731_417_929_674e-7),
                k(isa, 2.480_158_728_885_170_4e-5),
            ),
        ),
        z.mul_add(
            k(isa, -1.388_888_888_887_305_6e-3),
            k(isa, 4.166_666_666_666_659_5e-2),
        ),
    );
    let s = r.mul(z).mul_add(sp, r);
    let c = z2.mul_add(cp, k(isa, -0.5).mul_add(z, k(isa, 1.0)));
    L::quadrant(t, s, c)
}

/// cos x alone, for kernels that need no sine: reduction by π, not π/2
/// (q = round(x/π), r = x − qπ ∈ [−π/2, π/2], cos x = (−1)^q cos r), so
/// there is no quadrant swap and so no sine polynomial to compute; cos r
/// is one even polynomial of degree 16 (Chebyshev fit of cos √z on
/// z ∈ [0, (π/2)²], error 4e-18 before its coefficients are rounded to
/// f64, 6e-17 after) by fused operations. Absolute error ≤ 2e-15 for
/// |x| ≤ 1e5 (tested), as [`sin_cos_fma`]; 14 multiplies and FMAs
/// against its 19 and its quadrant blends. The same bits on every target.
/// No alloc.
#[inline(always)]
pub fn cos_fma(x: f64) -> f64 {
    cos_fma_lanes(x)
}

/// [`cos_fma`] on every lane of `x`, the same bits per lane.
#[inline(always)]
pub(crate) fn cos_fma_lanes<L: Lanes>(x: L) -> L {
    let (k, isa) = (L::splat, x.isa());
    let shift = k(isa, 6_755_399_441_055_744.0);
    let t = x.mul_add(k(isa, core::f64::consts::FRAC_1_PI), shift);
    let nq = t.sub(shift).neg();
    // π in two parts, exact as in [`sin_cos_fma_lanes`] (both doubled)
    let r = nq.mul_add(
        k(isa, 2.0 * P3),
        nq.mul_add(k(isa, core::f64::consts::PI), x),
    );
    let z = r.mul(r);
    // Estrin's scheme, not Horner's: a chain of 5 dependent operations
    // instead of 8, for two more multiplies; the batch loop that calls
    // this is bound by its chains' latency
    let z2 = z.mul(z);
    let z4 = z2.mul(z2);
    let p01 = z.mul_add(k(isa, -0.499_999_999_999_999_7), k(isa, 1.0));
    let p23 = z.mul_add(
        k(isa, -1.388_888_888_877_298_8e-3),
        k(isa, 4.166_666_666_666_388e-2),
    );
    let p45 = z.mul_add(
        k(isa, -2.755_731_639_101_142e-7),
        k(isa, 2.480_158_727_741_477e-5),
    );
    let p68 = z2.mul_add(
        k(isa, 4.608_976_789_597_796e-14),
        z.mul_add(
            k(isa, -1.146_290_188_200_937_1e-11),
            k(isa, 2.087_656_183_919_406e-9),
        ),
    );
    let c = z4.mul_add(z2.mul_add(p68, p45), z2.mul_add(p23, p01));
    // t = 1.5·2^52 + q: its lowest mantissa bit is q mod 2, the sign flip
    c.negate_odd(t)
}

/// atan2(y, x) ∈ [−π, π], within 2 ulp of `f64::atan2` (tested) and
/// several times faster than libm's correctly rounded one: Cephes' rational
/// approximation of atan (relative error 2.6e-18 on [0, 0.66]) applied to
/// t = min(|x|, |y|) / max(|x|, |y|), or above 0.66 to (t − 1)/(t + 1) with
/// π/4 added, in one division; then folded into the octant by the signs and
/// which of |x|, |y| is larger. Zeros and non-finite arguments go to
/// `f64::atan2`, so those match it exactly. No alloc.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    let mx = y.abs().max(x.abs());
    if !(mx > 0.0 && mx < f64::INFINITY) {
        return y.atan2(x);
    }
    atan2_nonzero(y, x)
}

/// [`atan2`] of N argument pairs `(y[i], x[i])`, the same bits per pair.
/// Branch-free unless some pair has a zero or non-finite largest
/// magnitude (then every pair takes [`atan2`]), so that, compiled for a
/// vector target, the pairs run in vector lanes. No alloc.
#[inline(always)]
pub(crate) fn atan2_many<const N: usize>(y: [f64; N], x: [f64; N]) -> [f64; N] {
    let mut out = [0.0; N];
    let mut regular = true;
    for i in 0..N {
        out[i] = atan2_nonzero(y[i], x[i]);
        let mx = y[i].abs().max(x[i].abs());
        // the test of `atan2`, as a bit and not a branch
        regular &= (mx > 0.0) & (mx < f64::INFINITY);
    }
    if !regular {
        for i in 0..N {
            out[i] = atan2(y[i], x[i]);
        }
    }
    out
}

/// [`atan2`] without its checks, for finite (y, x) ≠ (0, 0) (e.g. unit
/// vectors), where it gives the same bits; branch-free, so a loop over it
/// vectorizes. Zeros give NaN, infinities garbage. No alloc.
#[inline(always)]
pub fn atan2_nonzero(y: f64, x: f64) -> f64 {
    atan2_nonzero_impl::<false>(y, x)
}

/// [`atan2_nonzero`] with its polynomials' products and sums fused
/// (`f64::mul_add`): fewer operations and shorter chains, the same bits on
/// every target, within 2 ulp of `f64::atan2` (tested). Fast only where FMA
/// is in hardware (a libm call each otherwise). No alloc.
#[inline(always)]
pub fn atan2_nonzero_fma(y: f64, x: f64) -> f64 {
    atan2_nonzero_impl::<true>(y, x)
}

#[inline(always)]
fn atan2_nonzero_impl<const FMA: bool>(y: f64, x: f64) -> f64 {
    const PIO2: f64 = core::f64::consts::FRAC_PI_2;
    const PIO4: f64 = core::f64::consts::FRAC_PI_4;
    const PI: f64 = core::f64::consts::PI;
    // π/2 − PIO2 and π − PI: the low parts that the f64 constants lack
    const PIO2_LO: f64 = 6.123_233_995_736_766e-17;
    const PI_LO: f64 = 1.224_646_799_147_353_2e-16;
    let (ay, ax) = (y.abs(), x.abs());
    let swap = ay > ax;
    // Selections without branches: as branches, which way each goes
    // changes from call to call (in the projection's ZYZ angles, the elbow
    // triangle and the admissible set), so they would mispredict.
    let (mn, mx) = (select(swap, ax, ay), select(swap, ay, ax));
    let big = mn > 0.66 * mx;
    let (num, den) = (select(big, mn - mx, mn), select(big, mn + mx, mx));
    let u = num / den;
    let z = u * u;
    // a·z + b for Horner's steps: fused, or rounded twice (x·z − c and
    // x·z + (−c) round alike, so the unfused form keeps its old bits)
    let h = |a: f64, b: f64| if FMA { a.mul_add(z, b) } else { a * z + b };
    let p = h(
        h(
            h(
                h(-0.875_060_860_003_190_4, -16.157_537_187_333_652),
                -75.008_557_923_147_05,
            ),
            -122.886_668_449_013_61,
        ),
        -64.850_219_049_420_25,
    );
    let q = h(
        h(
            h(
                h(z + 24.858_464_901_423_062, 165.027_009_831_698_85),
                432.881_060_491_290_27,
            ),
            485.390_399_635_913_7,
        ),
        194.550_657_148_261_4,
    );
    let at = if FMA {
        (u * z).mul_add(p / q, u)
    } else {
        u + u * z * (p / q)
    };
    let a = select(big, PIO4 + (at + 0.5 * PIO2_LO), at);
    let a = select(swap, (PIO2 - a) + PIO2_LO, a);
    let a = select(x.is_sign_negative(), (PI - a) + PI_LO, a);
    a.copysign(y)
}

/// `if c { a } else { b }`, compiled without a branch (the compiler turns
/// a bit-mask formulation back into one). No alloc.
#[inline(always)]
fn select(c: bool, a: f64, b: f64) -> f64 {
    core::hint::select_unpredictable(c, a, b)
}

/// Beyond this |x| \[rad\] [`sin_cos`] is not accurate (and for huge x its
/// result is not even on the unit circle): [`sin_cos_any`] reduces such
/// arguments first.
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
        // huge arguments, as IK may be given, stay on the circle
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
        let worst = worst_abs_error(super::sin_cos);
        assert!(worst < 2e-15, "worst {worst:e}");
        assert_eq!(super::sin_cos(0.0), (0.0, 1.0));
    }

    /// Worst absolute error of `f` against `f64::sin_cos` over [−1e5, 1e5]
    /// and next to the quadrant boundaries.
    fn worst_abs_error(f: fn(f64) -> (f64, f64)) -> f64 {
        let mut worst = 0.0f64;
        let mut x = -1e5;
        while x < 1e5 {
            let (s, c) = f(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
            x += 0.012_345_678_9;
        }
        for k in -2000..2000 {
            for d in [-1e-12, 0.0, 1e-12] {
                let x = k as f64 * core::f64::consts::FRAC_PI_4 + d;
                let (s, c) = f(x);
                worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
            }
        }
        worst
    }

    #[test]
    fn atan2_agrees_with_std() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut worst_ulps = 0.0f64;
        let mut check = |y: f64, x: f64| {
            let (a, b) = (super::atan2(y, x), y.atan2(x));
            if b == 0.0 || !b.is_finite() {
                assert!(
                    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                    "{y:e} {x:e}"
                );
                return;
            }
            let ulp = f64::EPSILON * b.abs();
            worst_ulps = worst_ulps.max((a - b).abs() / ulp);
            if y.is_finite() && x.is_finite() {
                let f = super::atan2_nonzero_fma(y, x);
                worst_ulps = worst_ulps.max((f - b).abs() / ulp);
            }
        };
        for _ in 0..1_000_000 {
            let (y, x): (f64, f64) = (rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
            check(y, x);
            // wide magnitudes and near-axis directions
            let e = rng.gen_range(-300..300);
            check(y * 10f64.powi(e), x);
            check(y, x * 10f64.powi(e));
        }
        // octant boundaries and the 0.66 switch
        for k in 0..64 {
            let t = k as f64 * core::f64::consts::FRAC_PI_8 / 4.0;
            for d in [-1e-15, 0.0, 1e-15] {
                let (s, c) = (t + d).sin_cos();
                for (sy, sx) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
                    check(sy * s, sx * c);
                    check(sy * c, sx * s);
                }
            }
            check(0.66 * (1.0 + k as f64 * 1e-16), 1.0);
        }
        for (y, x) in [
            (0.0, 0.0),
            (-0.0, 0.0),
            (0.0, -0.0),
            (-0.0, -0.0),
            (0.0, -1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (1.0, -0.0),
            (f64::INFINITY, 1.0),
            (1.0, f64::NEG_INFINITY),
            (f64::NAN, 1.0),
            (1.0, f64::NAN),
        ] {
            check(y, x);
        }
        assert!(worst_ulps <= 2.0, "worst {worst_ulps} ulp");
    }

    #[test]
    fn fma_variant_agrees_with_std() {
        let worst = worst_abs_error(super::sin_cos_fma);
        // relative accuracy near zero, where the batch kernels' small angles are
        let mut rel = 0.0f64;
        let mut x = 1e-300;
        while x < 1.0 {
            rel = rel.max(((super::sin_cos_fma(x).0 - x.sin()) / x.sin()).abs());
            x *= 1.1;
        }
        assert!(worst < 2e-15 && rel < 4e-16, "worst {worst:e}, rel {rel:e}");
        let (s, c) = super::sin_cos_fma(0.0);
        assert_eq!((s, c), (0.0, 1.0));
    }

    #[test]
    fn cos_fma_agrees_with_std() {
        let worst = worst_abs_error(|x| (x.sin(), super::cos_fma(x)));
        // and next to the multiples of π/2 (its reduction's boundaries are
        // the odd ones), where q may round either way
        let mut near = 0.0f64;
        for k in -4000..4000 {
            let x0 = k as f64 * core::f64::consts::FRAC_PI_2;
            let mut x = x0;
            for _ in 0..64 {
                near = near.max((super::cos_fma(x) - x.cos()).abs());
                x = f64::from_bits(x.to_bits() + 1);
            }
        }
        assert!(
            worst < 2e-15 && near < 2e-15,
            "worst {worst:e}, near {near:e}"
        );
        assert_eq!(super::cos_fma(0.0), 1.0);
        assert!(super::cos_fma(f64::NAN).is_nan());
    }

    /// The sine/cosine and the cosine in every lane width (the lockstep
    /// `Pair`, and 4 and 8 lanes where the CPU has them) give the scalar
    /// bits, lane by lane, over arguments in every quadrant.
    #[test]
    fn lane_widths_give_the_scalar_bits() {
        use crate::kinematics::lanes::{Lanes, Pair};
        let xs: Vec<f64> = (0..4096)
            .map(|i| (i as f64 - 2048.0) * 0.0123 + 1e-3)
            .collect();
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
        for w in xs.chunks_exact(2) {
            let Pair(c0, c1) = super::cos_fma_lanes(Pair(w[0], w[1]));
            assert!(same(c0, super::cos_fma(w[0])) && same(c1, super::cos_fma(w[1])));
            let (Pair(s0, s1), Pair(k0, k1)) = super::sin_cos_fma_lanes(Pair(w[0], w[1]));
            let ((t0, u0), (t1, u1)) = (super::sin_cos_fma(w[0]), super::sin_cos_fma(w[1]));
            assert!(same(s0, t0) && same(k0, u0) && same(s1, t1) && same(k1, u1));
        }
        #[cfg(target_arch = "x86_64")]
        {
            use crate::kinematics::lanes::{Avx2Fma, Avx512, V4, V8};
            /// One vector of L::N lanes from `x`: cos, then sin_cos.
            #[inline(always)]
            fn width<L: Lanes>(
                isa: L::Isa,
                x: &[f64],
                c: &mut [f64],
                s: &mut [f64],
                k: &mut [f64],
            ) {
                assert!(x.len() >= L::N && c.len() >= L::N && s.len() >= L::N && k.len() >= L::N);
                // SAFETY: each slice holds N values, as just checked.
                unsafe {
                    let v = L::load(isa, x.as_ptr(), L::N);
                    crate::kinematics::trig::cos_fma_lanes(v).store(c.as_mut_ptr(), L::N);
                    let (sv, kv) = crate::kinematics::trig::sin_cos_fma_lanes(v);
                    sv.store(s.as_mut_ptr(), L::N);
                    kv.store(k.as_mut_ptr(), L::N);
                }
            }
            #[target_feature(enable = "avx2,fma")]
            fn four(isa: Avx2Fma, x: &[f64], c: &mut [f64], s: &mut [f64], k: &mut [f64]) {
                width::<V4>(isa, x, c, s, k)
            }
            #[target_feature(enable = "avx512f")]
            fn eight(isa: Avx512, x: &[f64], c: &mut [f64], s: &mut [f64], k: &mut [f64]) {
                width::<V8>(isa, x, c, s, k)
            }
            // one width's kernel: (x, cos, sin, cos from sin_cos) per chunk
            type Kernel<'a> = &'a dyn Fn(&[f64], &mut [f64], &mut [f64], &mut [f64]);
            let check = |n: usize, f: Kernel| {
                let (mut c, mut s, mut k) = ([0.0; 8], [0.0; 8], [0.0; 8]);
                for w in xs.chunks_exact(n) {
                    f(w, &mut c[..n], &mut s[..n], &mut k[..n]);
                    for i in 0..n {
                        let (t, u) = super::sin_cos_fma(w[i]);
                        assert!(same(c[i], super::cos_fma(w[i])), "{n} lanes, cos {}", w[i]);
                        assert!(
                            same(s[i], t) && same(k[i], u),
                            "{n} lanes, sin_cos {}",
                            w[i]
                        );
                    }
                }
            };
            if let Some(isa) = Avx2Fma::detect() {
                // SAFETY: `isa` exists, so detection found AVX2 and FMA.
                check(4, &|x, c, s, k| unsafe { four(isa, x, c, s, k) });
            }
            if let Some(isa) = Avx512::detect() {
                // SAFETY: `isa` exists, so detection found AVX-512F.
                check(8, &|x, c, s, k| unsafe { eight(isa, x, c, s, k) });
            }
        }
    }
}
