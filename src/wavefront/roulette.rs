//! Stage `roulette_and_compact`: Russian roulette on the surviving paths (survival probability =
//! the largest throughput component, capped at 1, divided out), then stable compaction of the queue.
//! Reads and writes `PathQueue` (beta, alive); returns the number of paths still alive.

use super::queues::PathQueue;
use crate::sampling::{rng::bounce_stream, sample_1d, Dim};

#[inline(never)]
pub fn roulette_and_compact(
    paths: &mut PathQueue,
    depth: u32,
    rr_start_depth: u32,
    kills: &mut u64,
) -> usize {
    if depth + 1 >= rr_start_depth {
        let stream = bounce_stream(depth);
        for i in 0..paths.len() {
            if !paths.alive[i] {
                continue;
            }
            let q = paths.beta_r[i].max(paths.beta_g[i]).max(paths.beta_b[i]);
            if q >= 1.0 {
                continue;
            }
            if !(q > 0.0) || sample_1d(paths.key[i], stream, Dim::ROULETTE) >= q {
                paths.alive[i] = false;
                *kills += 1;
            } else {
                let inv = 1.0 / q;
                paths.beta_r[i] *= inv;
                paths.beta_g[i] *= inv;
                paths.beta_b[i] *= inv;
            }
        }
    }
    paths.compact()
}
