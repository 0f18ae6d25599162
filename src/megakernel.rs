//! The megakernel integrator: one path at a time per thread, from camera ray to termination, with
//! the same per-vertex shading (`shade_vertex`), Russian roulette and random-number keys as the
//! wavefront pipeline. It is the wavefront's test oracle (same scene and seed give the same image,
//! bit for bit) and the baseline the benchmark reports a ratio against.
//! Reads the scene; writes the film pixels of one wave-sized chunk.

use crate::film::{accumulate_sample, FilmPixel};
use crate::scene::Scene;
use crate::stats::{RenderStats, Stage};
use crate::transport::{add, camera_ray, russian_roulette, shade_vertex, PathState, RenderPlan};
use std::time::Instant;

/// Renders sample `sample` of pixels `first_pixel .. first_pixel + film.len()`, one path at a time.
pub fn render_chunk(
    scene: &Scene,
    plan: &RenderPlan,
    sample: u32,
    first_pixel: u32,
    film: &mut [FilmPixel],
    stats: &mut RenderStats,
) {
    let start = Instant::now();
    let (mut extension, mut shadow, mut failed, mut kills) = (0u64, 0u64, 0u64, 0u64);
    for (slot, px) in film.iter_mut().enumerate() {
        let (key, origin, dir) = camera_ray(
            &scene.camera,
            plan.seed,
            plan.sampler,
            sample,
            first_pixel + slot as u32,
        );
        let mut path = PathState {
            key,
            origin,
            dir,
            beta: glam::Vec3A::ONE,
            eta_scale: 1.0,
            prev_pdf: f32::INFINITY,
        };
        let mut radiance = [0.0f32; 3];
        let mut depth = 0u32;
        loop {
            extension += (depth > 0) as u64;
            stats.note_bounce(depth, 1);
            let tmax = if depth == 0 {
                scene.camera.clip_distance(path.dir)
            } else {
                f32::INFINITY
            };
            let hit = scene.accel.closest(path.origin, path.dir, tmax);
            let r = shade_vertex(scene, plan, depth, &mut path, hit, &mut radiance);
            failed += r.failed_sample as u64;
            if let Some(l) = r.light {
                shadow += 1;
                if !scene.accel.occluded(l.origin, l.dir, l.tmax) {
                    add(&mut radiance, l.contribution);
                }
            }
            if !r.alive {
                break;
            }
            match russian_roulette(
                path.beta,
                path.eta_scale,
                key,
                depth,
                plan.rr_start_depth,
                plan.rr_survival,
            ) {
                Some(b) => path.beta = b,
                None => {
                    kills += 1;
                    break;
                }
            }
            depth += 1;
        }
        if let Some(c) = plan.clamp {
            radiance = crate::film::clamp_luminance(radiance, c);
        }
        accumulate_sample(px, &radiance);
    }
    stats.camera_rays += film.len() as u64;
    stats.extension_rays += extension;
    stats.shadow_rays += shadow;
    stats.failed_samples += failed;
    stats.roulette_kills += kills;
    stats.add_time(Stage::Megakernel, start.elapsed());
}
