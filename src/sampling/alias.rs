//! Walker / Vose alias tables: O(n) construction, O(1) sampling of a discrete distribution.
//! Used to pick lights by power and environment texels by luminance x sin(theta).
//! Construction reads a weight slice; sampling reads the table only.

use crate::simd::lanes::{transpose4, F32s, Mask};

/// One bin: what a sample that lands on it reads, in one 16-byte record (a single cache line
/// fetch for a table far larger than the caches: a sky map's has 2^21 bins).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(16))]
struct Bin {
    /// Probability of keeping this bin rather than jumping to `alias`.
    threshold: f32,
    alias: u32,
    /// Normalised probability of this bin and of its alias.
    pmf: f32,
    alias_pmf: f32,
}

impl Bin {
    /// The record as four 32-bit words (the alias's bits in the second).
    #[inline(always)]
    fn words(&self) -> &[f32; 4] {
        // SAFETY: four 4-byte fields, repr(C), no padding; every bit pattern is an f32.
        unsafe { &*(self as *const Bin as *const [f32; 4]) }
    }
}

#[derive(Debug, Clone)]
pub struct AliasTable {
    bins: Vec<Bin>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum AliasError {
    Empty,
    InvalidWeight { index: usize, value: f64 },
    ZeroTotal,
}

impl std::fmt::Display for AliasError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AliasError::Empty => write!(f, "no weights"),
            AliasError::InvalidWeight { index, value } => {
                write!(
                    f,
                    "weight {index} is {value}; weights must be finite and >= 0"
                )
            }
            AliasError::ZeroTotal => write!(f, "all weights are zero"),
        }
    }
}

impl std::error::Error for AliasError {}

impl AliasTable {
    /// Builds the table in O(n). Weights must be finite and non-negative with a positive sum.
    pub fn new(weights: &[f64]) -> Result<Self, AliasError> {
        let n = weights.len();
        if n == 0 {
            return Err(AliasError::Empty);
        }
        if n > u32::MAX as usize {
            return Err(AliasError::InvalidWeight {
                index: n,
                value: f64::NAN,
            });
        }
        let mut total = 0.0f64;
        for (index, &w) in weights.iter().enumerate() {
            if !(w.is_finite() && w >= 0.0) {
                return Err(AliasError::InvalidWeight { index, value: w });
            }
            total += w;
        }
        if !(total > 0.0) || !total.is_finite() {
            // A sum that overflows f64 cannot come from finite f64 weights of sane count, but guard.
            return Err(AliasError::ZeroTotal);
        }
        let pmf: Vec<f32> = weights.iter().map(|w| (w / total) as f32).collect();
        // Scaled probabilities p_i * n, split into those below and above 1.
        let mut scaled: Vec<f64> = weights.iter().map(|w| w / total * n as f64).collect();
        let mut small = Vec::with_capacity(n);
        let mut large = Vec::with_capacity(n);
        for (i, &s) in scaled.iter().enumerate() {
            if s < 1.0 {
                small.push(i as u32);
            } else {
                large.push(i as u32);
            }
        }
        let mut threshold = vec![1.0f32; n];
        let mut alias: Vec<u32> = (0..n as u32).collect();
        while let (Some(&s), Some(&l)) = (small.last(), large.last()) {
            small.pop();
            threshold[s as usize] = scaled[s as usize] as f32;
            alias[s as usize] = l;
            scaled[l as usize] -= 1.0 - scaled[s as usize];
            if scaled[l as usize] < 1.0 {
                large.pop();
                small.push(l);
            }
        }
        // Leftovers are 1 up to rounding: they keep themselves.
        for i in small.into_iter().chain(large) {
            threshold[i as usize] = 1.0;
            alias[i as usize] = i;
        }
        let bins = (0..n)
            .map(|i| Bin {
                threshold: threshold[i],
                alias: alias[i],
                pmf: pmf[i],
                alias_pmf: pmf[alias[i] as usize],
            })
            .collect();
        Ok(AliasTable {
            bins: crate::memory::on_huge_pages(bins),
        })
    }

    pub fn len(&self) -> usize {
        self.bins.len()
    }

    pub fn is_empty(&self) -> bool {
        self.bins.is_empty()
    }

    /// Probability of bin `i`.
    #[inline(always)]
    pub fn pmf(&self, i: usize) -> f32 {
        self.bins[i].pmf
    }

    /// Picks a bin: `u_bin` chooses the column, `u_keep` decides between it and its alias. Two
    /// numbers rather than one remapped number, so tables of 2^24 bins and more stay exact with
    /// 24-bit uniforms. Returns the bin and its probability.
    #[inline(always)]
    pub fn sample(&self, u_bin: f32, u_keep: f32) -> (usize, f32) {
        let i = self.bin_of(u_bin);
        let b = self.bins[i];
        // Both answers come from the one record; the choice is a select, not a branch (which
        // would be mispredicted half the time on a table of many partly kept bins).
        let keep = u_keep < b.threshold;
        let chosen = if keep { i } else { b.alias as usize };
        let p = if keep { b.pmf } else { b.alias_pmf };
        (chosen, p)
    }

