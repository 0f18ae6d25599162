//! Deterministic random numbers: a pure function of (seed, pixel, sample index, bounce, dimension).
//! Nothing here depends on queue slots, threads or wave size, so images are bit-identical on any
//! thread count and for any wave size. Three samplers share one interface (`sample_1d`,
//! `samples`): independent numbers (a hash per dimension), padded (0,2)-sequences (`padded`: a
//! randomised 2D Sobol net per pair of dimensions) and Owen-scrambled Sobol (sobol_burley); the
//! path's key says which. Reads and writes nothing but its arguments.
//!
//! The dimension layout, per stream (stream 0: the camera; bounce `b`: stream `b + 1`):
//!
//! | dim | camera | bounce | padded pair.coordinate | Sobol 4D set |
//! |---|---|---|---|---|
//! | 0, 1 | film x, y | light pick, alias coin | 0.0, 0.1 | 0 |
//! | 2, 3 | lens u, v | light point u, v | 1.0, 1.1 | 0 |
//! | 4 | | BSDF lobe | 3.0 | 1 |
//! | 5, 6 | | BSDF direction u, v | 2.0, 2.1 | 1 |
//! | 7 | | Russian roulette | 3.1 | 1 |
//! | 8, 9 | | environment bin, keep (second draw) | 4.0, 4.1 | 2 |
//! | 10..16 | unused | unused | 5..8 | 2, 3 |
//!
//! Independent numbers hash (key, stream x 16 + dim): no limit on streams or samples. Padded pairs
//! have none either (sample indices from 2^16 on start a new epoch). Owen-scrambled Sobol covers
//! sobol_burley's 256 dimensions (bounces 0..15) and 2^16 samples; beyond, its numbers are
//! independent ones.

use super::padded;
use sobol_burley::parts as sobol_parts;

/// Dimensions used within one stream. Stream 0 belongs to the camera; bounce `b` uses stream `b + 1`.
pub struct Dim;

impl Dim {
    pub const FILM_X: u32 = 0;
    pub const FILM_Y: u32 = 1;
    pub const LENS_U: u32 = 2;
    pub const LENS_V: u32 = 3;

    pub const LIGHT_PICK: u32 = 0;
    pub const LIGHT_PICK_ALIAS: u32 = 1;
    pub const LIGHT_U: u32 = 2;
    pub const LIGHT_V: u32 = 3;
    pub const BSDF_LOBE: u32 = 4;
    pub const BSDF_U: u32 = 5;
    pub const BSDF_V: u32 = 6;
    pub const ROULETTE: u32 = 7;
    pub const ENV_BIN: u32 = 8;
    pub const ENV_KEEP: u32 = 9;

    /// Dimensions reserved per stream.
    pub const PER_STREAM: u64 = 16;
}

/// The stream index of bounce `depth` (the camera owns stream 0).
#[inline(always)]
pub fn bounce_stream(depth: u32) -> u32 {
    depth + 1
}

/// A 64-bit finaliser with full avalanche (the murmur3 / splitmix64 family).
#[inline(always)]
pub fn mix64(mut x: u64) -> u64 {
    x ^= x >> 30;
    x = x.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x ^= x >> 27;
    x = x.wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^= x >> 31;
    x
}

/// Where the random numbers of a path come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "tools", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum SamplerKind {
    /// Independent uniform numbers (a hash of the key and the dimension).
    Independent,
    /// The default. Padded (0,2)-sequences: each pair of dimensions (film, lens, light, BSDF direction, ...) is
    /// a 2D Sobol net over a pixel's samples, shuffled and digitally shifted per (pixel, bounce,
    /// pair); as cheap as independent numbers.
    #[default]
    PaddedSobol,
    /// Owen-scrambled Sobol (Burley 2020, the sobol_burley crate), one sequence per pixel: sample
    /// index = the pixel's sample index, dimension = stream x 16 + dim. Dimensions beyond the
    /// crate's 256 (bounce 15 and deeper) and sample indices from 2^16 on are independent numbers.
    Sobol,
}

/// Bit 63 marks a key of a low-discrepancy sampler, bit 62 which one (set: padded pairs, clear:
/// Sobol). Independent keys have bit 63 clear.
const LD_FLAG: u64 = 1 << 63;
const PADDED_FLAG: u64 = 1 << 62;
const PADDED_KEY: u64 = LD_FLAG | PADDED_FLAG;

/// Marks a Sobol key: bits 62..63 `10`, bits 32..62 the pixel's scramble seed, bits 16..32 the
/// sample's shuffled (Owen-scrambled, bit-reversed) index — computed once per path instead of once
/// per call — and bits 0..16 the sample index. Samples from 2^16 on get independent keys.
const SOBOL_FLAG: u64 = LD_FLAG;
/// The shuffled-index bits of a Sobol key.
const SOBOL_SHUFFLED: u64 = 0xffff_0000;

