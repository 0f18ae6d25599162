//! Russian roulette for one path: survival probability = the largest component of
//! beta x eta_scale, capped at 1 (and at 0.95 from depth 32), or a fixed probability; survivors are
//! divided by it. Reads the path's throughput and key; writes nothing.

use crate::sampling::{rng::bounce_stream, sample_1d, Dim};
use glam::Vec3A;

/// From this depth on, survival is capped at `RR_MAX_SURVIVAL`, so every path ends even where no
/// energy is lost (a closed white mirror box, clear glass): at most 20 more bounces on average.
/// Still unbiased: survivors are divided by the survival probability.
pub const RR_CAP_DEPTH: u32 = 32;
pub const RR_MAX_SURVIVAL: f32 = 0.95;

/// Russian roulette for a path that has just scattered at bounce `depth` (so it has scattered
/// depth + 1 times). Returns the new throughput, or `None` when the path is ended.
#[inline(always)]
pub fn russian_roulette(
    beta: Vec3A,
    eta_scale: f32,
    key: u64,
    depth: u32,
    rr_start_depth: u32,
    fixed_survival: Option<f32>,
) -> Option<Vec3A> {
    if depth + 1 < rr_start_depth {
        return Some(beta);
    }
    // The survival rule: the throughput's largest component (pbrt), or a fixed probability (the
    // original assignment's students used 0.8 or 0.5).
    let mut q = match fixed_survival {
        Some(p) => p,
        None => (beta * eta_scale).max_element().min(1.0),
    };
    if depth >= RR_CAP_DEPTH {
        q = q.min(RR_MAX_SURVIVAL);
    }
    if q >= 1.0 {
        return Some(beta);
    }
    if !(q > 0.0) || sample_1d(key, bounce_stream(depth), Dim::ROULETTE) >= q {
        return None;
    }
    Some(beta * (1.0 / q))
}
