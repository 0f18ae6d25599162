//! `W` f32 lanes and their masks, every operation one IEEE operation per lane. The code using
//! them is written once, generic over `W`, and compiled per level (`super::Isa`). On x86-64 each
//! operation is written with the instructions of its width: SSE on 4 lanes, AVX on 8 and
//! AVX-512 on 16 (one 512-bit register; comparisons go through a mask register and back to a
//! lane mask). The compiler is not trusted to vectorise array loops here: it splits them into
//! 4-wide, 2-wide and scalar pieces. Elsewhere the operations are plain loops.
//! `min`/`max` and the comparisons have the SSE instructions' NaN rules, so code ported from them
//! answers alike.
//!
//! Width 8 uses AVX instructions and 16 AVX-512 ones: they run only inside the AVX2 and AVX-512
//! levels' kernels (`Isa::run_kernel`), or where the caller has checked that the CPU supports the
//! level (`Isa::supported`).
//! Reads and writes only its arguments.

use glam::Vec3A;
#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// `W` f32 lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub struct F32s<const W: usize>(pub [f32; W]);

/// `W` lane flags, each all ones (true) or all zeros, as a comparison instruction writes them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(transparent)]
pub struct Mask<const W: usize>(pub [u32; W]);

const SIGN: u32 = 0x8000_0000;