    /// `sample` for W pairs of numbers at once, lane l answering as `sample(u_bin[l], u_keep[l])`:
    /// the W records loaded whole and transposed (`simd::lanes::transpose4`), the choices made in
    /// lanes.
    #[inline(always)]
    pub fn sample_lanes<const W: usize>(
        &self,
        u_bin: F32s<W>,
        u_keep: F32s<W>,
    ) -> ([u32; W], F32s<W>) {
        let mut bin = [0u32; W];
        for (b, &u) in bin.iter_mut().zip(&u_bin.0) {
            *b = self.bin_of(u) as u32;
        }
        // Loops, not `map`: a closure would be compiled outside the kernel and called per lane.
        let mut rows = [self.bins[0].words(); W];
        for (r, &i) in rows.iter_mut().zip(&bin) {
            *r = self.bins[i as usize].words();
        }
        let [threshold, alias, pmf, alias_pmf] = transpose4(rows);
        let keep = u_keep.lt(threshold);
        let mut alias_bits = [0u32; W];
        for (b, &a) in alias_bits.iter_mut().zip(&alias.0) {
            *b = a.to_bits();
        }
        let chosen = keep.pick(Mask(bin), Mask(alias_bits));
        (chosen.0, keep.select(pmf, alias_pmf))
    }

    /// The bin `sample` reads for `u_bin`: floor(u_bin x bins) with `u_bin` read to 24 bits
    /// (the samplers' numbers are multiples of 2^-24), in integers, which vector lanes have.
    #[inline(always)]
    fn bin_of(&self, u_bin: f32) -> usize {
        let n = self.bins.len() as u64;
        let k = (u_bin * (1u32 << 24) as f32) as u32 as u64;
        ((k * n >> 24) as usize).min(n as usize - 1)
    }

    /// Fetches what `sample(u_bin, ..)` will read into the cache ahead of time.
    #[inline(always)]
    pub fn prefetch_sample(&self, u_bin: f32) {
        crate::simd::prefetch(&self.bins[self.bin_of(u_bin)]);
    }

    /// Fetches what `pmf(i)` will read into the cache ahead of time.
    #[inline(always)]
    pub fn prefetch_pmf(&self, i: usize) {
        crate::simd::prefetch(&self.bins[i]);
    }

