//! Stage `roulette_and_compact`: Russian roulette (`transport::russian_roulette`) on the surviving
//! paths, then stable compaction of the queue.
//! Reads and writes `PathQueue` (beta, alive); returns the number of paths still alive.

use super::queues::PathQueue;
use crate::simd::{Isa, Kernel};
use crate::transport::russian_roulette;
use glam::Vec3A;

#[inline(never)]
pub fn roulette_and_compact(
    paths: &mut PathQueue,
    depth: u32,
    rr_start_depth: u32,
    fixed_survival: Option<f32>,
    kills: &mut u64,
    isa: Isa,
) -> usize {
    isa.run_kernel(RouletteAndCompact {
        paths,
        depth,
        rr_start_depth,
        fixed_survival,
        kills,
    })
}

/// The stage's loops, compiled per vector level (the compaction moves 8 entries per permute).
struct RouletteAndCompact<'a> {
    paths: &'a mut PathQueue,
    depth: u32,
    rr_start_depth: u32,
    fixed_survival: Option<f32>,
    kills: &'a mut u64,
}

impl Kernel for RouletteAndCompact<'_> {
    type Output = usize;

    #[inline(always)]
    fn run<const W: usize>(self) -> usize {
        let (paths, depth, rr_start_depth) = (self.paths, self.depth, self.rr_start_depth);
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
                    self.fixed_survival,
                ) {
                    Some(b) => {
                        paths.beta_r[i] = b.x;
                        paths.beta_g[i] = b.y;
                        paths.beta_b[i] = b.z;
                    }
                    None => {
                        paths.alive[i] = false;
                        *self.kills += 1;
                    }
                }
            }
        }
        paths.compact::<W>()
    }
}