/// The key of one path: hashes the seed, the pixel index and the sample index (independent
/// numbers; bit 63 is always clear).
#[inline(always)]
pub fn path_key(seed: u64, pixel: u32, sample: u32) -> u64 {
    let a = mix64(seed ^ 0x6a09_e667_f3bc_c909);
    mix64(a ^ (((pixel as u64) << 32) | sample as u64)) & !SOBOL_FLAG
}

/// The key of one path for `kind`.
#[inline(always)]
pub fn path_key_for(kind: SamplerKind, seed: u64, pixel: u32, sample: u32) -> u64 {
    match kind {
        // A padded key: bits 32..62 the pixel's seed, bits 16..32 the bit-reversed in-epoch
        // sample index, bits 0..16 the epoch.
        SamplerKind::PaddedSobol => {
            let pixel_seed = mix64(mix64(seed ^ 0xa54f_f53a_5f1d_36f1) ^ pixel as u64) >> 34;
            let index_rev = (sample.reverse_bits() & 0xffff_0000) as u64;
            PADDED_KEY | (pixel_seed << 32) | index_rev | (sample >> padded::EPOCH_BITS) as u64
        }
        SamplerKind::Sobol if sample < (1 << 16) => {
            let scramble = mix64(mix64(seed ^ 0x3c6e_f372_fe94_f82b) ^ pixel as u64) >> 34;
            // sobol_burley's index shuffle (the first step of its `sample_4d`), once per path.
            let shuffled = sobol_parts::owen_scramble_rev(
                sample.reverse_bits(),
                sobol_parts::hash(scramble as u32 ^ 0x79c6_8e4a),
            );
            SOBOL_FLAG | (scramble << 32) | (shuffled as u64 & SOBOL_SHUFFLED) | sample as u64
        }
        _ => path_key(seed, pixel, sample),
    }
}

/// The scramble seed and the shuffled, bit-reversed sample index (its top 16 bits: the only
/// ones sobol_burley reads) of a Sobol key.
#[inline(always)]
fn sobol_parts_of(key: u64) -> (u32, u32) {
    (
        (key >> 32) as u32 & 0x3fff_ffff,
        (key & SOBOL_SHUFFLED) as u32,
    )
}

/// sobol_burley's per-dimension scramble seed (as its `sample` and `sample_4d` compute it).
#[inline(always)]
fn dimension_scramble(seed: u32, dimension_set: u32, lane: u32) -> u32 {
    const LANE: [u32; 4] = [0x912f_69ba, 0x174f_18ab, 0x691e_72ca, 0xb40c_c1b8];
    seed.wrapping_mul(0x9c8f_2d3b) ^ dimension_set ^ LANE[lane as usize & 3]
}

/// A uniform number in [0, 1 - 2^-24] for one (path key, stream, dimension).
#[inline(always)]
pub fn sample_1d(key: u64, stream: u32, dim: u32) -> f32 {
    let index = stream as u64 * Dim::PER_STREAM + dim as u64;
    if key & PADDED_KEY == PADDED_KEY {
        return padded_number(key, stream, dim);
    }
    if key & SOBOL_FLAG != 0 {
        if index < sobol_burley::NUM_DIMENSIONS as u64 {
            // sobol_burley::sample with the index shuffle taken from the key: the same number.
            let (seed, shuffled) = sobol_parts_of(key);
            let d = index as u32;
            let sobol = sobol_parts::sobol_rev(shuffled, d);
            let scramble = sobol_parts::hash(dimension_scramble(seed, d >> 2, d & 3));
            let v = sobol_parts::owen_scramble_rev(sobol, scramble).reverse_bits();
            // [0, 1) in f32 steps of 2^-24 at most, like the independent numbers.
            return sobol_parts::u32_to_f32_norm(v).min(1.0 - 1.0 / (1u64 << 24) as f32);
        }
        return independent(key & !SOBOL_SHUFFLED, index);
    }
    independent(key, index)
}

