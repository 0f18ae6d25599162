//! The wavefront integrator. A wave is one sample index over a contiguous range of pixels, at most
//! one live path per pixel; it runs generate, then (intersect, shade, shadow, roulette + compaction)
//! once per bounce until its queue is empty, then film. Every worker owns one `Workspace` of SoA
//! queues sized to the wave, so a wave's working set stays in the core's cache.

pub mod generate;
pub mod intersect;
pub mod queues;
pub mod roulette;
pub mod shade;
pub mod shade_lanes;
pub mod shadow;

use crate::film::{accumulate_wave, FilmPixel};
use crate::scene::Scene;
use crate::simd::Isa;
use crate::stats::{RenderStats, Stage};
use crate::transport::RenderPlan;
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

impl Workspace {
    /// Runs one stage: times it into `stats` and opens a trace span named after it, the one
    /// place either happens.
    #[inline(always)]
    fn timed<R>(&mut self, stage: Stage, body: impl FnOnce(&mut Workspace) -> R) -> R {
        let _span = tracing::trace_span!("stage", name = stage.name()).entered();
        let start = Instant::now();
        let r = body(self);
        self.stats.add_time(stage, start.elapsed());
        r
    }

    fn generate(&mut self, scene: &Scene, plan: &RenderPlan, sample: u32, first: u32, n: usize) {
        self.radiance.clear();
        self.radiance.resize(n, [0.0; 3]);
        self.timed(Stage::Generate, |w| {
            let (seed, sampler) = (plan.seed, plan.sampler);
            let count = n as u32;
            generate::generate_camera_rays(
                &scene.camera,
                seed,
                sampler,
                sample,
                first,
                count,
                &mut w.paths,
                plan.isa,
            )
        });
        self.stats.camera_rays += n as u64;
    }

    fn intersect(&mut self, scene: &Scene, isa: Isa, depth: u32) {
        self.stats.note_bounce(depth, self.paths.len());
        if depth > 0 {
            self.stats.extension_rays += self.paths.len() as u64;
        }
        let clip = (depth == 0 && scene.camera.far_clip < f32::INFINITY).then_some(&scene.camera);
        self.timed(Stage::Intersect, |w| {
            intersect::intersect_closest(
                isa,
                &scene.accel,
                &w.paths,
                &mut w.hits,
                &mut w.scratch,
                clip,
            )
        });
    }

    fn shade(&mut self, scene: &Scene, plan: &RenderPlan, depth: u32) {
        self.timed(Stage::Shade, |w| {
            let failed = &mut w.stats.failed_samples;
            let (paths, hits, radiance, shadows) =
                (&mut w.paths, &w.hits, &mut w.radiance, &mut w.shadows);
            shade::shade_hits(
                scene,
                plan,
                depth,
                paths,
                hits,
                radiance,
                shadows,
                failed,
                &mut w.scratch,
            )
        });
    }

    fn trace_shadows(&mut self, scene: &Scene, isa: Isa) {
        self.stats.shadow_rays += self.shadows.len() as u64;
        self.timed(Stage::Shadow, |w| {
            shadow::trace_shadow_rays(
                isa,
                &scene.accel,
                &w.shadows,
                &mut w.radiance,
                &mut w.scratch,
            )
        });
    }

    fn roulette(&mut self, plan: &RenderPlan, depth: u32, isa: Isa) {
        self.timed(Stage::Compact, |w| {
            let (start, fixed) = (plan.rr_start_depth, plan.rr_survival);
            roulette::roulette_and_compact(
                &mut w.paths,
                depth,
                start,
                fixed,
                &mut w.stats.roulette_kills,
                isa,
            )
        });
    }

    fn film(&mut self, plan: &RenderPlan, film: &mut [FilmPixel]) {
        if let Some(c) = plan.clamp {
            self.radiance
                .iter_mut()
                .for_each(|l| *l = crate::film::clamp_luminance(*l, c));
        }
        self.timed(Stage::Film, |w| accumulate_wave(film, &w.radiance));
    }
}

/// Sees the rays of a wave as the stages trace them (`tools::rays` records them); `()` sees
/// nothing and costs nothing.
pub trait RayObserver {
    /// The path queue, about to be intersected at bounce `depth` (0 = camera rays).
    fn closest(&mut self, _depth: u32, _paths: &PathQueue) {}
    /// The shadow queue of bounce `depth`, about to be traced.
    fn shadow(&mut self, _depth: u32, _shadows: &ShadowQueue) {}
}

impl RayObserver for () {}

/// Renders sample `sample` of pixels `first_pixel .. first_pixel + film.len()` into `film`.
pub fn render_wave(
    scene: &Scene,
    plan: &RenderPlan,
    ws: &mut Workspace,
    sample: u32,
    first_pixel: u32,
    film: &mut [FilmPixel],
) {
    render_wave_observed(scene, plan, ws, sample, first_pixel, film, &mut ());
}

/// [`render_wave`], showing every ray batch to `observer` before it is traced.
pub fn render_wave_observed(
    scene: &Scene,
    plan: &RenderPlan,
    ws: &mut Workspace,
    sample: u32,
    first_pixel: u32,
    film: &mut [FilmPixel],
    observer: &mut impl RayObserver,
) {
    ws.generate(scene, plan, sample, first_pixel, film.len());
    let mut depth = 0;
    while !ws.paths.is_empty() {
        observer.closest(depth, &ws.paths);
        ws.intersect(scene, plan.isa, depth);
        ws.shade(scene, plan, depth);
        if plan.nee {
            observer.shadow(depth, &ws.shadows);
            ws.trace_shadows(scene, plan.isa);
        }
        ws.roulette(plan, depth, plan.isa);
        depth += 1;
    }
    ws.film(plan, film);
}
