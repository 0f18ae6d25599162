//! The vector instruction set the hot stages are compiled for, chosen at run time, and the lane
//! types their vector code is written in.
//!
//! One binary holds each hot kernel several times: for baseline x86-64 (SSE2, 4 lanes), for AVX2
//! with FMA (8 lanes) and for AVX-512 (16 lanes in 512-bit registers: `lanes`).
//! [`Isa::active`] picks the widest the CPU has,
//! unless `WAVEPATH_ISA` or the command line forces a level ([`Isa::select`]); other architectures
//! run the portable build of the same code. A kernel is a [`Kernel`]: code generic over the lane
//! width, run through [`Isa::run_kernel`] (scalar code too, which gains from the wider levels'
//! encodings alone). Its `run` must be `#[inline(always)]` and reach its work through
//! `#[inline(always)]` functions only, not closures: anything not inlined into the level's
//! function is compiled for the baseline.
//!
//! Every level gives the same image bit for bit: the lane operations are IEEE operations, one per
//! lane, in the scalar code's order; Rust never contracts a multiply and an add into an FMA, and
//! no level reorders a sum. Reads the CPU's feature flags and `WAVEPATH_ISA`; writes nothing but
//! the process-wide selection.

pub mod lanes;

/// Test helper: runs the width-generic function `f::<W>()` at each width listed, at 8 where this
/// CPU has AVX2 and at 16 where it has the avx512 level (those widths use AVX and AVX-512
/// instructions): `at_widths!(f; 4, 3, 9)`.
#[cfg(test)]
macro_rules! at_widths {
    ($f:ident; $($w:literal),+) => {{
        $( $f::<$w>(); )*
        if $crate::simd::Isa::Avx2.supported() {
            $f::<8>();
        } else {
            eprintln!("this CPU has no AVX2: the 8-lane tests are skipped");
        }
        if $crate::simd::Isa::Avx512.supported() {
            $f::<16>();
        } else {
            eprintln!("this CPU has no AVX-512: the 16-lane tests are skipped");
        }
    }};
}
#[cfg(test)]
pub(crate) use at_widths;

pub use lanes::{F32s, Mask};

/// Asks for the cache line holding `*p` ahead of its use (a hint: no effect on results; nothing
/// off x86-64). For gathers from tables larger than the caches, issued for a batch of paths
/// before the batch reads them, so the misses overlap instead of queueing one per path.
#[inline(always)]
pub fn prefetch<T>(p: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults and reads nothing the program sees.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
            p as *const T as *const i8,
        );
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// For each mask of 8 lanes, the kept lanes' indices in order, 3 bits each (lane k of the
/// result takes index bits 3k..3k+3).
static COMPRESS: [u32; 256] = compress_table::<256>(1);

/// The `_mm256_permutevar8x32_epi32` indices that compress lanes of `words` 32-bit words each
/// (2^(8 / words) masks): for mask m, the kept lanes' words in order, 3 bits per word.
const fn compress_table<const MASKS: usize>(words: u32) -> [u32; MASKS] {
    let lanes = 8 / words;
    let mut table = [0u32; MASKS];
    let mut m = 0;
    while m < MASKS {
        let (mut packed, mut k, mut l) = (0u32, 0, 0);
        while l < lanes {
            if m >> l & 1 != 0 {
                let mut w = 0;
                while w < words {
                    packed |= (words * l + w) << (3 * (k * words + w));
                    w += 1;
                }
                k += 1;
            }
            l += 1;
        }
        table[m] = packed;
        m += 1;
    }
    table
}

/// Writes the entries of `ids` whose bit in `keep` (8 bits) is set, in order, to
/// `out[at..]`, and returns `at` plus their count. All of `out[at..at + 8]` may be written (the
/// caller leaves room); entries past the count are unspecified. At kernel widths of 8 and more
/// (AVX2 levels only) one permute and one store, else lane by lane.
#[inline(always)]
pub fn compress8<const W: usize>(ids: &[u32; 8], keep: u32, out: &mut [u32], at: usize) -> usize {
    compress8_to::<W, u32>(ids, keep, out, at)
}