/// `N` consecutive dimensions `first .. first + N` of one stream, all within one aligned group of
/// four (`first % 4 + N <= 4`): the same numbers as `N` calls of `sample_1d`, but a Sobol key
/// computes the whole group at once (`sobol_burley::sample_4d`: the sample's index scramble
/// once, four dimensions in SIMD lanes) instead of one scramble per dimension.
#[inline(always)]
pub fn samples<const N: usize>(key: u64, stream: u32, first: u32) -> [f32; N] {
    debug_assert!(N <= 4 && first % 4 + N as u32 <= 4);
    let index = stream as u64 * Dim::PER_STREAM + first as u64;
    if key & PADDED_KEY == PADDED_KEY {
        // Dimensions of one pair compute their point once (the calls are pure and inlined).
        let mut out = [0.0; N];
        for (i, o) in out.iter_mut().enumerate() {
            *o = padded_number(key, stream, first + i as u32);
        }
        return out;
    }
    if key & SOBOL_FLAG != 0 {
        let group = index / 4;
        if group < sobol_burley::NUM_DIMENSION_SETS_4D as u64 {
            // sobol_burley::sample_4d with the index shuffle taken from the key.
            let (seed, shuffled) = sobol_parts_of(key);
            let set = group as u32;
            let sobol = sobol_parts::sobol_int4_rev(shuffled, set);
            let scramble: sobol_parts::Int4 = [0, 1, 2, 3]
                .map(|lane| dimension_scramble(seed, set, lane))
                .into();
            let four = sobol_parts::owen_scramble_int4_rev(sobol, sobol_parts::hash_int4(scramble))
                .reverse_bits()
                .to_f32_norm();
            let at = (index % 4) as usize;
            let mut out = [0.0; N];
            for (i, o) in out.iter_mut().enumerate() {
                *o = four[at + i].min(1.0 - 1.0 / (1u64 << 24) as f32);
            }
            return out;
        }
    }
    // `sample_1d`'s independent numbers. (`array::from_fn` is not inlined here and costs more
    // than the hashes.)
    let key = if key & SOBOL_FLAG != 0 {
        key & !SOBOL_SHUFFLED
    } else {
        key
    };
    let mut out = [0.0; N];
    for (i, o) in out.iter_mut().enumerate() {
        *o = independent(key, index + i as u64);
    }
    out
}

/// `samples::<N>(keys[l], stream, first)` for W paths at once, as `out[i][l]`: the same numbers.
/// Where every key is padded, the pairs are computed lane by lane in one loop the compiler can
/// vectorise (in a vector kernel the hashes and the scramble run W paths wide); other keys take
/// `samples` path by path.
#[inline(always)]
pub fn samples_lanes<const N: usize, const W: usize>(
    keys: &[u64; W],
    stream: u32,
    first: u32,
) -> [[f32; W]; N] {
    debug_assert!(N <= 4 && first % 4 + N as u32 <= 4);
    let mut out = [[0.0; W]; N];
    if keys.iter().all(|&k| k & PADDED_KEY == PADDED_KEY) {
        // Each pair once, whichever of its coordinates the N dimensions use.
        let mut done = [u32::MAX; 4];
        for i in 0..N {
            let (pair, _) = padded::slot(first + i as u32);
            if done.contains(&pair) {
                continue;
            }
            let (mut x, mut y) = ([0; W], [0; W]);
            for l in 0..W {
                let key = keys[l];
                (x[l], y[l]) = padded_pair(key, stream, pair);
            }
            done[i] = pair;
            for (j, o) in out.iter_mut().enumerate() {
                match padded::slot(first + j as u32) {
                    (p, 0) if p == pair => *o = x.map(padded::to_unit),
                    (p, _) if p == pair => *o = y.map(padded::to_unit),
                    _ => {}
                }
            }
        }
        return out;
    }
    for (l, &key) in keys.iter().enumerate() {
        let one = samples::<N>(key, stream, first);
        for i in 0..N {
            out[i][l] = one[i];
        }
    }
    out
}

/// The raw bits of pair `pair` of stream `stream` for a padded key (which holds the seed and epoch
/// in its bits outside 16..32 and the bit-reversed in-epoch index in them).
#[inline(always)]
fn padded_pair(key: u64, stream: u32, pair: u32) -> (u32, u32) {
    padded::pair_bits(key & !0xffff_0000, key as u32 & 0xffff_0000, stream, pair)
}

/// The padded-pair number of one (padded key, stream, dimension).
#[inline(always)]
fn padded_number(key: u64, stream: u32, dim: u32) -> f32 {
    let (pair, coordinate) = padded::slot(dim);
    let (x, y) = padded_pair(key, stream, pair);
    padded::to_unit(if coordinate == 0 { x } else { y })
}

