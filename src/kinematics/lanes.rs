//! One arithmetic, three widths: `f64`, and on x86-64 four lanes (AVX2 +
//! FMA) and eight lanes (AVX-512), for the kernels that are written once
//! over [`Lanes`] (the μ² polynomial, the fused sine/cosine).
//!
//! Every operation rounds as its scalar counterpart does (fused
//! multiply-add rounds once; `max` is the instruction's `a > b ? a : b`
//! in every width), so a kernel gives the same bits in every width and on
//! every CPU. That is what lets the sweep and the batch run vector code
//! where the CPU has it and stay bit-identical to the portable code.
//!
//! Soundness by construction: an instruction set is a token type ([`Isa`]:
//! [`Portable`], and on x86-64 `Avx2Fma` and `Avx512`) whose only
//! constructor is its run-time detection, and a vector type can only be
//! built from its token, so holding a `V4` or `V8` proves that this CPU
//! executes its instructions. Each entry point detects once and calls a
//! `#[target_feature]` function that takes the token, so that the lanes'
//! `#[inline(always)]` methods compile into code with those features.

/// An instruction set the code may run: a value of the type exists only
/// where this CPU executes the set (its constructor detects it at run
/// time, or the set is the baseline).
pub(crate) trait Isa: Copy {
    /// The widest lanes of the set, for the kernels over [`Lanes`].
    type Wide: Lanes<Isa = Self>;
}

/// The baseline: scalar code that every CPU runs.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Portable;

impl Isa for Portable {
    type Wide = f64;
}

/// A value of 1, 4 or 8 f64 lanes and the operations the kernels use.
pub(crate) trait Lanes: Copy {
    /// Number of lanes.
    const N: usize;
    /// The instruction set the lanes' operations execute.
    type Isa: Isa;
    /// The token of the set, which exists wherever a lane value does.
    fn isa(self) -> Self::Isa;
    /// All lanes `v`.
    fn splat(isa: Self::Isa, v: f64) -> Self;
    /// Lanes `0..n` (n ≤ N) from `p`, the others 0.
    ///
    /// # Safety
    /// n ≤ N and `p..p+n` is readable (the CPU's features are proved by
    /// `isa`). Debug builds check n ≤ N here; each caller asserts
    /// (`debug_assert!`) that `p..p+n` lies in its slice: a masked load
    /// past a slice's end but inside its allocation reads memory
    /// AddressSanitizer counts as valid.
    unsafe fn load(isa: Self::Isa, p: *const f64, n: usize) -> Self;
    /// Lanes `0..n` (n ≤ N) to `p`.
    ///
    /// # Safety
    /// n ≤ N and `p..p+n` is writable (checked as for [`Lanes::load`]).
    unsafe fn store(self, p: *mut f64, n: usize);
    /// self − o.
    fn sub(self, o: Self) -> Self;
    /// self · o.
    fn mul(self, o: Self) -> Self;
    /// self / o.
    fn div(self, o: Self) -> Self;
    /// self · a + b, rounded once.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// −self.
    fn neg(self) -> Self;
    /// `self > o ? self : o` (so a NaN self gives o, and max(−0, 0) = 0).
    fn max(self, o: Self) -> Self;
    /// √self, correctly rounded.
    fn sqrt(self) -> Self;
    /// Bit i set where lane i has `self > o` (false with a NaN).
    fn gt_mask(self, o: Self) -> u32;
    /// Bit i set where lane i has `self >= o` (false with a NaN).
    fn ge_mask(self, o: Self) -> u32;
    /// The quadrant step of the sine/cosine: `t` holds the quadrant q in its
    /// low mantissa bits; (s, c) = (sin r, cos r) of the reduced argument;
    /// returns (sin x, cos x) = rotate (s, c) by q quarter turns.
    fn quadrant(t: Self, s: Self, c: Self) -> (Self, Self);
    /// `self` negated in the lanes where `t`'s lowest mantissa bit is set:
    /// the cosine's sign step, with t = 1.5·2^52 + q holding q mod 2 there.
    fn negate_odd(self, t: Self) -> Self;
}

