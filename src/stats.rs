//! Render counters: time per stage, rays by kind, queue occupancy per bounce, failed samples.
//! Each worker fills its own `RenderStats`; they are merged at the end of every task.

use std::time::Duration;

/// Pipeline stages, in order; the index into `RenderStats::stage_ns`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Generate = 0,
    Intersect = 1,
    Shade = 2,
    Shadow = 3,
    Compact = 4,
    Film = 5,
    /// The megakernel integrator's whole path loop (it has no separate stages).
    Megakernel = 6,
}

impl Stage {
    pub const ALL: [Stage; 7] = [
        Stage::Generate,
        Stage::Intersect,
        Stage::Shade,
        Stage::Shadow,
        Stage::Compact,
        Stage::Film,
        Stage::Megakernel,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Stage::Generate => "generate",
            Stage::Intersect => "intersect",
            Stage::Shade => "shade",
            Stage::Shadow => "shadow",
            Stage::Compact => "compact",
            Stage::Film => "film",
            Stage::Megakernel => "megakernel",
        }
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct RenderStats {
    /// Thread-nanoseconds spent in each stage (summed over workers).
    pub stage_ns: [u64; 7],
    pub camera_rays: u64,
    pub extension_rays: u64,
    pub shadow_rays: u64,
    /// Paths alive at the start of each bounce, summed over waves.
    pub paths_per_bounce: Vec<u64>,
    /// BSDF samples that failed (pdf 0, non-finite, or under the surface): the path ended there.
    pub failed_samples: u64,
    /// Paths ended by Russian roulette.
    pub roulette_kills: u64,
}

impl RenderStats {
    pub fn merge(&mut self, o: &RenderStats) {
        for (a, b) in self.stage_ns.iter_mut().zip(o.stage_ns) {
            *a += b;
        }
        self.camera_rays += o.camera_rays;
        self.extension_rays += o.extension_rays;
        self.shadow_rays += o.shadow_rays;
        if self.paths_per_bounce.len() < o.paths_per_bounce.len() {
            self.paths_per_bounce.resize(o.paths_per_bounce.len(), 0);
        }
        for (a, b) in self.paths_per_bounce.iter_mut().zip(&o.paths_per_bounce) {
            *a += b;
        }
        self.failed_samples += o.failed_samples;
        self.roulette_kills += o.roulette_kills;
    }

    #[inline(always)]
    pub fn add_time(&mut self, stage: Stage, d: Duration) {
        self.stage_ns[stage as usize] += d.as_nanos() as u64;
    }

    pub fn note_bounce(&mut self, depth: u32, alive: usize) {
        let d = depth as usize;
        if self.paths_per_bounce.len() <= d {
            self.paths_per_bounce.resize(d + 1, 0);
        }
        self.paths_per_bounce[d] += alive as u64;
    }

    pub fn total_stage_ns(&self) -> u64 {
        self.stage_ns.iter().sum()
    }

    /// "generate 1% intersect 40% ..." with thread-seconds.
    pub fn stage_summary(&self) -> String {
        let total = self.total_stage_ns().max(1) as f64;
        Stage::ALL
            .iter()
            .filter(|s| self.stage_ns[**s as usize] > 0)
            .map(|s| {
                let ns = self.stage_ns[*s as usize] as f64;
                format!(
                    "{} {:.2}s ({:.0}%)",
                    s.name(),
                    ns * 1e-9,
                    100.0 * ns / total
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}