/// `out[i] = op(in_1[i], ..)` over `W` lanes of 32-bit values: the AVX expression on 8 lanes at
/// a time where W is a multiple of 8, the SSE one on 4 where it is a multiple of 4, else (and off
/// x86-64) the scalar one lane by lane; each names its inputs. The inputs and the output are
/// pointers to `W` 32-bit values. Written without closures, so nothing stands between the
/// intrinsics and the kernel they are inlined into.
macro_rules! lanewise {
    ($out:expr; $($in:expr),+; |$($sp:ident),+| $sse:expr, |$($ap:ident),+| $avx:expr,
     |$($zp:ident),+| $avx512:expr, |$($xp:ident),+| $scalar:expr) => {{
        let out: *mut f32 = $out;
        #[cfg(target_arch = "x86_64")]
        // SAFETY: every pointer covers W values; AVX and AVX-512 run only at widths that only
        // their levels use (see the module header).
        unsafe {
            if W.is_multiple_of(16) {
                let mut c = 0;
                while c < W {
                    let ($($zp,)+) = ($(_mm512_loadu_ps($in.add(c)),)+);
                    _mm512_storeu_ps(out.add(c), $avx512);
                    c += 16;
                }
            } else if W.is_multiple_of(8) {
                let mut c = 0;
                while c < W {
                    let ($($ap,)+) = ($(_mm256_loadu_ps($in.add(c)),)+);
                    _mm256_storeu_ps(out.add(c), $avx);
                    c += 8;
                }
            } else if W.is_multiple_of(4) {
                let mut c = 0;
                while c < W {
                    let ($($sp,)+) = ($(_mm_loadu_ps($in.add(c)),)+);
                    _mm_storeu_ps(out.add(c), $sse);
                    c += 4;
                }
            } else {
                for i in 0..W {
                    let ($($xp,)+): ($(lanewise!(@f32 $xp),)+) = ($(*$in.add(i),)+);
                    *out.add(i) = $scalar;
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        // SAFETY: every pointer covers W values.
        unsafe {
            for i in 0..W {
                let ($($xp,)+): ($(lanewise!(@f32 $xp),)+) = ($(*$in.add(i),)+);
                *out.add(i) = $scalar;
            }
        }
    }};
    (@f32 $x:ident) => { f32 };
}

/// A lane-wise f32 operation returning `F32s`.
macro_rules! float_op {
    ($($in:expr),+; $($ops:tt)+) => {{
        let mut r = [0.0f32; W];
        lanewise!(r.as_mut_ptr(); $($in.0.as_ptr() as *const f32),+; $($ops)+);
        F32s(r)
    }};
}

/// A lane-wise operation returning a `Mask` (the scalar form returns the lane's bits as f32).
macro_rules! mask_op {
    ($($in:expr),+; $($ops:tt)+) => {{
        let mut r = [0u32; W];
        lanewise!(r.as_mut_ptr() as *mut f32; $($in.0.as_ptr() as *const f32),+; $($ops)+);
        Mask(r)
    }};
}

/// An AVX-512 comparison's mask register as lanes of all ones or zeros.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn lanes512(k: __mmask16) -> __m512 {
    // SAFETY: the caller's (AVX-512 DQ, which the avx512 level requires).
    unsafe { _mm512_castsi512_ps(_mm512_movm_epi32(k)) }
}

/// Bits of `a` where `m` has ones, of `b` elsewhere (one ternary-logic instruction: "m ? a : b").
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn bit_select512(m: __m512, a: __m512, b: __m512) -> __m512 {
    // SAFETY: the caller's (AVX-512 F).
    unsafe {
        _mm512_castsi512_ps(_mm512_ternarylogic_epi32::<0xCA>(
            _mm512_castps_si512(m),
            _mm512_castps_si512(a),
            _mm512_castps_si512(b),
        ))
    }
}

/// A scalar comparison's answer as lane bits.
#[inline(always)]
fn flag(b: bool) -> f32 {
    f32::from_bits((b as u32).wrapping_neg())
}

/// The lane's f32 bits as a mask lane's bits and back.
#[inline(always)]
fn bits_op(a: f32, b: f32, f: impl Fn(u32, u32) -> u32) -> f32 {
    f32::from_bits(f(a.to_bits(), b.to_bits()))
}

/// The x, y and z of `W` vectors in lanes: lane l holds `v[l]` (`transpose4` of the vectors'
/// 16 bytes, the padding dropped).
#[inline(always)]
pub fn transpose_xyz<const W: usize>(v: [&Vec3A; W]) -> [F32s<W>; 3] {
    // SAFETY: a `Vec3A` is four 16-byte aligned f32 (the fourth is padding, loaded and dropped).
    let [x, y, z, _] = unsafe { transpose4_at(v.map(|p| p as *const Vec3A as *const f32)) };
    [x, y, z]
}

/// `transpose_xyz` of the x, y, z at each pointer (a fourth value after them is read and
/// dropped).
///
/// # Safety
/// Each pointer must be valid for reading 16 bytes.
#[inline(always)]
pub unsafe fn transpose_xyz_at<const W: usize>(v: [*const f32; W]) -> [F32s<W>; 3] {
    // SAFETY: as the caller promises.
    let [x, y, z, _] = unsafe { transpose4_at(v) };
    [x, y, z]
}

/// The four columns of `W` rows of four 32-bit values in lanes: lane l of column k holds
/// `rows[l][k]`.
#[inline(always)]
pub fn transpose4<const W: usize>(rows: [&[f32; 4]; W]) -> [F32s<W>; 4] {
    // SAFETY: every pointer is to four f32.
    unsafe { transpose4_at(rows.map(|r| r.as_ptr())) }
}

/// `transpose4` of the four f32 at each pointer. On x86-64 the rows are loaded whole and
/// transposed four (SSE) or eight (AVX) at a time, not inserted one value at a time; the values
/// are moved, never computed.
///
/// # Safety
/// Each pointer must be valid for reading 16 bytes.
#[inline(always)]
unsafe fn transpose4_at<const W: usize>(v: [*const f32; W]) -> [F32s<W>; 4] {
    let mut out = [F32s::splat(0.0); 4];
    #[cfg(target_arch = "x86_64")]
    // SAFETY: every store covers lanes c..c+4 or c..c+8 of a W-lane output; AVX runs only at
    // widths that only AVX levels use (see the module header).
    unsafe {
        let (x, y, z, w) = (
            out[0].0.as_mut_ptr(),
            out[1].0.as_mut_ptr(),
            out[2].0.as_mut_ptr(),
            out[3].0.as_mut_ptr(),
        );
        if W.is_multiple_of(8) {
            let mut c = 0;
            while c < W {
                // Lanes c + k (low half) and c + 4 + k (high half) in one register each.
                let a = _mm256_insertf128_ps::<1>(
                    _mm256_castps128_ps256(_mm_loadu_ps(v[c])),
                    _mm_loadu_ps(v[c + 4]),
                );
                let b = _mm256_insertf128_ps::<1>(
                    _mm256_castps128_ps256(_mm_loadu_ps(v[c + 1])),
                    _mm_loadu_ps(v[c + 5]),
                );
                let d = _mm256_insertf128_ps::<1>(
                    _mm256_castps128_ps256(_mm_loadu_ps(v[c + 2])),
                    _mm_loadu_ps(v[c + 6]),
                );
                let e = _mm256_insertf128_ps::<1>(
                    _mm256_castps128_ps256(_mm_loadu_ps(v[c + 3])),
                    _mm_loadu_ps(v[c + 7]),
                );
                // (x0 x1 y0 y1), (z0 z1 w0 w1), (x2 x3 y2 y3), (z2 z3 w2 w3) per half.
                let ab_lo = _mm256_castps_pd(_mm256_unpacklo_ps(a, b));
                let ab_hi = _mm256_castps_pd(_mm256_unpackhi_ps(a, b));
                let de_lo = _mm256_castps_pd(_mm256_unpacklo_ps(d, e));
                let de_hi = _mm256_castps_pd(_mm256_unpackhi_ps(d, e));
                _mm256_storeu_ps(x.add(c), _mm256_castpd_ps(_mm256_unpacklo_pd(ab_lo, de_lo)));
                _mm256_storeu_ps(y.add(c), _mm256_castpd_ps(_mm256_unpackhi_pd(ab_lo, de_lo)));
                _mm256_storeu_ps(z.add(c), _mm256_castpd_ps(_mm256_unpacklo_pd(ab_hi, de_hi)));
                _mm256_storeu_ps(w.add(c), _mm256_castpd_ps(_mm256_unpackhi_pd(ab_hi, de_hi)));
                c += 8;
            }
            return out;
        } else if W.is_multiple_of(4) {
            let mut c = 0;
            while c < W {
                let (a, b) = (_mm_loadu_ps(v[c]), _mm_loadu_ps(v[c + 1]));
                let (d, e) = (_mm_loadu_ps(v[c + 2]), _mm_loadu_ps(v[c + 3]));
                let ab_lo = _mm_unpacklo_ps(a, b);
                let ab_hi = _mm_unpackhi_ps(a, b);
                let de_lo = _mm_unpacklo_ps(d, e);
                let de_hi = _mm_unpackhi_ps(d, e);
                _mm_storeu_ps(x.add(c), _mm_movelh_ps(ab_lo, de_lo));
                _mm_storeu_ps(y.add(c), _mm_movehl_ps(de_lo, ab_lo));
                _mm_storeu_ps(z.add(c), _mm_movelh_ps(ab_hi, de_hi));
                _mm_storeu_ps(w.add(c), _mm_movehl_ps(de_hi, ab_hi));
                c += 4;
            }
            return out;
        }
    }
    for (l, &p) in v.iter().enumerate() {
        for (k, column) in out.iter_mut().enumerate() {
            // SAFETY: the caller's.
            column.0[l] = unsafe { *p.add(k) };
        }
    }
    out
}

impl<const W: usize> F32s<W> {
    #[inline(always)]
    pub fn splat(x: f32) -> Self {
        F32s([x; W])
    }

    #[inline(always)]
    pub fn from_fn(mut f: impl FnMut(usize) -> f32) -> Self {
        let mut r = [0.0; W];
        for (i, x) in r.iter_mut().enumerate() {
            *x = f(i);
        }
        F32s(r)
    }

    /// The first `W` values of `s`.
    #[inline(always)]
    pub fn from_slice(s: &[f32]) -> Self {
        let s = &s[..W];
        let mut r = [0.0; W];
        r.copy_from_slice(s);
        F32s(r)
    }

    #[inline(always)]
    pub fn to_array(self) -> [f32; W] {
        self.0
    }

    #[inline(always)]
    pub fn sqrt(self) -> Self {
        float_op!(self; |a| _mm_sqrt_ps(a), |a| _mm256_sqrt_ps(a), |a| _mm512_sqrt_ps(a), |a| a.sqrt())
    }

    /// |x| (clears the sign bit).
    #[inline(always)]
    pub fn abs(self) -> Self {
        let m = F32s::<W>::splat(f32::from_bits(!SIGN));
        float_op!(self, m; |a, m| _mm_and_ps(a, m), |a, m| _mm256_and_ps(a, m),
            |a, m| _mm512_and_ps(a, m), |a, m| bits_op(a, m, |a, m| a & m))
    }

    /// |self| with the sign bit of `sign`.
    #[inline(always)]
    pub fn with_sign_of(self, sign: Self) -> Self {
        Mask([SIGN; W]).select(sign, self)
    }

    /// `maxps`: a where a > b, else b (so b where either is NaN).
    #[inline(always)]
    pub fn max(self, b: Self) -> Self {
        float_op!(self, b; |a, b| _mm_max_ps(a, b), |a, b| _mm256_max_ps(a, b),
            |a, b| _mm512_max_ps(a, b),
            |a, b| if a > b { a } else { b })
    }

    /// `minps`: a where a < b, else b (so b where either is NaN).
    #[inline(always)]
    pub fn min(self, b: Self) -> Self {
        float_op!(self, b; |a, b| _mm_min_ps(a, b), |a, b| _mm256_min_ps(a, b),
            |a, b| _mm512_min_ps(a, b),
            |a, b| if a < b { a } else { b })
    }

    #[inline(always)]
    pub fn lt(self, o: Self) -> Mask<W> {
        mask_op!(self, o; |a, b| _mm_cmplt_ps(a, b), |a, b| _mm256_cmp_ps::<_CMP_LT_OQ>(a, b),
            |a, b| lanes512(_mm512_cmp_ps_mask::<_CMP_LT_OQ>(a, b)),
            |a, b| flag(a < b))
    }

    #[inline(always)]
    pub fn le(self, o: Self) -> Mask<W> {
        mask_op!(self, o; |a, b| _mm_cmple_ps(a, b), |a, b| _mm256_cmp_ps::<_CMP_LE_OQ>(a, b),
            |a, b| lanes512(_mm512_cmp_ps_mask::<_CMP_LE_OQ>(a, b)),
            |a, b| flag(a <= b))
    }

    #[inline(always)]
    pub fn gt(self, o: Self) -> Mask<W> {
        mask_op!(self, o; |a, b| _mm_cmpgt_ps(a, b), |a, b| _mm256_cmp_ps::<_CMP_GT_OQ>(a, b),
            |a, b| lanes512(_mm512_cmp_ps_mask::<_CMP_GT_OQ>(a, b)),
            |a, b| flag(a > b))
    }

    #[inline(always)]
    pub fn eq(self, o: Self) -> Mask<W> {
        mask_op!(self, o; |a, b| _mm_cmpeq_ps(a, b), |a, b| _mm256_cmp_ps::<_CMP_EQ_OQ>(a, b),
            |a, b| lanes512(_mm512_cmp_ps_mask::<_CMP_EQ_OQ>(a, b)),
            |a, b| flag(a == b))
    }

    /// a != b, true where either is NaN.
    #[inline(always)]
    pub fn ne(self, o: Self) -> Mask<W> {
        mask_op!(self, o; |a, b| _mm_cmpneq_ps(a, b), |a, b| _mm256_cmp_ps::<_CMP_NEQ_UQ>(a, b),
            |a, b| lanes512(_mm512_cmp_ps_mask::<_CMP_NEQ_UQ>(a, b)),
            |a, b| flag(a != b))
    }

    /// !(a < b): true where a >= b or either is NaN.
    #[inline(always)]
    pub fn not_lt(self, o: Self) -> Mask<W> {
        mask_op!(self, o; |a, b| _mm_cmpnlt_ps(a, b), |a, b| _mm256_cmp_ps::<_CMP_NLT_UQ>(a, b),
            |a, b| lanes512(_mm512_cmp_ps_mask::<_CMP_NLT_UQ>(a, b)),
            |a, b| flag(!(a < b)))
    }

    /// Either is NaN.
    #[inline(always)]
    pub fn unordered(self, o: Self) -> Mask<W> {
        mask_op!(self, o; |a, b| _mm_cmpunord_ps(a, b), |a, b| _mm256_cmp_ps::<_CMP_UNORD_Q>(a, b),
            |a, b| lanes512(_mm512_cmp_ps_mask::<_CMP_UNORD_Q>(a, b)),
            |a, b| flag(a.is_nan() | b.is_nan()))
    }

    /// The f32 whose bits are this lane's bits plus `step`'s, as wrapping 32-bit integers: the
    /// next float away from zero where step is 1 and toward it where step is all ones (-1).
    #[inline(always)]
    pub fn add_bits(self, step: Mask<W>) -> Self {
        float_op!(self, step;
            |a, s| _mm_castsi128_ps(_mm_add_epi32(_mm_castps_si128(a), _mm_castps_si128(s))),
            |a, s| _mm256_castsi256_ps(_mm256_add_epi32(_mm256_castps_si256(a),
                _mm256_castps_si256(s))),
            |a, s| _mm512_castsi512_ps(_mm512_add_epi32(_mm512_castps_si512(a),
                _mm512_castps_si512(s))),
            |a, s| bits_op(a, s, |a, s| a.wrapping_add(s)))
    }

    /// The next float above each lane (`math::next_float_up`: +inf stays, -0 steps as +0, NaN
    /// lanes step their bits down as it does).
    #[inline(always)]
    pub fn next_up(self) -> Self {
        let zero = F32s::splat(0.0);
        let v = self.eq(zero).select(zero, self);
        let step = zero.le(v).pick(Mask([1; W]), Mask([u32::MAX; W]));
        self.eq(F32s::splat(f32::INFINITY))
            .select(self, v.add_bits(step))
    }

    /// The next float below each lane (`math::next_float_down`).
    #[inline(always)]
    pub fn next_down(self) -> Self {
        let zero = F32s::splat(0.0);
        let v = self.eq(zero).select(F32s::splat(-0.0), self);
        let step = v.gt(zero).pick(Mask([u32::MAX; W]), Mask([1; W]));
        self.eq(F32s::splat(f32::NEG_INFINITY))
            .select(self, v.add_bits(step))
    }

    /// Lane-wise `x.is_finite()`.
    #[inline(always)]
    pub fn finite(self) -> Mask<W> {
        self.abs().lt(F32s::splat(f32::INFINITY))
    }
}

impl<const W: usize> Mask<W> {
    /// `a` where true, `b` where false, bit by bit.
    #[inline(always)]
    pub fn pick(self, a: Mask<W>, b: Mask<W>) -> Mask<W> {
        mask_op!(self, a, b;
            |m, a, b| _mm_or_ps(_mm_and_ps(m, a), _mm_andnot_ps(m, b)),
            |m, a, b| _mm256_or_ps(_mm256_and_ps(m, a), _mm256_andnot_ps(m, b)),
            |m, a, b| bit_select512(m, a, b),
            |m, a, b| f32::from_bits(m.to_bits() & a.to_bits() | !m.to_bits() & b.to_bits()))
    }

    /// Lanes whose value, read as i32, is above `x` read as i32 (`u32::MAX` reads as -1).
    #[inline(always)]
    pub fn above_signed(self, x: u32) -> Mask<W> {
        let x = Mask([x; W]);
        mask_op!(self, x;
            |a, b| _mm_castsi128_ps(_mm_cmpgt_epi32(_mm_castps_si128(a), _mm_castps_si128(b))),
            |a, b| _mm256_castsi256_ps(_mm256_cmpgt_epi32(
                _mm256_castps_si256(a), _mm256_castps_si256(b))),
            |a, b| lanes512(_mm512_cmpgt_epi32_mask(
                _mm512_castps_si512(a), _mm512_castps_si512(b))),
            |a, b| flag((a.to_bits() as i32) > (b.to_bits() as i32)))
    }

    /// Lanes where both masks agree.
    #[inline(always)]
    pub fn same_as(self, o: Self) -> Self {
        (self & o) | !(self | o)
    }

    /// Whether lane `l` is true.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> bool {
        self.0[l] >> 31 != 0
    }

    #[inline(always)]
    pub fn from_bools(b: [bool; W]) -> Self {
        let mut r = [0; W];
        for (x, &b) in r.iter_mut().zip(&b) {
            *x = (b as u32).wrapping_neg();
        }
        Mask(r)
    }

    /// Lane l true where bit l of `bits` is set (the inverse of `bitmask`).
    #[inline(always)]
    pub fn from_bitmask(bits: u32) -> Self {
        let mut r = [0; W];
        for (l, x) in r.iter_mut().enumerate() {
            *x = (bits >> l & 1).wrapping_neg();
        }
        Mask(r)
    }

    /// Bit l set where lane l is true.
    #[inline(always)]
    pub fn bitmask(self) -> u32 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as in `lanewise`.
        unsafe {
            let p = self.0.as_ptr() as *const f32;
            if W.is_multiple_of(16) {
                let mut m = 0;
                let mut c = 0;
                while c < W {
                    let v = _mm512_castps_si512(_mm512_loadu_ps(p.add(c)));
                    m |= (_mm512_movepi32_mask(v) as u32) << c;
                    c += 16;
                }
                return m;
            } else if W.is_multiple_of(8) {
                let mut m = 0;
                let mut c = 0;
                while c < W {
                    m |= (_mm256_movemask_ps(_mm256_loadu_ps(p.add(c))) as u32) << c;
                    c += 8;
                }
                return m;
            } else if W.is_multiple_of(4) {
                let mut m = 0;
                let mut c = 0;
                while c < W {
                    m |= (_mm_movemask_ps(_mm_loadu_ps(p.add(c))) as u32) << c;
                    c += 4;
                }
                return m;
            }
        }
        let mut m = 0;
        for (i, &x) in self.0.iter().enumerate() {
            m |= (x >> 31) << i;
        }
        m
    }

    /// Lanes true here and false in `o`.
    #[inline(always)]
    pub fn and_not(self, o: Self) -> Self {
        mask_op!(o, self; |a, b| _mm_andnot_ps(a, b), |a, b| _mm256_andnot_ps(a, b),
            |a, b| _mm512_andnot_ps(a, b),
            |a, b| bits_op(a, b, |a, b| !a & b))
    }

    /// `a` where true, `b` where false (bit by bit: a mask lane need not be all ones or zeros).
    #[inline(always)]
    pub fn select(self, a: F32s<W>, b: F32s<W>) -> F32s<W> {
        float_op!(self, a, b;
            |m, a, b| _mm_or_ps(_mm_and_ps(m, a), _mm_andnot_ps(m, b)),
            |m, a, b| _mm256_or_ps(_mm256_and_ps(m, a), _mm256_andnot_ps(m, b)),
            |m, a, b| bit_select512(m, a, b),
            |m, a, b| f32::from_bits(m.to_bits() & a.to_bits() | !m.to_bits() & b.to_bits()))
    }
}

