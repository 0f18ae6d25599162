//! Stage `shade_hits`: for every path, the radiance its hit (or miss) contributes and what happens
//! next. Misses gather the background; hits on emitters add emission weighted by MIS against light
//! sampling; non-final hits sample one light (pushing a shadow ray) and sample the BSDF for the next
//! ray. Reads `PathQueue`, `HitQueue` and the scene; writes the wave radiance buffer, the path's next
//! ray, beta, prev_pdf and alive flag, and appends to `ShadowQueue` in path order.
//!
//! The per-path work is `shade_vertex`, which the megakernel integrator calls too, so both
//! integrators run the same arithmetic on the same random numbers.

use super::queues::{HitQueue, PathQueue, ShadowItem, ShadowQueue, NO_HIT};
use super::RenderPlan;
use crate::bvh::Hit;
use crate::materials::{diffuse, Material};
use crate::math::{offset_ray_origin, power_heuristic, Frame};
use crate::sampling::{rng::bounce_stream, sample_1d, Dim};
use crate::scene::{Scene, NO_EMITTER};
use glam::{Vec2, Vec3A};

/// The state of one path between bounces.
#[derive(Clone, Copy, Debug)]
pub struct PathState {
    pub key: u64,
    pub origin: Vec3A,
    pub dir: Vec3A,
    pub beta: Vec3A,
    /// Solid-angle pdf of the BSDF sample that produced `dir`; infinity for camera rays.
    pub prev_pdf: f32,
}

/// A light sample that reaches the path if origin + t dir is free for t in (0, SHADOW_TMAX).
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    pub origin: Vec3A,
    pub dir: Vec3A,
    pub contribution: Vec3A,
}

/// What `shade_vertex` decided.
pub struct VertexResult {
    pub alive: bool,
    pub light: Option<LightSample>,
    pub failed_sample: bool,
}

/// Shades one path at bounce `depth` given its closest hit (or `None` for a miss): adds emission
/// (MIS-weighted) or background to `radiance`, returns a light sample to test, and updates `path`
/// with the next ray and throughput when the path continues.
#[inline(always)]
pub fn shade_vertex(
    scene: &Scene,
    plan: &RenderPlan,
    depth: u32,
    path: &mut PathState,
    hit: Option<Hit>,
    radiance: &mut [f32; 3],
) -> VertexResult {
    let dead = VertexResult {
        alive: false,
        light: None,
        failed_sample: false,
    };
    let beta = path.beta;
    let Some(hit) = hit else {
        if plan.escaped {
            add(radiance, beta * scene.background);
        }
        return dead;
    };
    let prim = hit.prim as usize;
    let sp = scene.surface(&hit, path.origin, path.dir);
    let wo = -path.dir;

    // Emission seen by this ray, MIS-weighted against having sampled this point as a light.
    let emitter = scene.prim_emitter[prim];
    if emitter != NO_EMITTER {
        let e = &scene.lights.emitters[emitter as usize];
        let le = e.radiance_towards(sp.n_geom, wo);
        if le != Vec3A::ZERO {
            let weight = if plan.nee {
                let cos_light = sp.n_geom.dot(wo).abs();
                let pdf_light =
                    scene.lights.pick_pmf(emitter as usize) * hit.t * hit.t / (cos_light * e.area);
                power_heuristic(path.prev_pdf, pdf_light)
            } else {
                1.0
            };
            add(radiance, beta * le * weight);
        }
    }
    if depth >= plan.max_depth {
        return dead;
    }

    // Two-sided shading: turn both normals to the side the ray came from.
    let flip = if sp.n_geom.dot(wo) < 0.0 { -1.0 } else { 1.0 };
    let n_geom = sp.n_geom * flip;
    let frame = Frame::from_normal(sp.n_shading * flip);
    let wo_local = frame.to_local(wo);
    let Material::Diffuse { albedo } = scene.materials[scene.prim_material[prim] as usize];
    let key = path.key;
    let stream = bounce_stream(depth);

    // Next-event estimation: one emitter by power, one point on it by area.
    let mut light = None;
    if plan.nee {
        let u_pick = sample_1d(key, stream, Dim::LIGHT_PICK);
        let u_keep = sample_1d(key, stream, Dim::LIGHT_PICK_ALIAS);
        if let Some((li, pick_pmf)) = scene.lights.pick(u_pick, u_keep) {
            let e = &scene.lights.emitters[li];
            let u = Vec2::new(
                sample_1d(key, stream, Dim::LIGHT_U),
                sample_1d(key, stream, Dim::LIGHT_V),
            );
            let lp = e.sample_point(u);
            let to_light = lp.p - sp.p;
            let dist2 = to_light.length_squared();
            let wi = to_light / dist2.sqrt();
            let le = e.radiance_towards(lp.n_geom, -wi);
            let cos_light = lp.n_geom.dot(wi).abs();
            let wi_local = frame.to_local(wi);
            if le != Vec3A::ZERO && wi.dot(n_geom) > 0.0 && cos_light > 0.0 && dist2 > 0.0 {
                let f = diffuse::eval(albedo, wo_local, wi_local) * wi_local.z.abs();
                let pdf_light = pick_pmf * dist2 / (cos_light * e.area);
                if f != Vec3A::ZERO && pdf_light.is_finite() && pdf_light > 0.0 {
                    let weight = power_heuristic(pdf_light, diffuse::pdf(wo_local, wi_local));
                    let origin = offset_ray_origin(sp.p, sp.p_error, n_geom, wi);
                    let target = offset_ray_origin(lp.p, lp.p_error, lp.n_geom, origin - lp.p);
                    light = Some(LightSample {
                        origin,
                        dir: target - origin,
                        contribution: beta * f * le * (weight / pdf_light),
                    });
                }
            }
        }
    }

    // BSDF sampling for the next ray.
    let u = Vec2::new(
        sample_1d(key, stream, Dim::BSDF_U),
        sample_1d(key, stream, Dim::BSDF_V),
    );
    let next = diffuse::sample(albedo, wo_local, u).and_then(|s| {
        let wi = frame.to_world(s.wi);
        let throughput = s.f * s.wi.z.abs() / s.pdf;
        (wi.dot(n_geom) > 0.0 && throughput.is_finite()).then_some((wi, throughput, s.pdf))
    });
    match next {
        Some((wi, throughput, pdf)) => {
            path.beta = beta * throughput;
            path.origin = offset_ray_origin(sp.p, sp.p_error, n_geom, wi);
            path.dir = wi;
            path.prev_pdf = pdf;
            VertexResult {
                alive: path.beta.max_element() > 0.0,
                light,
                failed_sample: false,
            }
        }
        None => VertexResult {
            alive: false,
            light,
            failed_sample: true,
        },
    }
}