/// The independent number of one (path key, dimension index).
#[inline(always)]
fn independent(key: u64, index: u64) -> f32 {
    let h = mix64(key ^ index.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sobol_numbers_are_sobol_burleys() {
        // The index shuffle moved into the key; every number must stay the crate's.
        let cap = |x: f32| x.min(1.0 - 1.0 / (1u64 << 24) as f32).to_bits();
        for (pixel, sample) in [(0, 0), (77, 3), (4095, 65535), (12, 1000)] {
            let key = path_key_for(SamplerKind::Sobol, 11, pixel, sample);
            let seed = (key >> 32) as u32 & 0x3fff_ffff;
            for d in 0..sobol_burley::NUM_DIMENSIONS {
                let want = cap(sobol_burley::sample(sample, d, seed));
                assert_eq!(sample_1d(key, d / 16, d % 16).to_bits(), want, "{d}");
            }
            for set in 0..sobol_burley::NUM_DIMENSION_SETS_4D {
                let want = sobol_burley::sample_4d(sample, set, seed);
                let got = samples::<4>(key, set / 4, (set % 4) * 4);
                for i in 0..4 {
                    assert_eq!(got[i].to_bits(), cap(want[i]), "set {set}");
                }
            }
        }
    }

    #[test]
    fn grouped_samples_equal_one_at_a_time_ones() {
        for kind in [
            SamplerKind::Independent,
            SamplerKind::PaddedSobol,
            SamplerKind::Sobol,
        ] {
            for (pixel, sample) in [(0, 0), (77, 3), (4095, 65535), (9, 70_000)] {
                let key = path_key_for(kind, 11, pixel, sample);
                for stream in [0, 1, 5, 15, 16, 40] {
                    for first in [0, 4, 8, 12] {
                        let four = samples::<4>(key, stream, first);
                        let two = samples::<2>(key, stream, first + 2);
                        for i in 0..4 {
                            let one = sample_1d(key, stream, first + i);
                            assert_eq!(four[i as usize].to_bits(), one.to_bits(), "{kind:?}");
                        }
                        assert_eq!(two, [four[2], four[3]]);
                    }
                }
            }
        }
    }

    #[test]
    fn lane_samples_equal_the_path_by_path_ones() {
        fn check<const N: usize>(keys: &[u64; 8], stream: u32, first: u32) {
            let lanes = samples_lanes::<N, 8>(keys, stream, first);
            for (l, &key) in keys.iter().enumerate() {
                let one = samples::<N>(key, stream, first);
                for i in 0..N {
                    assert_eq!(
                        lanes[i][l].to_bits(),
                        one[i].to_bits(),
                        "{first}+{i} lane {l}"
                    );
                }
            }
        }
        for kind in [
            SamplerKind::Independent,
            SamplerKind::PaddedSobol,
            SamplerKind::Sobol,
        ] {
            let keys = std::array::from_fn(|l| {
                path_key_for(kind, 11, 77 * l as u32, 70_000 * (l as u32 & 1) + l as u32)
            });
            for stream in [0, 1, 5, 40] {
                for first in [0, 4, 8, 12] {
                    check::<4>(&keys, stream, first);
                    for k in 0..2 {
                        check::<3>(&keys, stream, first + k);
                    }
                    for k in 0..3 {
                        check::<2>(&keys, stream, first + k);
                    }
                    for k in 0..4 {
                        check::<1>(&keys, stream, first + k);
                    }
                }
            }
        }
        // A chunk with keys of two samplers takes the path-by-path numbers in every lane.
        let mut mixed: [u64; 8] =
            std::array::from_fn(|l| path_key_for(SamplerKind::PaddedSobol, 3, l as u32, 9));
        mixed[5] = path_key_for(SamplerKind::Independent, 3, 5, 9);
        check::<4>(&mixed, 2, 0);
        check::<3>(&mixed, 2, 4);
    }

    #[test]
    fn samples_are_in_range_and_reproducible() {
        let k = path_key(7, 123, 4);
        for d in 0..16 {
            let u = sample_1d(k, 3, d);
            assert!((0.0..1.0).contains(&u));
            assert_eq!(u.to_bits(), sample_1d(path_key(7, 123, 4), 3, d).to_bits());
        }
        assert_ne!(sample_1d(k, 3, 0), sample_1d(path_key(8, 123, 4), 3, 0));
    }

    #[test]
    fn mean_and_pair_correlation_are_those_of_uniform_numbers() {
        // 10^6 numbers: the mean's standard error is 0.29/1000, we allow 5 sigma (false-failure rate < 1e-6).
        let n = 1_000_000u32;
        let (mut sum, mut sum_xy) = (0.0f64, 0.0f64);
        for i in 0..n {
            let k = path_key(1, i, i / 7);
            let a = sample_1d(k, 1, 0) as f64;
            let b = sample_1d(k, 1, 1) as f64;
            sum += a;
            sum_xy += (a - 0.5) * (b - 0.5);
        }
        let mean = sum / n as f64;
        let cov = sum_xy / n as f64;
        assert!((mean - 0.5).abs() < 5.0 * 0.2887 / 1000.0, "mean {mean}");
        assert!(cov.abs() < 5.0 * (1.0 / 12.0) / 1000.0, "cov {cov}");
    }
}