macro_rules! lane_op {
    ($trait:ident, $f:ident, $op:tt, $sse:ident, $avx:ident, $avx512:ident) => {
        impl<const W: usize> $trait for F32s<W> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                float_op!(self, o; |a, b| $sse(a, b), |a, b| $avx(a, b), |a, b| $avx512(a, b),
                    |a, b| a $op b)
            }
        }
    };
}
lane_op!(Add, add, +, _mm_add_ps, _mm256_add_ps, _mm512_add_ps);
lane_op!(Sub, sub, -, _mm_sub_ps, _mm256_sub_ps, _mm512_sub_ps);
lane_op!(Mul, mul, *, _mm_mul_ps, _mm256_mul_ps, _mm512_mul_ps);
lane_op!(Div, div, /, _mm_div_ps, _mm256_div_ps, _mm512_div_ps);

impl<const W: usize> Neg for F32s<W> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let s = F32s::<W>::splat(-0.0);
        float_op!(self, s; |a, s| _mm_xor_ps(a, s), |a, s| _mm256_xor_ps(a, s), |a, s| _mm512_xor_ps(a, s),
            |a, s| bits_op(a, s, |a, s| a ^ s))
    }
}

impl<const W: usize> BitAnd for Mask<W> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, o: Self) -> Self {
        mask_op!(self, o; |a, b| _mm_and_ps(a, b), |a, b| _mm256_and_ps(a, b), |a, b| _mm512_and_ps(a, b),
            |a, b| bits_op(a, b, |a, b| a & b))
    }
}

