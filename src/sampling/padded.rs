//! Padded (0,2)-sequences: the default sampler's numbers. Every pair of dimensions of a path is one
//! point of a two-dimensional Sobol (0,2)-sequence, randomised per (pixel, stream, pair) by a
//! nested shuffle of the sample index and a random digital shift of the point. Reads its
//! arguments and two constant 2 KB tables; writes nothing.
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
//! Cost: one 64-bit hash, one index shuffle, two table loads and a multiply per pair, where independent
//! numbers take one hash per dimension. The sequence is linear over GF(2) (a point is the XOR of
//! one column per set index bit), so the 16 index bits split into two bytes and a point is the XOR
//! of one entry from each byte's 256-entry table, with no loop and no branch.

use super::rng::mix64;

/// The bit of a padded key's sample index that starts a new epoch (2^16 samples per net).
pub const EPOCH_BITS: u32 = 16;

/// The contribution of bit `k` of the (natural-order) sample index to the point: the low 32 bits
/// are the first coordinate (van der Corput: bit k -> 2^(31-k)), the high 32 the second (the
/// second Sobol dimension, whose direction numbers obey v_k = v_(k-1) ^ (v_(k-1) >> 1)).
const fn column(k: u32) -> u64 {
    let mut v = 1u32 << 31;
    let mut i = 0;
    while i < k {
        v ^= v >> 1;
        i += 1;
    }
    ((v as u64) << 32) | (1u64 << (31 - k))
}

/// The point of every value of one byte of the shuffled, bit-reversed 16-bit index. `high`: the
/// byte holds bits 8..16 of the reversed index (natural bits 7..0), else bits 0..8 (natural bits
/// 15..8).
const fn byte_table(high: bool) -> [u64; 256] {
    let mut table = [0u64; 256];
    let mut byte = 0;
    while byte < 256 {
        let mut point = 0u64;
        let mut t = 0;
        while t < 8 {
            if byte & (1 << t) != 0 {
                // Reversed bit r (0..16) is natural bit 15 - r.
                let reversed_bit = if high { t + 8 } else { t };
                point ^= column(15 - reversed_bit);
            }
            t += 1;
        }
        table[byte as usize] = point;
        byte += 1;
    }
    table
}

static HIGH_BYTE: [u64; 256] = byte_table(true);
static LOW_BYTE: [u64; 256] = byte_table(false);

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
    let net = HIGH_BYTE[(shuffled >> 8) as usize] ^ LOW_BYTE[(shuffled & 0xff) as usize] ^ h;
    // The net fixes each coordinate's top 16 bits; below its 2^-16 resolution every sample gets
    // its own offset (a shift constant over the pixel would confine e.g. a pick among 2^24
    // environment texels to one texel in 256 for all of the pixel's samples).
    let jitter = ((shuffled as u64) ^ h).wrapping_mul(0x2545_f491_4f6c_dd1d) >> 32;
    let point = (net & 0xffff_0000_ffff_0000) | (jitter & 0xffff) | ((jitter >> 16) << 32);
    (point as u32, (point >> 32) as u32)
}

/// A raw 32-bit coordinate as a number in [0, 1 - 2^-24], in steps of 2^-24.
#[inline(always)]
pub fn to_unit(bits: u32) -> f32 {
    (bits >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The natural-order point of index `j` (< 2^16) from the tables.
    fn point(j: u32) -> (u32, u32) {
        let r = j.reverse_bits() >> 16;
        let p = HIGH_BYTE[(r >> 8) as usize] ^ LOW_BYTE[(r & 0xff) as usize];
        (p as u32, (p >> 32) as u32)
    }

    #[test]
    fn tables_hold_the_first_two_sobol_dimensions() {
        for j in [0u32, 1, 2, 3, 77, 255, 256, 4097, 40000, 65535] {
            let (x, y) = point(j);
            let rev = j.reverse_bits();
            assert_eq!(
                x,
                sobol_burley::parts::sobol_rev(rev, 0).reverse_bits(),
                "{j}"
            );
            assert_eq!(
                y,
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