    /// Bytes the table occupies.
    pub fn bytes(&self) -> usize {
        self.len() * std::mem::size_of::<Bin>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::{chi2_from_counts, sidak_alpha};
    use crate::sampling::rng::{path_key, sample_1d};

    /// The lane sampling answers as `sample` lane by lane, bit for bit, at the widths this CPU
    /// runs, on tables with kept, aliased and zero bins, for numbers on and off the 2^-24 grid
    /// at the ends of [0, 1) and below it.
    #[test]
    fn lanes_sample_as_one_at_a_time() {
        crate::simd::at_widths!(lanes_sample; 4);
    }

    fn lanes_sample<const W: usize>() {
        let mut u = crate::bvh::test_numbers(17);
        for n in [1usize, 2, 3, 7, 64, 1000] {
            let weights: Vec<f64> = (0..n).map(|i| ((i * 7919) % 5) as f64).collect();
            let Ok(table) = AliasTable::new(&weights) else {
                continue;
            };
            for round in 0..200 {
                // In [0, 1), every third lane off the grid (times 1/3), some negative.
                let mut bins = F32s::<W>::from_fn(|l| {
                    let x = u();
                    if l % 3 == 0 {
                        x.abs() / 3.0
                    } else if l % 3 == 1 {
                        x.abs()
                    } else {
                        x
                    }
                });
                let keeps = F32s::<W>::from_fn(|_| u() * 0.5 + 0.5);
                if round == 0 {
                    bins.0[0] = 0.0;
                    bins.0[W - 1] = 1.0 - 1.0 / (1u32 << 24) as f32;
                }
                let (chosen, p) = table.sample_lanes(bins, keeps);
                for l in 0..W {
                    let (want, want_p) = table.sample(bins.0[l], keeps.0[l]);
                    assert_eq!(
                        (chosen[l] as usize, p.0[l].to_bits()),
                        (want, want_p.to_bits())
                    );
                }
            }
        }
    }

    fn draw(table: &AliasTable, n: u64, seed: u64) -> Vec<u64> {
        let mut counts = vec![0u64; table.len()];
        for i in 0..n {
            let k = path_key(seed, i as u32, (i >> 32) as u32);
            let (b, p) = table.sample(sample_1d(k, 0, 0), sample_1d(k, 0, 1));
            assert_eq!(p, table.pmf(b));
            assert!(p > 0.0, "sampled a zero-probability bin {b}");
            counts[b] += 1;
        }
        counts
    }

    #[test]
    fn varying_weights_frequencies_and_pmfs_within_one_percent() {
        // Bins have p >= 1/36, so with 4e6 samples each expects >= 1.1e5 hits; 1% of that is
        // >= 3.4 sigma per bin... so use 1.6e7 samples: 1% >= 6.6 sigma (false failure < 1e-9).
        let weights: Vec<f64> = (1..=8).map(|i| i as f64).collect();
        let t = AliasTable::new(&weights).unwrap();
        let n = 16_000_000;
        let counts = draw(&t, n, 1);
        for (i, w) in weights.iter().enumerate() {
            let truth = w / 36.0;
            assert!((t.pmf(i) as f64 - truth).abs() < 1e-6 * truth);
            let freq = counts[i] as f64 / n as f64;
            assert!(
                (freq - truth).abs() < 0.01 * truth,
                "bin {i}: {freq} vs {truth}"
            );
        }
    }

    #[test]
    fn random_weights_pass_chi2() {
        let weights: Vec<f64> = (0..1000)
            .map(|i| sample_1d(path_key(3, i, 0), 0, 0) as f64 * 10.0)
            .collect();
        let t = AliasTable::new(&weights).unwrap();
        let n = 1_000_000;
        let counts = draw(&t, n, 2);
        let total: f64 = weights.iter().sum();
        let expected: Vec<f64> = weights.iter().map(|w| w / total * n as f64).collect();
        let r = chi2_from_counts(&counts, &expected, 0);
        assert!(r.p_value > sidak_alpha(0.01, 1), "{r:?}");
    }

    #[test]
    fn edge_cases() {
        // One non-zero weight.
        let mut w = vec![0.0; 100];
        w[37] = 2.5;
        let t = AliasTable::new(&w).unwrap();
        assert!(draw(&t, 10_000, 4)
            .iter()
            .enumerate()
            .all(|(i, &c)| (i == 37) == (c == 10_000)));
        // All equal.
        let t = AliasTable::new(&[3.0; 64]).unwrap();
        assert!((0..64).all(|i| t.pmf(i) == 1.0 / 64.0));
        let counts = draw(&t, 640_000, 5);
        // Each bin expects 10^4 (sigma 99); 6 sigma bound.
        assert!(
            counts.iter().all(|&c| (c as f64 - 10_000.0).abs() < 600.0),
            "{counts:?}"
        );
        // n = 1.
        let t = AliasTable::new(&[1e-20]).unwrap();
        assert_eq!(t.sample(0.999_999_9, 0.999_999_9), (0, 1.0));
        // Weights spanning 1e-30..1e30: the large ones keep their exact share, tiny ones are never
        // sampled beyond their (underflowing) probability.
        let w: Vec<f64> = (0..61).map(|i| 10f64.powi(i - 30)).collect();
        let t = AliasTable::new(&w).unwrap();
        let total: f64 = w.iter().sum();
        let counts = draw(&t, 1_000_000, 6);
        let top = w[60] / total;
        assert!((t.pmf(60) as f64 - top).abs() < 1e-6);
        assert!((counts[60] as f64 / 1e6 - top).abs() < 0.01 * top);
        assert!((counts[59] as f64 / 1e6 - w[59] / total).abs() < 0.01);
        assert!(counts[..50].iter().all(|&c| c == 0));
        // Bad inputs.
        assert_eq!(AliasTable::new(&[]).unwrap_err(), AliasError::Empty);
        assert_eq!(
            AliasTable::new(&[0.0, 0.0]).unwrap_err(),
            AliasError::ZeroTotal
        );
        assert!(matches!(
            AliasTable::new(&[1.0, f64::NAN]),
            Err(AliasError::InvalidWeight { index: 1, .. })
        ));
        assert!(matches!(
            AliasTable::new(&[-1.0]),
            Err(AliasError::InvalidWeight { index: 0, .. })
        ));
    }

    #[test]
    fn two_to_the_24_bins_sample_exactly() {
        // Half the bins weigh 3, half weigh 1: the heavy half must get 3/4 of the samples.
        let n = 1usize << 24;
        let w: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { 3.0 } else { 1.0 }).collect();
        let t = AliasTable::new(&w).unwrap();
        let draws = 1_000_000u64;
        let mut heavy = 0u64;
        for i in 0..draws {
            let k = path_key(9, i as u32, 0);
            let (b, p) = t.sample(sample_1d(k, 0, 0), sample_1d(k, 0, 1));
            let weight = if b % 2 == 0 { 3.0 } else { 1.0 };
            assert!(
                (p as f64 * 2.0 * n as f64 - weight).abs() < 1e-4 * weight,
                "bin {b}: pmf {p}"
            );
            heavy += (b % 2 == 0) as u64;
        }
        let f = heavy as f64 / draws as f64;
        // sigma = sqrt(0.75 * 0.25 / 1e6) = 4.3e-4; 1% of 0.75 is 17 sigma.
        assert!((f - 0.75).abs() < 0.0075, "heavy fraction {f}");
        assert!((t.pmf(0) as f64 * 2.0 * n as f64 / 3.0 - 1.0).abs() < 1e-5);
    }
}
