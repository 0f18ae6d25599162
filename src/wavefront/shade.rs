//! Stage `shade_hits`: for every path, the radiance its hit (or miss) contributes and what happens
//! next. Misses gather the background; hits on emitters add emission weighted by MIS against light
//! sampling; non-final hits sample one light (pushing a shadow ray) and sample the BSDF for the next
//! ray. Reads `PathQueue`, `HitQueue` and the scene; writes the wave radiance buffer, the path's next
//! ray, beta, prev_pdf and alive flag, and appends to `ShadowQueue` in path order.

use super::queues::{HitQueue, PathQueue, ShadowItem, ShadowQueue, NO_HIT};
use super::RenderPlan;
use crate::bvh::Hit;
use crate::materials::{diffuse, Material};
use crate::math::{offset_ray_origin, power_heuristic, Frame};
use crate::sampling::{rng::bounce_stream, sample_1d, Dim};
use crate::scene::{Scene, NO_EMITTER};
use glam::{Vec2, Vec3A};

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
    let stream = bounce_stream(depth);
    let last_bounce = depth >= plan.max_depth;
    for i in 0..paths.len() {
        let slot = paths.slot[i] as usize;
        let beta = Vec3A::new(paths.beta_r[i], paths.beta_g[i], paths.beta_b[i]);
        let d = Vec3A::new(paths.dir_x[i], paths.dir_y[i], paths.dir_z[i]);
        let prim = hits.prim[i];
        if prim == NO_HIT {
            if plan.escaped {
                add(&mut radiance[slot], beta * scene.background);
            }
            paths.alive[i] = false;
            continue;
        }
        let o = Vec3A::new(paths.origin_x[i], paths.origin_y[i], paths.origin_z[i]);
        let hit = Hit {
            t: hits.t[i],
            prim,
            b1: hits.b1[i],
            b2: hits.b2[i],
        };
        let sp = scene.surface(&hit, o, d);
        let wo = -d;

        // Emission seen by this ray, MIS-weighted against having sampled this point as a light.
        let emitter = scene.prim_emitter[prim as usize];
        if emitter != NO_EMITTER {
            let e = &scene.lights.emitters[emitter as usize];
            let le = e.radiance_towards(sp.n_geom, wo);
            if le != Vec3A::ZERO {
                let weight = if plan.nee {
                    let cos_light = sp.n_geom.dot(wo).abs();
                    let pdf_light = scene.lights.pick_pmf(emitter as usize) * hit.t * hit.t
                        / (cos_light * e.area);
                    power_heuristic(paths.prev_pdf[i], pdf_light)
                } else {
                    1.0
                };
                add(&mut radiance[slot], beta * le * weight);
            }
        }
        if last_bounce {
            paths.alive[i] = false;
            continue;
        }

        // Two-sided shading: turn both normals to the side the ray came from.
        let flip = if sp.n_geom.dot(wo) < 0.0 { -1.0 } else { 1.0 };
        let n_geom = sp.n_geom * flip;
        let n_shading = sp.n_shading * flip;
        let frame = Frame::from_normal(n_shading);
        let wo_local = frame.to_local(wo);
        let Material::Diffuse { albedo } =
            scene.materials[scene.prim_material[prim as usize] as usize];
        let key = paths.key[i];

        // Next-event estimation: one emitter by power, one point on it by area.
        if plan.nee {
            let u_pick = sample_1d(key, stream, Dim::LIGHT_PICK);
            let u_keep = sample_1d(key, stream, Dim::LIGHT_PICK_ALIAS);
            if let Some((li, pick_pmf)) = scene.lights.pick(u_pick, u_keep) {
                let e = &scene.lights.emitters[li];
                let lp = e.sample_point(Vec2::new(
                    sample_1d(key, stream, Dim::LIGHT_U),
                    sample_1d(key, stream, Dim::LIGHT_V),
                ));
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
                        let c = beta * f * le * (weight / pdf_light);
                        let origin = offset_ray_origin(sp.p, sp.p_error, n_geom, wi);
                        let target = offset_ray_origin(lp.p, lp.p_error, lp.n_geom, origin - lp.p);
                        let dir = target - origin;
                        shadows.push(ShadowItem {
                            origin: origin.into(),
                            dir: dir.into(),
                            contribution: c.into(),
                            slot: slot as u32,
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
                let beta = beta * throughput;
                let origin = offset_ray_origin(sp.p, sp.p_error, n_geom, wi);
                paths.origin_x[i] = origin.x;
                paths.origin_y[i] = origin.y;
                paths.origin_z[i] = origin.z;
                paths.dir_x[i] = wi.x;
                paths.dir_y[i] = wi.y;
                paths.dir_z[i] = wi.z;
                paths.beta_r[i] = beta.x;
                paths.beta_g[i] = beta.y;
                paths.beta_b[i] = beta.z;
                paths.prev_pdf[i] = pdf;
                paths.alive[i] = beta.max_element() > 0.0;
            }
            None => {
                *failed_samples += 1;
                paths.alive[i] = false;
            }
        }
    }
}

#[inline(always)]
fn add(l: &mut [f32; 3], c: Vec3A) {
    l[0] += c.x;
    l[1] += c.y;
    l[2] += c.z;
}