impl Lanes for f64 {
    const N: usize = 1;
    type Isa = Portable;
    #[inline(always)]
    fn isa(self) -> Portable {
        Portable
    }
    #[inline(always)]
    fn splat(_: Portable, v: f64) -> Self {
        v
    }
    /// # Safety
    /// As [`Lanes::load`].
    #[inline(always)]
    unsafe fn load(_: Portable, p: *const f64, n: usize) -> Self {
        debug_assert!(n <= 1);
        if n > 0 {
            // SAFETY: n = 1, and the caller's contract makes p..p+1 readable.
            unsafe { *p }
        } else {
            0.0
        }
    }
    /// # Safety
    /// As [`Lanes::store`].
    #[inline(always)]
    unsafe fn store(self, p: *mut f64, n: usize) {
        debug_assert!(n <= 1);
        if n > 0 {
            // SAFETY: n = 1, and the caller's contract makes p..p+1 writable.
            unsafe { *p = self }
        }
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self - o
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self * o
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        self / o
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
    #[inline(always)]
    fn neg(self) -> Self {
        -self
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        if self > o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn gt_mask(self, o: Self) -> u32 {
        (self > o) as u32
    }
    #[inline(always)]
    fn ge_mask(self, o: Self) -> u32 {
        (self >= o) as u32
    }
    #[inline(always)]
    fn quadrant(t: Self, s: Self, c: Self) -> (Self, Self) {
        // t = 1.5·2^52 + q: the low two mantissa bits are q mod 4
        let qi = t.to_bits();
        let (s0, c0) = if qi & 1 != 0 { (c, s) } else { (s, c) };
        let s_sign = (qi & 2) << 62;
        let c_sign = (qi.wrapping_add(1) & 2) << 62;
        (
            f64::from_bits(s0.to_bits() ^ s_sign),
            f64::from_bits(c0.to_bits() ^ c_sign),
        )
    }
    #[inline(always)]
    fn negate_odd(self, t: Self) -> Self {
        f64::from_bits(self.to_bits() ^ (t.to_bits() << 63))
    }
}

/// Two `f64` values carried through a [`Lanes`] kernel in lockstep, each
/// step of the two evaluations next to the other's: for a scalar loop that
/// the compiler vectorizes (the batch), where two evaluations of one kernel
/// then share each constant's broadcast. The same bits as `f64`, per value.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pair(pub f64, pub f64);

impl Lanes for Pair {
    const N: usize = 2;
    type Isa = Portable;
    #[inline(always)]
    fn isa(self) -> Portable {
        Portable
    }
    #[inline(always)]
    fn splat(_: Portable, v: f64) -> Self {
        Pair(v, v)
    }
    /// # Safety
    /// As [`Lanes::load`].
    #[inline(always)]
    unsafe fn load(isa: Portable, p: *const f64, n: usize) -> Self {
        debug_assert!(n <= 2);
        // SAFETY: the caller's contract makes p..p+n readable: value 0 is
        // read only if n ≥ 1, value 1 only if n = 2 (a wrapping offset, so
        // that computing p + 1 is defined for any n).
        unsafe {
            Pair(
                f64::load(isa, p, n.min(1)),
                f64::load(isa, p.wrapping_add(1), n.saturating_sub(1)),
            )
        }
    }
    /// # Safety
    /// As [`Lanes::store`].
    #[inline(always)]
    unsafe fn store(self, p: *mut f64, n: usize) {
        debug_assert!(n <= 2);
        // SAFETY: the caller's contract makes p..p+n writable: value 0 is
        // written only if n ≥ 1, value 1 only if n = 2 (offset as in `load`).
        unsafe {
            self.0.store(p, n.min(1));
            self.1.store(p.wrapping_add(1), n.saturating_sub(1));
        }
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Pair(self.0 - o.0, self.1 - o.1)
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Pair(self.0 * o.0, self.1 * o.1)
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        Pair(self.0 / o.0, self.1 / o.1)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Pair(self.0.mul_add(a.0, b.0), self.1.mul_add(a.1, b.1))
    }
    #[inline(always)]
    fn neg(self) -> Self {
        Pair(-self.0, -self.1)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Pair(Lanes::max(self.0, o.0), Lanes::max(self.1, o.1))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Pair(self.0.sqrt(), self.1.sqrt())
    }
    #[inline(always)]
    fn gt_mask(self, o: Self) -> u32 {
        self.0.gt_mask(o.0) | (self.1.gt_mask(o.1) << 1)
    }
    #[inline(always)]
    fn ge_mask(self, o: Self) -> u32 {
        self.0.ge_mask(o.0) | (self.1.ge_mask(o.1) << 1)
    }
    #[inline(always)]
    fn quadrant(t: Self, s: Self, c: Self) -> (Self, Self) {
        let (s0, c0) = f64::quadrant(t.0, s.0, c.0);
        let (s1, c1) = f64::quadrant(t.1, s.1, c.1);
        (Pair(s0, s1), Pair(c0, c1))
    }
    #[inline(always)]
    fn negate_odd(self, t: Self) -> Self {
        Pair(self.0.negate_odd(t.0), self.1.negate_odd(t.1))
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use x86::{Avx2Fma, Avx512, V4};
// (the kernels reach eight lanes as `<Avx512 as Isa>::Wide`)
#[cfg(all(target_arch = "x86_64", test))]
pub(crate) use x86::V8;

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! The x86-64 tokens and vectors. Their fields are private to this
    //! module, which builds a token only in its `detect` (and from a
    //! token or vector that proves at least as much), and a vector only
    //! from a token or from other vectors of its type: so wherever a `V4`
    //! exists, `Avx2Fma::detect` has found AVX2 and FMA, and wherever a
    //! `V8` exists, `Avx512::detect` has found AVX-512F/DQ. That is the
    //! proof each `unsafe` block below cites as "a V4 (V8) exists".

    use super::{Isa, Lanes};
    use core::arch::x86_64::*;

    /// Proof that this CPU has AVX2 and FMA.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Avx2Fma(());

    impl Avx2Fma {
        /// The token if this CPU has AVX2 and FMA (detected at run time;
        /// the answer is cached by the standard library).
        #[inline]
        pub(crate) fn detect() -> Option<Self> {
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                Some(Avx2Fma(()))
            } else {
                None
            }
        }
    }

    impl Isa for Avx2Fma {
        type Wide = V4;
    }

    /// Proof that this CPU has AVX-512F and AVX-512DQ, and AVX2 and FMA
    /// (every AVX-512 CPU has them; detected all the same, so that the
    /// token can vouch for [`Avx2Fma`] too).
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Avx512(());

    impl Avx512 {
        /// The token if this CPU has AVX-512F, AVX-512DQ, AVX2 and FMA
        /// (detected at run time; cached by the standard library).
        #[inline]
        pub(crate) fn detect() -> Option<Self> {
            if is_x86_feature_detected!("avx512f")
                && is_x86_feature_detected!("avx512dq")
                && is_x86_feature_detected!("avx2")
                && is_x86_feature_detected!("fma")
            {
                Some(Avx512(()))
            } else {
                None
            }
        }

        /// The AVX2 + FMA token: `Avx512::detect` found those features too.
        #[inline(always)]
        pub(crate) fn avx2_fma(self) -> Avx2Fma {
            Avx2Fma(())
        }
    }

    impl Isa for Avx512 {
        type Wide = V8;
    }

    /// Four lanes, built only from an [`Avx2Fma`] token.
    #[derive(Clone, Copy)]
    pub(crate) struct V4(__m256d);

    /// Eight lanes, built only from an [`Avx512`] token.
    #[derive(Clone, Copy)]
    pub(crate) struct V8(__m512d);

    /// Lanes `0..n` set (all bits), the others clear: the mask of a
    /// partial [`V4`] load or store (n < 4). The token is the proof.
    #[inline(always)]
    fn tail_mask(_: Avx2Fma, n: usize) -> __m256i {
        // SAFETY: an Avx2Fma token exists, so the CPU has AVX2; register
        // operations only.
        unsafe { _mm256_cmpgt_epi64(_mm256_set1_epi64x(n as i64), _mm256_setr_epi64x(0, 1, 2, 3)) }
    }

    impl Lanes for V4 {
        const N: usize = 4;
        type Isa = Avx2Fma;
        #[inline(always)]
        fn isa(self) -> Avx2Fma {
            // a V4 exists only where an Avx2Fma token does (see the module)
            Avx2Fma(())
        }
        #[inline(always)]
        fn splat(_: Avx2Fma, v: f64) -> Self {
            // SAFETY: the token proves the CPU has AVX2 and FMA; register
            // operations only.
            V4(unsafe { _mm256_set1_pd(v) })
        }
        /// # Safety
        /// As [`Lanes::load`].
        #[inline(always)]
        unsafe fn load(isa: Avx2Fma, p: *const f64, n: usize) -> Self {
            debug_assert!(n <= Self::N);
            if n >= 4 {
                // SAFETY: the token proves AVX; n ≥ 4 = N and the caller's
                // contract (n ≤ N) make p..p+4 readable.
                return V4(unsafe { _mm256_loadu_pd(p) });
            }
            // A masked load (masked-off lanes read 0 and never fault), not a
            // copy of n values: that one is a memcpy call with a vzeroupper,
            // and every slice's tail takes it.
            // SAFETY: the token proves AVX; the caller's contract makes the
            // n < 4 lanes the mask selects readable, and masked-off lanes
            // are not accessed.
            V4(unsafe { _mm256_maskload_pd(p, tail_mask(isa, n)) })
        }
        /// # Safety
        /// As [`Lanes::store`].
        #[inline(always)]
        unsafe fn store(self, p: *mut f64, n: usize) {
            debug_assert!(n <= Self::N);
            if n >= 4 {
                // SAFETY: a V4 exists, so the CPU has AVX; n ≥ 4 = N and the
                // caller's contract (n ≤ N) make p..p+4 writable.
                return unsafe { _mm256_storeu_pd(p, self.0) };
            }
            // SAFETY: a V4 exists, so the CPU has AVX; the caller's
            // contract makes the n < 4 lanes the mask selects writable, and
            // masked-off lanes are not written.
            unsafe { _mm256_maskstore_pd(p, tail_mask(self.isa(), n), self.0) }
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            // SAFETY: a V4 exists, so the CPU has AVX2 and FMA; registers only.
            V4(unsafe { _mm256_sub_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            // SAFETY: a V4 exists, so the CPU has AVX2 and FMA; registers only.
            V4(unsafe { _mm256_mul_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            // SAFETY: a V4 exists, so the CPU has AVX2 and FMA; registers only.
            V4(unsafe { _mm256_div_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            // SAFETY: a V4 exists, so the CPU has AVX2 and FMA; registers only.
            V4(unsafe { _mm256_fmadd_pd(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn neg(self) -> Self {
            // SAFETY: a V4 exists, so the CPU has AVX2 and FMA; registers only.
            V4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // SAFETY: a V4 exists, so the CPU has AVX2 and FMA; registers only.
            V4(unsafe { _mm256_max_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            // SAFETY: a V4 exists, so the CPU has AVX2 and FMA; registers only.
            V4(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn gt_mask(self, o: Self) -> u32 {
            // SAFETY: a V4 exists, so the CPU has AVX2 and FMA; registers only.
            unsafe { _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0)) as u32 }
        }
        #[inline(always)]
        fn ge_mask(self, o: Self) -> u32 {
            // SAFETY: a V4 exists, so the CPU has AVX2 and FMA; registers only.
            unsafe { _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(self.0, o.0)) as u32 }
        }
        #[inline(always)]
        fn quadrant(t: Self, s: Self, c: Self) -> (Self, Self) {
            // SAFETY: a V4 exists, so the CPU has AVX2 and FMA; registers only.
            unsafe {
                let qi = _mm256_castpd_si256(t.0);
                let one = _mm256_set1_epi64x(1);
                let two = _mm256_set1_epi64x(2);
                let odd = _mm256_castsi256_pd(_mm256_cmpeq_epi64(_mm256_and_si256(qi, one), one));
                let s0 = _mm256_blendv_pd(s.0, c.0, odd);
                let c0 = _mm256_blendv_pd(c.0, s.0, odd);
                let s_sign = _mm256_slli_epi64::<62>(_mm256_and_si256(qi, two));
                let c_sign =
                    _mm256_slli_epi64::<62>(_mm256_and_si256(_mm256_add_epi64(qi, one), two));
                (
                    V4(_mm256_castsi256_pd(_mm256_xor_si256(
                        _mm256_castpd_si256(s0),
                        s_sign,
                    ))),
                    V4(_mm256_castsi256_pd(_mm256_xor_si256(
                        _mm256_castpd_si256(c0),
                        c_sign,
                    ))),
                )
            }
        }
        #[inline(always)]
        fn negate_odd(self, t: Self) -> Self {
            // SAFETY: a V4 exists, so the CPU has AVX2 and FMA; registers only.
            unsafe {
                let sign = _mm256_slli_epi64::<63>(_mm256_castpd_si256(t.0));
                V4(_mm256_castsi256_pd(_mm256_xor_si256(
                    _mm256_castpd_si256(self.0),
                    sign,
                )))
            }
        }
    }

    impl Lanes for V8 {
        const N: usize = 8;
        type Isa = Avx512;
        #[inline(always)]
        fn isa(self) -> Avx512 {
            // a V8 exists only where an Avx512 token does (see the module)
            Avx512(())
        }
        #[inline(always)]
        fn splat(_: Avx512, v: f64) -> Self {
            // SAFETY: the token proves the CPU has AVX-512F; register
            // operations only.
            V8(unsafe { _mm512_set1_pd(v) })
        }
        /// # Safety
        /// As [`Lanes::load`].
        #[inline(always)]
        unsafe fn load(_: Avx512, p: *const f64, n: usize) -> Self {
            debug_assert!(n <= Self::N);
            if n >= 8 {
                // SAFETY: the token proves AVX-512F; n ≥ 8 = N and the
                // caller's contract (n ≤ N) make p..p+8 readable.
                return V8(unsafe { _mm512_loadu_pd(p) });
            }
            let m = ((1u32 << n) - 1) as __mmask8;
            // SAFETY: the token proves AVX-512F; the caller's contract
            // makes the n < 8 lanes of the mask readable, and masked-off
            // lanes are not read.
            V8(unsafe { _mm512_maskz_loadu_pd(m, p) })
        }
        /// # Safety
        /// As [`Lanes::store`].
        #[inline(always)]
        unsafe fn store(self, p: *mut f64, n: usize) {
            debug_assert!(n <= Self::N);
            if n >= 8 {
                // SAFETY: a V8 exists, so the CPU has AVX-512F; n ≥ 8 = N
                // and the caller's contract (n ≤ N) make p..p+8 writable.
                return unsafe { _mm512_storeu_pd(p, self.0) };
            }
            let m = ((1u32 << n) - 1) as __mmask8;
            // SAFETY: a V8 exists, so the CPU has AVX-512F; the caller's
            // contract makes the n < 8 lanes of the mask writable, and
            // masked-off lanes are not written.
            unsafe { _mm512_mask_storeu_pd(p, m, self.0) }
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            // SAFETY: a V8 exists, so the CPU has AVX-512F; registers only.
            V8(unsafe { _mm512_sub_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            // SAFETY: a V8 exists, so the CPU has AVX-512F; registers only.
            V8(unsafe { _mm512_mul_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            // SAFETY: a V8 exists, so the CPU has AVX-512F; registers only.
            V8(unsafe { _mm512_div_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            // SAFETY: a V8 exists, so the CPU has AVX-512F; registers only.
            V8(unsafe { _mm512_fmadd_pd(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn neg(self) -> Self {
            // SAFETY: a V8 exists, so the CPU has AVX-512F; registers only.
            V8(unsafe {
                _mm512_castsi512_pd(_mm512_xor_si512(
                    _mm512_castpd_si512(self.0),
                    _mm512_set1_epi64(i64::MIN),
                ))
            })
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // SAFETY: a V8 exists, so the CPU has AVX-512F; registers only.
            V8(unsafe { _mm512_max_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            // SAFETY: a V8 exists, so the CPU has AVX-512F; registers only.
            V8(unsafe { _mm512_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn gt_mask(self, o: Self) -> u32 {
            // SAFETY: a V8 exists, so the CPU has AVX-512F; registers only.
            unsafe { _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, o.0) as u32 }
        }
        #[inline(always)]
        fn ge_mask(self, o: Self) -> u32 {
            // SAFETY: a V8 exists, so the CPU has AVX-512F; registers only.
            unsafe { _mm512_cmp_pd_mask::<_CMP_GE_OQ>(self.0, o.0) as u32 }
        }
        #[inline(always)]
        fn quadrant(t: Self, s: Self, c: Self) -> (Self, Self) {
            // SAFETY: a V8 exists, so the CPU has AVX-512F; registers only.
            unsafe {
                let qi = _mm512_castpd_si512(t.0);
                let one = _mm512_set1_epi64(1);
                let two = _mm512_set1_epi64(2);
                let odd = _mm512_test_epi64_mask(qi, one);
                let s0 = _mm512_mask_blend_pd(odd, s.0, c.0);
                let c0 = _mm512_mask_blend_pd(odd, c.0, s.0);
                let s_sign = _mm512_slli_epi64::<62>(_mm512_and_si512(qi, two));
                let c_sign =
                    _mm512_slli_epi64::<62>(_mm512_and_si512(_mm512_add_epi64(qi, one), two));
                (
                    V8(_mm512_castsi512_pd(_mm512_xor_si512(
                        _mm512_castpd_si512(s0),
                        s_sign,
                    ))),
                    V8(_mm512_castsi512_pd(_mm512_xor_si512(
                        _mm512_castpd_si512(c0),
                        c_sign,
                    ))),
                )
            }
        }
        #[inline(always)]
        fn negate_odd(self, t: Self) -> Self {
            // SAFETY: a V8 exists, so the CPU has AVX-512F; registers only.
            unsafe {
                let sign = _mm512_slli_epi64::<63>(_mm512_castpd_si512(t.0));
                V8(_mm512_castsi512_pd(_mm512_xor_si512(
                    _mm512_castpd_si512(self.0),
                    sign,
                )))
            }
        }
    }
}
