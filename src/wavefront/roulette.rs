//! Stage `roulette_and_compact`: Russian roulette (`transport::russian_roulette`) on the surviving
//! paths, then stable compaction of the queue.
//! Reads and writes `PathQueue` (beta, alive); returns the number of paths still alive.

use super::queues::PathQueue;
use crate::transport::russian_roulette;
use glam::Vec3A;

#[inline(never)]
pub fn roulette_and_compact(
    paths: &mut PathQueue,
    depth: u32,
    rr_start_depth: u32,
    fixed_survival: Option<f32>,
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
                fixed_survival,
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
