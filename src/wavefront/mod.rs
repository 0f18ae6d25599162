//! The wavefront integrator. A wave is one sample index over a contiguous range of pixels, at most
//! one live path per pixel; it runs generate, then (intersect, shade, shadow, roulette + compaction)
//! once per bounce until its queue is empty, then film. Every worker owns one `Workspace` of SoA
//! queues sized to the wave, so a wave's working set stays in the core's cache.

pub mod generate;
pub mod intersect;
pub mod queues;
pub mod roulette;
pub mod shade;
pub mod shadow;

use crate::film::{accumulate_wave, FilmPixel};
use crate::scene::Scene;
use crate::transport::RenderPlan;
use crate::stats::{RenderStats, Stage};
use queues::{HitQueue, PathQueue, ShadowQueue};
use std::time::Instant;

/// One worker's queues and scratch, allocated once and reused for every wave.
pub struct Workspace {
    pub paths: PathQueue,
    pub hits: HitQueue,
    pub shadows: ShadowQueue,
    /// Radiance gathered per wave slot.
    pub radiance: Vec<[f32; 3]>,
    /// Per-stage scratch (the shade stage's sort by material kind, the shadow stage's ray stream),
    /// reset by the stage that uses it.
    pub scratch: bumpalo::Bump,
    pub stats: RenderStats,
}

impl Workspace {
    pub fn new(wave_size: usize) -> Workspace {
        Workspace {
            paths: PathQueue::with_capacity(wave_size),
            hits: HitQueue::with_capacity(wave_size),
            shadows: ShadowQueue::with_capacity(wave_size),
            radiance: Vec::with_capacity(wave_size),
            scratch: bumpalo::Bump::with_capacity(wave_size * 8),
            stats: RenderStats::default(),
        }
    }

    /// Bytes of queue memory this workspace holds.
    pub fn queue_bytes(&self) -> usize {
        self.paths.bytes()
            + self.hits.bytes()
            + self.shadows.bytes()
            + self.radiance.capacity() * 12
    }
}

macro_rules! timed {
    ($stats:expr, $stage:expr, $body:expr) => {{
        let _span = tracing::trace_span!("stage", name = $stage.name()).entered();
        let start = Instant::now();
        let r = $body;
        $stats.add_time($stage, start.elapsed());
        r
    }};
}

/// Renders sample `sample` of pixels `first_pixel .. first_pixel + film.len()` into `film`.
pub fn render_wave(
    scene: &Scene,
    plan: &RenderPlan,
    ws: &mut Workspace,
    sample: u32,
    first_pixel: u32,
    film: &mut [FilmPixel],
) {
    let count = film.len();
    let Workspace {
        scratch,
        paths,
        hits,
        shadows,
        radiance,
        stats,
    } = ws;
    radiance.clear();
    radiance.resize(count, [0.0; 3]);
    timed!(
        stats,
        Stage::Generate,
        generate::generate_camera_rays(
            &scene.camera,
            plan.seed,
            plan.sampler,
            sample,
            first_pixel,
            count as u32,
            paths
        )
    );
    stats.camera_rays += count as u64;
    let mut depth = 0u32;
    while !paths.is_empty() {
        stats.note_bounce(depth, paths.len());
        if depth > 0 {
            stats.extension_rays += paths.len() as u64;
        }
        timed!(
            stats,
            Stage::Intersect,
            intersect::intersect_closest(&scene.accel, paths, hits, scratch)
        );
        timed!(
            stats,
            Stage::Shade,
            shade::shade_hits(
                scene,
                plan,
                depth,
                paths,
                hits,
                radiance,
                shadows,
                &mut stats.failed_samples,
                scratch
            )
        );
        if plan.nee {
            stats.shadow_rays += shadows.len() as u64;
            timed!(
                stats,
                Stage::Shadow,
                shadow::trace_shadow_rays(&scene.accel, shadows, radiance, scratch)
            );
        }
        timed!(
            stats,
            Stage::Compact,
            roulette::roulette_and_compact(
                paths,
                depth,
                plan.rr_start_depth,
                plan.rr_survival,
                &mut stats.roulette_kills
            )
        );
        depth += 1;
    }
    if let Some(c) = plan.clamp {
        radiance
            .iter_mut()
            .for_each(|l| *l = crate::film::clamp_luminance(*l, c));
    }
    timed!(stats, Stage::Film, accumulate_wave(film, radiance));
}