#[inline(never)]
#[allow(clippy::too_many_arguments)]
pub fn shade_hits(
    scene: &Scene,
    plan: &RenderPlan,
    depth: u32,
    paths: &mut PathQueue,
    hits: &HitQueue,
    radiance: &mut [[f32; 3]],
    shadows: &mut ShadowQueue,
    failed_samples: &mut u64,
) {
    shadows.clear();
    for i in 0..paths.len() {
        let slot = paths.slot[i];
        let mut path = PathState {
            key: paths.key[i],
            origin: Vec3A::new(paths.origin_x[i], paths.origin_y[i], paths.origin_z[i]),
            dir: Vec3A::new(paths.dir_x[i], paths.dir_y[i], paths.dir_z[i]),
            beta: Vec3A::new(paths.beta_r[i], paths.beta_g[i], paths.beta_b[i]),
            prev_pdf: paths.prev_pdf[i],
        };
        let prim = hits.prim[i];
        let hit = (prim != NO_HIT).then(|| Hit {
            t: hits.t[i],
            prim,
            b1: hits.b1[i],
            b2: hits.b2[i],
        });
        let r = shade_vertex(
            scene,
            plan,
            depth,
            &mut path,
            hit,
            &mut radiance[slot as usize],
        );
        if let Some(l) = r.light {
            shadows.push(ShadowItem {
                origin: l.origin.into(),
                dir: l.dir.into(),
                contribution: l.contribution.into(),
                slot,
            });
        }
        *failed_samples += r.failed_sample as u64;
        paths.alive[i] = r.alive;
        if r.alive {
            paths.origin_x[i] = path.origin.x;
            paths.origin_y[i] = path.origin.y;
            paths.origin_z[i] = path.origin.z;
            paths.dir_x[i] = path.dir.x;
            paths.dir_y[i] = path.dir.y;
            paths.dir_z[i] = path.dir.z;
            paths.beta_r[i] = path.beta.x;
            paths.beta_g[i] = path.beta.y;
            paths.beta_b[i] = path.beta.z;
            paths.prev_pdf[i] = path.prev_pdf;
        }
    }
}

#[inline(always)]
pub fn add(l: &mut [f32; 3], c: Vec3A) {
    l[0] += c.x;
    l[1] += c.y;
    l[2] += c.z;
}