/// `compress8` of 16 entries: all of `out[at..at + 16]` may be written. At kernel widths that
/// are multiples of 16 (the AVX-512 level only) one `vpcompressd` and one store, else two
/// `compress8`.
#[inline(always)]
pub fn compress16<const W: usize>(ids: &[u32; 16], keep: u32, out: &mut [u32], at: usize) -> usize {
    let dst: &mut [u32; 16] = (&mut out[at..at + 16]).try_into().unwrap();
    #[cfg(target_arch = "x86_64")]
    if W.is_multiple_of(16) {
        use std::arch::x86_64::*;
        // SAFETY: W a multiple of 16 runs only in the AVX-512 kernels (see `lanes`); both
        // pointers cover 16 entries of 4 bytes.
        unsafe {
            let v = _mm512_loadu_si512(ids.as_ptr() as *const __m512i);
            let kept = _mm512_maskz_compress_epi32((keep & 0xffff) as u16, v);
            _mm512_storeu_si512(dst.as_mut_ptr() as *mut __m512i, kept);
        }
        return at + (keep & 0xffff).count_ones() as usize;
    }
    let (lo, hi) = ids.split_at(8);
    let at = compress8::<W>(lo.try_into().unwrap(), keep & 0xff, out, at);
    compress8::<W>(hi.try_into().unwrap(), keep >> 8 & 0xff, out, at)
}

/// `compress8` of any 4-byte entries (f32 columns too).
#[inline(always)]
pub fn compress8_to<const W: usize, T: Copy>(
    ids: &[T; 8],
    keep: u32,
    out: &mut [T],
    at: usize,
) -> usize {
    let dst: &mut [T; 8] = (&mut out[at..at + 8]).try_into().unwrap();
    #[cfg(target_arch = "x86_64")]
    if W.is_multiple_of(8) && size_of::<T>() == 4 {
        use std::arch::x86_64::*;
        // SAFETY: W >= 8 runs only in the AVX2 and AVX-512 kernels (see `lanes`); both
        // pointers cover 8 entries of 4 bytes.
        unsafe {
            let packed = _mm256_set1_epi32(COMPRESS[(keep & 0xff) as usize] as i32);
            let shifts = _mm256_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21);
            let idx = _mm256_and_si256(_mm256_srlv_epi32(packed, shifts), _mm256_set1_epi32(7));
            let v = _mm256_loadu_si256(ids.as_ptr() as *const __m256i);
            _mm256_storeu_si256(
                dst.as_mut_ptr() as *mut __m256i,
                _mm256_permutevar8x32_epi32(v, idx),
            );
        }
        return at + (keep & 0xff).count_ones() as usize;
    }
    let mut n = 0;
    for (l, &id) in ids.iter().enumerate() {
        dst[n] = id;
        n += (keep >> l & 1) as usize;
    }
    at + n
}

/// For each mask of 4 lanes of 64 bits, the kept lanes' 32-bit halves in order, 3 bits each
/// (the `_mm256_permutevar8x32_epi32` indices of a compress of four u64).
static COMPRESS_64: [u32; 16] = compress_table::<16>(2);

/// Moves, inside `col`, the entries `from + j` (j < 8) whose bit j of `keep` is set to `to`,
/// `to + 1`, ..., in order, and returns `to` plus their count: one step of an in-place stable
/// compaction (`to <= from`, `from + 8 <= col.len()`). Entries from the returned index up to
/// `from + 8` are unspecified afterwards; nothing past `from + 8` is touched. At kernel widths
/// of 8 and more (AVX2 levels only), 4- and 8-byte entries move with one permute and one store
/// per 8 (per 4) entries; others entry by entry.
#[inline(always)]
pub fn compress8_within<const W: usize, T: Copy>(
    col: &mut [T],
    from: usize,
    to: usize,
    keep: u32,
) -> usize {
    assert!(to <= from && from + 8 <= col.len());
    #[cfg(target_arch = "x86_64")]
    if W.is_multiple_of(8) && (size_of::<T>() == 4 || size_of::<T>() == 8) {
        use std::arch::x86_64::*;
        let base = col.as_mut_ptr();
        // SAFETY: W >= 8 runs only in the AVX2 and AVX-512 kernels (see `lanes`). Every load
        // reads entries from..from + 8 and every store writes entries at or after `to` and
        // before from + 8 (the asserts); a store never covers an entry not yet loaded.
        unsafe {
            if size_of::<T>() == 4 {
                let packed = _mm256_set1_epi32(COMPRESS[(keep & 0xff) as usize] as i32);
                let shifts = _mm256_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21);
                let idx = _mm256_and_si256(_mm256_srlv_epi32(packed, shifts), _mm256_set1_epi32(7));
                let v = _mm256_loadu_si256(base.add(from) as *const __m256i);
                _mm256_storeu_si256(
                    base.add(to) as *mut __m256i,
                    _mm256_permutevar8x32_epi32(v, idx),
                );
                return to + (keep & 0xff).count_ones() as usize;
            }
            let shifts = _mm256_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21);
            let mut at = to;
            for half in 0..2 {
                let m = keep >> (4 * half) & 0xf;
                let packed = _mm256_set1_epi32(COMPRESS_64[m as usize] as i32);
                let idx = _mm256_and_si256(_mm256_srlv_epi32(packed, shifts), _mm256_set1_epi32(7));
                let v = _mm256_loadu_si256(base.add(from + 4 * half) as *const __m256i);
                _mm256_storeu_si256(
                    base.add(at) as *mut __m256i,
                    _mm256_permutevar8x32_epi32(v, idx),
                );
                at += m.count_ones() as usize;
            }
            return at;
        }
    }
    let mut at = to;
    for j in 0..8 {
        col[at] = col[from + j];
        at += (keep >> j & 1) as usize;
    }
    at
}

