//! Padded (0,2)-sequences: the default sampler's numbers. Every pair of dimensions of a path is one
//! point of a two-dimensional Sobol (0,2)-sequence, randomised per (pixel, stream, pair) by a
//! nested shuffle of the sample index and a random digital shift of the point. Reads its
//! arguments; writes nothing.
//!
//! Why it holds up: every aligned block of 2^k consecutive points of the sequence is a (0,k,2)-net
//! (each of the 2^k elementary intervals of area 2^-k holds one point), for any k <= 16. The index
//! shuffle (`sobol_burley::parts::owen_scramble_rev` on the bit-reversed index) flips each index
//! bit depending only on the bits above it, so it maps every such block onto another one: the
//! first 2^k samples of a pixel are a net, for each pair. The shuffle is nonlinear and seeded per
//! pair, which decorrelates one pair of a path from the next (padding). The shift XORs each
//! coordinate's top 16 bits with a random mask: it keeps the nets and makes every point uniform
//! over [0, 1) on its own, so estimates stay unbiased; the 16 bits below the net's resolution are
//! hashed per sample. Sample indices from 2^16 on start a new epoch
//! with new shuffles and shifts, so there is no limit on samples or dimensions.
//!
//! Cost: one 64-bit hash, three more 64-bit multiplies, one index shuffle and eight
//! shift-and-XORs per pair, where independent numbers take one hash per dimension. The first
//! coordinate of a Sobol point is the bit-reversed index and the second a fixed linear map of it
//! over GF(2) (`second_coordinate`), so there is no table, no loop and no branch, and W paths'
//! pairs compute in W-wide integer lanes.

use super::rng::mix64;

/// The bit of a padded key's sample index that starts a new epoch (2^16 samples per net).
pub const EPOCH_BITS: u32 = 16;

/// The second coordinate's top 16 bits of the Sobol point whose first coordinate's top 16 bits
/// are `x` (the first coordinate is the bit-reversed index itself, van der Corput's). The second
/// Sobol dimension's generator is Pascal's triangle mod 2: its digit i is the XOR of the first
/// coordinate's digits j with C(j, i) odd, that is (Lucas) with i a submask of j. In `x`, digit i
/// sits at bit 15 - i, so bit p of the answer is the XOR of the bits q of `x` that are submasks of
/// p: the subset-XOR transform, one shift-and-XOR per bit of the 4-bit position.
#[inline(always)]
fn second_coordinate(x: u32) -> u32 {
    let mut y = x;
    y ^= (y << 1) & 0xaaaa;
    y ^= (y << 2) & 0xcccc;
    y ^= (y << 4) & 0xf0f0;
    y ^= (y << 8) & 0xff00;
    y
}

/// Where each dimension of a stream sits: (pair, coordinate). Dimensions that are sampled
/// together share a pair: film x/y and lens u/v (camera stream); light pick and alias coin, the
/// light point, the BSDF direction, BSDF lobe and roulette, the environment's second draw.
const SLOTS: [(u32, u32); 16] = [
    (0, 0),
    (0, 1),
    (1, 0),
    (1, 1),
    (3, 0),
    (2, 0),
    (2, 1),
    (3, 1),
    (4, 0),
    (4, 1),
    (5, 0),
    (5, 1),
    (6, 0),
    (6, 1),
    (7, 0),
    (7, 1),
];

/// The pair and coordinate of dimension `dim` (< 16) of a stream.
#[inline(always)]
pub const fn slot(dim: u32) -> (u32, u32) {
    SLOTS[dim as usize & 15]
}