impl<const W: usize> BitOr for Mask<W> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, o: Self) -> Self {
        mask_op!(self, o; |a, b| _mm_or_ps(a, b), |a, b| _mm256_or_ps(a, b), |a, b| _mm512_or_ps(a, b),
            |a, b| bits_op(a, b, |a, b| a | b))
    }
}

impl<const W: usize> Not for Mask<W> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        Mask([u32::MAX; W]).and_not(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eight pairs of inputs with NaNs, signed zeros, ties, and the expected answers, repeated to
    /// fill `W` lanes.
    fn nan_rules<const W: usize>() {
        let nan = f32::NAN;
        let cycle = |v: [f32; 8]| F32s::<W>::from_fn(|i| v[i % 8]);
        let a = cycle([1.0, nan, 2.0, nan, -0.0, 0.0, 3.0, -1.0]);
        let b = cycle([2.0, 1.0, nan, nan, 0.0, -0.0, 3.0, -2.0]);
        let bits = |x: F32s<W>| x.0.map(f32::to_bits);
        let mask = |m: u32| (0..W).fold(0, |acc, i| acc | (m >> (i % 8) & 1) << i);
        assert_eq!(
            bits(a.max(b)),
            bits(cycle([2.0, 1.0, nan, nan, 0.0, -0.0, 3.0, -1.0]))
        );
        assert_eq!(
            bits(a.min(b)),
            bits(cycle([1.0, 1.0, nan, nan, 0.0, -0.0, 3.0, -2.0]))
        );
        assert_eq!(a.lt(b).bitmask(), mask(0b0000_0001));
        assert_eq!(a.le(b).bitmask(), mask(0b0111_0001));
        assert_eq!(a.not_lt(b).bitmask(), mask(0b1111_1110));
        assert_eq!(a.unordered(b).bitmask(), mask(0b0000_1110));
        assert_eq!(a.eq(b).bitmask(), mask(0b0111_0000));
        assert_eq!(a.ne(b).bitmask(), mask(0b1000_1111));
        let m = a.gt(b);
        assert_eq!(m.bitmask(), mask(0b1000_0000));
        assert_eq!((!m).bitmask(), mask(0b0111_1111));
        assert_eq!((m | a.lt(b)).bitmask(), mask(0b1000_0001));
        assert_eq!((m & a.lt(b)).bitmask(), 0);
        assert_eq!(a.eq(b).and_not(a.lt(b)).bitmask(), mask(0b0111_0000));
        for (i, &got) in bits(m.select(a, b)).iter().enumerate() {
            let want = if i % 8 == 7 { a.0[i] } else { b.0[i] };
            assert_eq!(got, want.to_bits(), "lane {i}");
        }
        let signs = cycle([1.0, -1.0, 0.0, -0.0, 1.0, 1.0, 1.0, 1.0]);
        assert_eq!(
            bits(F32s::splat(-3.0f32).with_sign_of(signs)),
            bits(cycle([3.0, -3.0, 3.0, -3.0, 3.0, 3.0, 3.0, 3.0]))
        );
        assert_eq!(
            bits(signs.abs()),
            bits(cycle([1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0]))
        );
        assert_eq!((-F32s::<W>::splat(0.0)).0[0].to_bits(), (-0.0f32).to_bits());
        let x = cycle([1.0, 2.0, 3.0, 4.0, 0.5, 9.0, 1e-3, 7.0]);
        let y = cycle([3.0, 7.0, 1.0, 0.1, 2.0, 3.0, 1e3, 5.0]);
        for i in 0..W {
            let (p, q) = (x.0[i], y.0[i]);
            assert_eq!((x + y).0[i], p + q);
            assert_eq!((x - y).0[i], p - q);
            assert_eq!((x * y).0[i], p * q);
            assert_eq!((x / y).0[i], p / q);
            assert_eq!(x.sqrt().0[i], p.sqrt());
        }
        let bools: [bool; W] = std::array::from_fn(|i| i % 3 == 0);
        assert_eq!(
            Mask::from_bools(bools).bitmask(),
            (0..W).fold(0, |acc, i| acc | ((i % 3 == 0) as u32) << i)
        );
    }

    /// `next_up`/`next_down` step as `math::next_float_up`/`next_float_down` on signed zeros,
    /// infinities, NaN, the largest finite value and subnormals; `add_bits` wraps.
    fn ulp_steps<const W: usize>() {
        use crate::math::{next_float_down, next_float_up};
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            f32::MAX,
            -f32::MAX,
            f32::MIN_POSITIVE,
            -f32::from_bits(1),
            f32::from_bits(1),
            3.5e-3,
        ];
        for start in 0..special.len() {
            let x = F32s::<W>::from_fn(|i| special[(start + i) % special.len()]);
            for i in 0..W {
                let v = x.0[i];
                assert_eq!(
                    x.next_up().0[i].to_bits(),
                    next_float_up(v).to_bits(),
                    "up {v}"
                );
                assert_eq!(
                    x.next_down().0[i].to_bits(),
                    next_float_down(v).to_bits(),
                    "down {v}"
                );
                assert_eq!(x.finite().lane(i), v.is_finite(), "finite {v}");
            }
        }
        let wrapped = F32s::<W>::splat(f32::from_bits(u32::MAX)).add_bits(Mask([1; W]));
        assert!(wrapped.0.iter().all(|x| x.to_bits() == 0));
        let m = F32s::<W>::from_fn(|i| i as f32).lt(F32s::splat(2.0));
        let picked = m.pick(Mask([7; W]), Mask([9; W]));
        for i in 0..W {
            assert_eq!(picked.0[i], if i < 2 { 7 } else { 9 });
            assert_eq!(m.same_as(m).lane(i), true);
            assert_eq!(m.same_as(!m).lane(i), false);
        }
    }

    fn transposes<const W: usize>() {
        // Distinct values, the fourth component of each vector set to something that must not
        // show up.
        let v: Vec<Vec3A> = (0..W)
            .map(|l| Vec3A::new(l as f32, 100.0 + l as f32, -(l as f32) - 0.5))
            .collect();
        let mut refs = [&v[0]; W];
        for l in 0..W {
            // Lanes in a scrambled order.
            refs[l] = &v[(l * 5 + 3) % W];
        }
        let [x, y, z] = transpose_xyz(refs);
        for l in 0..W {
            let want = *refs[l];
            assert_eq!(
                (x.0[l], y.0[l], z.0[l]),
                (want.x, want.y, want.z),
                "W {W} lane {l}"
            );
        }
        // Four columns, the fourth one too, from rows at any 4-byte alignment.
        let words: Vec<f32> = (0..4 * W + 1).map(|i| i as f32 * 1.5 - 7.0).collect();
        let rows: Vec<&[f32; 4]> = (0..W)
            .map(|l| {
                let at = 1 + 4 * ((l * 5 + 3) % W);
                <&[f32; 4]>::try_from(&words[at..at + 4]).unwrap()
            })
            .collect();
        let columns = transpose4::<W>(std::array::from_fn(|l| rows[l]));
        for l in 0..W {
            for k in 0..4 {
                assert_eq!(columns[k].0[l], rows[l][k], "W {W} lane {l} column {k}");
            }
        }
    }

    /// `pick` takes bits from `a` on true lanes and from `b` elsewhere; `above_signed` reads lanes
    /// as i32, so `u32::MAX` (-1) is below 0 and `i32::MIN`'s bits are below everything.
    fn mask_ops<const W: usize>() {
        let cycle = |v: [u32; 8]| Mask::<W>(std::array::from_fn(|i| v[i % 8]));
        let values = cycle([0, 1, u32::MAX, 5, 0x8000_0000, 0x7fff_ffff, 4, u32::MAX - 1]);
        let bit = |m: u32| (0..W).fold(0, |acc, i| acc | (m >> (i % 8) & 1) << i);
        assert_eq!(values.above_signed(u32::MAX).bitmask(), bit(0b0110_1011));
        assert_eq!(values.above_signed(0).bitmask(), bit(0b0110_1010));
        assert_eq!(values.above_signed(4).bitmask(), bit(0b0010_1000));
        assert_eq!(values.above_signed(0x7fff_ffff).bitmask(), 0);
        assert_eq!(values.above_signed(0x8000_0000).bitmask(), bit(0b1110_1111));
        let m = cycle([u32::MAX, 0, u32::MAX, 0, 0, u32::MAX, 0, u32::MAX]);
        let a = cycle([10, 11, 12, 13, 14, 15, 16, 17]);
        let b = cycle([20, 21, 22, 23, 24, 25, 26, 27]);
        let want = cycle([10, 21, 12, 23, 24, 15, 26, 17]);
        assert_eq!(m.pick(a, b).0, want.0, "W {W}");
        let all = u32::MAX >> (32 - W);
        for bits in [0, 1, 0b1011_0110 & all, all] {
            assert_eq!(Mask::<W>::from_bitmask(bits).bitmask(), bits, "W {W}");
        }
    }

    #[test]
    fn mask_picks_and_signed_compares_at_every_width() {
        crate::simd::at_widths!(mask_ops; 4, 3, 9);
    }

    #[test]
    fn transposes_put_each_vector_in_its_lane_at_every_width() {
        crate::simd::at_widths!(transposes; 4, 3, 12);
    }

    #[test]
    fn ulp_steps_match_the_scalar_ones_at_every_width() {
        crate::simd::at_widths!(ulp_steps; 4, 3, 9);
    }

    /// The rules hold on every path: SSE (4), AVX (8, 16, where the CPU has it) and the scalar
    /// lanes of widths that are no multiple of 4.
    #[test]
    fn nan_rules_follow_sse_at_every_width() {
        crate::simd::at_widths!(nan_rules; 4, 3, 9);
    }
}