use std::sync::atomic::{AtomicU8, Ordering};

/// A vector instruction set level.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Isa {
    /// Architectures other than x86-64: the lane code as plain Rust, 4 lanes.
    Portable,
    /// x86-64 baseline: SSE2, 4 lanes.
    Sse2,
    /// AVX2 + FMA (x86-64-v3), 8 lanes.
    Avx2,
    /// AVX-512 F/VL/BW/DQ (x86-64-v4), 16 lanes (one 512-bit register per operation).
    Avx512,
}

/// Code whose lanes are `W` wide, compiled once per level.
pub trait Kernel {
    type Output;
    /// The body; `#[inline(always)]` in implementations, so it is compiled with the level's
    /// target features.
    fn run<const W: usize>(self) -> Self::Output;
}

const UNSET: u8 = u8::MAX;
static SELECTED: AtomicU8 = AtomicU8::new(UNSET);

impl Isa {
    pub const ALL: [Isa; 4] = [Isa::Portable, Isa::Sse2, Isa::Avx2, Isa::Avx512];

    pub fn name(self) -> &'static str {
        match self {
            Isa::Portable => "portable",
            Isa::Sse2 => "sse2",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Lanes per vector in the stream kernels.
    pub fn width(self) -> usize {
        match self {
            Isa::Portable | Isa::Sse2 => 4,
            Isa::Avx2 => 8,
            Isa::Avx512 => 16,
        }
    }

    /// Whether this CPU can run the level.
    pub fn supported(self) -> bool {
        match self {
            Isa::Portable => cfg!(not(target_arch = "x86_64")),
            #[cfg(target_arch = "x86_64")]
            Isa::Sse2 => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                Isa::Avx2.supported()
                    && std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                    && std::arch::is_x86_feature_detected!("avx512bw")
                    && std::arch::is_x86_feature_detected!("avx512dq")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The widest level this CPU runs.
    pub fn detect() -> Isa {
        [Isa::Avx512, Isa::Avx2, Isa::Sse2]
            .into_iter()
            .find(|l| l.supported())
            .unwrap_or(Isa::Portable)
    }

    /// The level named `name` (`auto` = [`Isa::detect`]), or why it cannot run here.
    pub fn parse(name: &str) -> Result<Isa, String> {
        let wanted = name.trim().to_ascii_lowercase();
        if wanted == "auto" {
            return Ok(Isa::detect());
        }
        let isa = Isa::ALL
            .into_iter()
            .find(|l| l.name() == wanted)
            .ok_or_else(|| {
                format!(
                    "unknown vector level '{name}' (expected auto, portable, sse2, avx2 or avx512)"
                )
            })?;
        isa.check_supported()?;
        Ok(isa)
    }

    /// Ok where this CPU runs the level, else the message that says so.
    pub fn check_supported(self) -> Result<(), String> {
        if self.supported() {
            return Ok(());
        }
        Err(format!(
            "vector level '{}' is not supported by this CPU (it supports up to {})",
            self.name(),
            Isa::detect().name()
        ))
    }

    /// Makes `isa` the level every later render uses in this process (a level this CPU does not
    /// run is ignored: `parse` and `check_supported` report it).
    pub fn select(isa: Isa) {
        if isa.supported() {
            SELECTED.store(isa as u8, Ordering::Relaxed);
        }
    }

    /// The level in use: the selected one, else `WAVEPATH_ISA` where set (an invalid value is
    /// reported by [`Isa::from_env`] before a render starts), else the widest supported.
    pub fn active() -> Isa {
        match SELECTED.load(Ordering::Relaxed) {
            UNSET => {
                let isa = Isa::from_env().ok().flatten().unwrap_or_else(Isa::detect);
                SELECTED.store(isa as u8, Ordering::Relaxed);
                isa
            }
            v => Isa::ALL[v as usize],
        }
    }

    /// The level `WAVEPATH_ISA` asks for, None where unset, or why it cannot be used.
    pub fn from_env() -> Result<Option<Isa>, String> {
        match std::env::var("WAVEPATH_ISA") {
            Ok(v) if !v.trim().is_empty() => Isa::parse(&v)
                .map(Some)
                .map_err(|e| format!("WAVEPATH_ISA: {e}")),
            _ => Ok(None),
        }
    }

    /// Runs the lane kernel `k` at this level's width, compiled for its instructions.
    #[inline]
    pub fn run_kernel<K: Kernel>(self, k: K) -> K::Output {
        match self {
            // SAFETY: the level is only selected where `supported` says the CPU has its features.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { x86::kernel_avx512(k) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { x86::kernel_avx2(k) },
            _ => k.run::<4>(),
        }
    }
}

impl std::fmt::Display for Isa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({} lanes)", self.name(), self.width())
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::Kernel;

    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    pub unsafe fn kernel_avx2<K: Kernel>(k: K) -> K::Output {
        k.run::<8>()
    }

    #[target_feature(enable = "avx512f,avx512vl,avx512bw,avx512dq,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    pub unsafe fn kernel_avx512<K: Kernel>(k: K) -> K::Output {
        k.run::<16>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_unsupported_levels_are_refused() {
        for isa in Isa::ALL {
            match Isa::parse(isa.name()) {
                Ok(got) => {
                    assert!(isa.supported());
                    assert_eq!(got, isa);
                }
                Err(e) => {
                    assert!(!isa.supported());
                    assert!(e.contains("not supported"), "{e}");
                }
            }
        }
        assert_eq!(Isa::parse("AUTO").unwrap(), Isa::detect());
        let e = Isa::parse("avx3").unwrap_err();
        assert!(e.contains("unknown vector level 'avx3'"), "{e}");
        assert!(Isa::detect().supported());
        #[cfg(target_arch = "x86_64")]
        assert_ne!(Isa::detect(), Isa::Portable);
    }

    struct LaneSum(Vec<f32>);

    impl Kernel for LaneSum {
        type Output = (usize, f32);
        #[inline(always)]
        fn run<const W: usize>(self) -> (usize, f32) {
            let mut acc = F32s::<W>::splat(0.0);
            for c in self.0.chunks_exact(W) {
                acc = acc + F32s::from_slice(c);
            }
            (W, acc.to_array().iter().sum())
        }
    }

    /// Every supported level runs its kernel at its own width.
    #[test]
    fn each_level_runs_its_width() {
        let data: Vec<f32> = (0..64).map(|i| i as f32).collect();
        for isa in Isa::ALL.into_iter().filter(|l| l.supported()) {
            let (w, sum) = isa.run_kernel(LaneSum(data.clone()));
            assert_eq!(w, isa.width());
            assert_eq!(sum, 2016.0);
        }
    }

    /// Every mask of 8 entries (and many of 16) keeps exactly its entries, in order, at every
    /// level's width, and neither `compress8` nor `compress16` writes before `at`.
    struct CompressAll;

    impl Kernel for CompressAll {
        type Output = ();
        #[inline(always)]
        fn run<const W: usize>(self) {
            let ids: [u32; 8] = std::array::from_fn(|l| 100 + l as u32);
            for keep in 0..256u32 {
                let mut out = [u32::MAX; 19];
                let at = compress8::<W>(&ids, keep, &mut out, 3);
                kept_in_order(W, &ids, keep, &out, at);
            }
            // 16 entries: every mask of the low byte against a few of the high one, and back.
            let ids: [u32; 16] = std::array::from_fn(|l| 200 + l as u32);
            for keep in (0..65536u32).filter(|k| k & 0xff == 0x5a || (k >> 8) % 37 == 0) {
                let mut out = [u32::MAX; 35];
                let at = compress16::<W>(&ids, keep, &mut out, 3);
                kept_in_order(W, &ids, keep, &out, at);
            }
        }
    }

    /// `out` (compressed to from index 3, `at` returned) holds the entries of `ids` whose bit
    /// in `keep` is set, in order, and nothing was written before index 3 or past 3 + ids.len().
    fn kept_in_order(w: usize, ids: &[u32], keep: u32, out: &[u32], at: usize) {
        let want: Vec<u32> = (0..ids.len())
            .filter(|l| keep >> l & 1 != 0)
            .map(|l| ids[l])
            .collect();
        assert_eq!(at, 3 + want.len(), "W {w}, mask {keep:#x}");
        assert_eq!(&out[3..at], &want[..], "W {w}, mask {keep:#x}");
        assert_eq!(out[..3], [u32::MAX; 3]);
        assert!(out[3 + ids.len()..].iter().all(|&x| x == u32::MAX));
    }

    #[test]
    fn compress8_and_compress16_keep_the_masked_entries_in_order() {
        for isa in Isa::ALL.into_iter().filter(|l| l.supported()) {
            isa.run_kernel(CompressAll);
        }
    }
}