/// The two raw 32-bit coordinates of pair `pair` of stream `stream`, for a path whose `seed_epoch`
/// identifies (pixel seed, epoch) and whose `index_rev` holds the bit-reversed in-epoch sample
/// index in its top 16 bits.
#[inline(always)]
pub fn pair_bits(seed_epoch: u64, index_rev: u32, stream: u32, pair: u32) -> (u32, u32) {
    let h = mix64(
        seed_epoch ^ (((stream as u64) << 3) | pair as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
    );
    let shuffle_seed = (h.wrapping_mul(0xd6e8_feb8_6659_fd93) >> 32) as u32;
    let shuffled = sobol_burley::parts::owen_scramble_rev(index_rev, shuffle_seed) >> 16;
    // The net fixes each coordinate's top 16 bits (shifted by h's); below its 2^-16 resolution
    // every sample gets its own offset (a shift constant over the pixel would confine e.g. a pick
    // among 2^24 environment texels to one texel in 256 for all of the pixel's samples).
    let jitter = (((shuffled as u64) ^ h).wrapping_mul(0x2545_f491_4f6c_dd1d) >> 32) as u32;
    let x = ((shuffled << 16) ^ h as u32) & 0xffff_0000 | jitter & 0xffff;
    let y = ((second_coordinate(shuffled) << 16) ^ (h >> 32) as u32) & 0xffff_0000 | jitter >> 16;
    (x, y)
}

/// A raw 32-bit coordinate as a number in [0, 1 - 2^-24], in steps of 2^-24.
#[inline(always)]
pub fn to_unit(bits: u32) -> f32 {
    (bits >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every natural-order index of an epoch: the first coordinate is the reversed index and
    /// the second `second_coordinate` of it, bit for bit sobol_burley's first two dimensions.
    #[test]
    fn points_hold_the_first_two_sobol_dimensions() {
        for j in 0u32..1 << 16 {
            let rev = j.reverse_bits();
            let x = rev >> 16;
            assert_eq!(
                x << 16,
                sobol_burley::parts::sobol_rev(rev, 0).reverse_bits(),
                "{j}"
            );
            assert_eq!(
                second_coordinate(x) << 16,
                sobol_burley::parts::sobol_rev(rev, 1).reverse_bits(),
                "{j}"
            );
        }
    }

    /// Whether `points` (2^k of them, 32-bit coordinates) form a (0,k,2)-net: for every split
    /// k = a + b, each of the 2^a x 2^b cells holds exactly one point.
    fn is_net(points: &[(u32, u32)]) -> bool {
        let k = points.len().trailing_zeros();
        (0..=k).all(|a| {
            let b = k - a;
            let mut seen = vec![false; points.len()];
            points.iter().all(|&(x, y)| {
                let cx = if a == 0 { 0 } else { (x >> (32 - a)) as usize };
                let cy = if b == 0 { 0 } else { (y >> (32 - b)) as usize };
                let cell = (cx << b) | cy;
                !std::mem::replace(&mut seen[cell], true)
            })
        })
    }

    #[test]
    fn every_power_of_two_prefix_of_every_pair_is_a_net() {
        for (seed_epoch, stream, pair) in [
            (0u64, 0u32, 0u32),
            (0x1234_5678_0000_0000, 3, 5),
            (!0, 40, 7),
        ] {
            let points: Vec<(u32, u32)> = (0u32..4096)
                .map(|i| pair_bits(seed_epoch, i.reverse_bits() & 0xffff_0000, stream, pair))
                .collect();
            for k in 0..=12 {
                assert!(is_net(&points[..1 << k]), "2^{k} points, pair {pair}");
            }
            // The shuffle is a permutation: the whole epoch's 2^16 indices give 2^16 distinct points.
            let mut all: Vec<u32> = (0u32..1 << 16)
                .map(|i| pair_bits(seed_epoch, i.reverse_bits(), stream, pair).0)
                .collect();
            all.sort_unstable();
            all.dedup();
            assert_eq!(all.len(), 1 << 16);
        }
    }

    #[test]
    fn pairs_of_one_path_are_not_copies_of_each_other() {
        // Without the per-pair shuffle, two pairs of a path would differ by a constant XOR; with
        // it, the first coordinates of two pairs are uncorrelated over a pixel's samples.
        // 4096 samples: the correlation's standard error is 1/64; 5 sigma (false-failure rate
        // below 1e-6 per case).
        for (a, b) in [(0u32, 1u32), (1, 2), (2, 3)] {
            let n = 4096u32;
            let (mut sa, mut sb, mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for i in 0..n {
                let rev = i.reverse_bits() & 0xffff_0000;
                let x = to_unit(pair_bits(99 << 32, rev, 1, a).0) as f64;
                let y = to_unit(pair_bits(99 << 32, rev, 1, b).0) as f64;
                sa += x;
                sb += y;
                sab += x * y;
                saa += x * x;
                sbb += y * y;
            }
            let nf = n as f64;
            let cov = sab / nf - sa * sb / (nf * nf);
            let corr =
                cov / ((saa / nf - (sa / nf).powi(2)) * (sbb / nf - (sb / nf).powi(2))).sqrt();
            assert!(corr.abs() < 5.0 / 64.0, "pairs {a},{b}: correlation {corr}");
        }
    }

    #[test]
    fn bits_below_the_nets_resolution_vary_per_sample() {
        // One pixel's first 4096 samples pick among 2^24 equal bins (as a light or texel pick
        // does): the bins' low 8 bits come from below the net's 2^-16 resolution and must be
        // spread over all 256 values, not fixed per pixel. Chi-square over the 256 classes
        // (255 dof): 400 is exceeded with probability below 1e-8.
        for pair in [0u32, 3] {
            let mut counts = [0u32; 256];
            for i in 0u32..4096 {
                let (x, _) = pair_bits(7 << 32, i.reverse_bits() & 0xffff_0000, 2, pair);
                let bin = (to_unit(x) * (1u32 << 24) as f32) as u32;
                counts[(bin & 0xff) as usize] += 1;
            }
            let chi2: f64 = counts
                .iter()
                .map(|&c| (c as f64 - 16.0).powi(2) / 16.0)
                .sum();
            assert!(chi2 < 400.0, "pair {pair}: chi2 {chi2}");
        }
    }

    #[test]
    fn slots_cover_every_pair_coordinate_once() {
        let mut seen = [[false; 2]; 8];
        for d in 0..16 {
            let (p, c) = slot(d);
            assert!(!std::mem::replace(&mut seen[p as usize][c as usize], true));
        }
    }
}
