//! Stage `roulette_and_compact`: Russian roulette on the surviving paths (survival probability =
//! the largest throughput component, capped at 1, divided out), then stable compaction of the queue.
//! Reads and writes `PathQueue` (beta, alive); returns the number of paths still alive.

use super::queues::PathQueue;
use crate::sampling::{rng::bounce_stream, sample_1d, Dim};
use glam::Vec3A;

/// Russian roulette for a path that has just scattered at bounce `depth` (so it has scattered
/// depth + 1 times). Returns the new throughput, or `None` when the path is ended.
#[inline(always)]
pub fn russian_roulette(
    beta: Vec3A,
    eta_scale: f32,
    key: u64,
    depth: u32,
    rr_start_depth: u32,
) -> Option<Vec3A> {
    if depth + 1 < rr_start_depth {
        return Some(beta);
    }
    let q = (beta * eta_scale).max_element().min(1.0);
    if q >= 1.0 {
        return Some(beta);
    }
    if !(q > 0.0) || sample_1d(key, bounce_stream(depth), Dim::ROULETTE) >= q {
        return None;
    }
    Some(beta * (1.0 / q))
}

#[inline(never)]
pub fn roulette_and_compact(
    paths: &mut PathQueue,
    depth: u32,
    rr_start_depth: u32,
    kills: &mut u64,
) -> usize {
    if depth + 1 >= rr_start_depth {
        for i in 0..paths.len() {
            if !paths.alive[i] {
                continue;
            }
            let beta = Vec3A::new(paths.beta_r[i], paths.beta_g[i], paths.beta_b[i]);
            match russian_roulette(
                beta,
                paths.eta_scale[i],
                paths.key[i],
                depth,
                rr_start_depth,
            ) {
                Some(b) => {
                    paths.beta_r[i] = b.x;
                    paths.beta_g[i] = b.y;
                    paths.beta_b[i] = b.z;
                }
                None => {
                    paths.alive[i] = false;
                    *kills += 1;
                }
            }
        }
    }
    paths.compact()
}
