//! The per-vertex light transport both integrators share: what a path's hit (or miss) adds to its
//! pixel and where the path goes next. Misses gather the background; hits on emitters add emission
//! weighted by MIS against light sampling; non-final hits on non-delta materials sample one light,
//! and every non-final hit samples its BSDF for the next ray. Reads the scene and one `PathState`;
//! writes that path state, the pixel's radiance and at most one light sample (a shadow ray).

use super::bsdf_at_hit::FromHit;
use super::RenderPlan;
use crate::bvh::Hit;
use crate::lights::{Arrival, Light, LightLi, LightRef, Receiver};
use crate::materials::with_bsdf;
use crate::math::{offset_ray_origin, power_heuristic, Frame};
use crate::sampling::{rng::bounce_stream, samples, Dim};
use crate::scene::{LightStrategy, Scene, NO_EMITTER};
use glam::{Vec2, Vec3A};

/// Shadow rays stop this far short of the (offset) light point, as a fraction of their length.
pub const SHADOW_TMAX: f32 = 1.0 - 1e-4;

/// The state of one path between bounces.
#[derive(Clone, Copy, Debug)]
pub struct PathState {
    pub key: u64,
    pub origin: Vec3A,
    pub dir: Vec3A,
    pub beta: Vec3A,
    /// Product of eta^2 over refractions: Russian roulette looks at beta x eta_scale.
    pub eta_scale: f32,
    /// Solid-angle pdf of the BSDF sample that produced `dir`; infinity for camera rays and delta
    /// lobes (MIS weight 1 on the next emitter hit).
    pub prev_pdf: f32,
}

/// A light sample that reaches the path if origin + t dir is free for t in (0, tmax).
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    pub origin: Vec3A,
    pub dir: Vec3A,
    /// `SHADOW_TMAX` toward a point (on an emitter, or a point or spot light), infinity toward the
    /// environment or a directional light.
    pub tmax: f32,
    pub contribution: Vec3A,
}

/// What the shading of one vertex decided.
pub struct VertexResult {
    pub alive: bool,
    pub light: Option<LightSample>,
    pub failed_sample: bool,
}

const DEAD: VertexResult = VertexResult {
    alive: false,
    light: None,
    failed_sample: false,
};

/// A ray that left the scene: environment radiance, MIS-weighted against having sampled this
/// direction as a light.
#[inline(always)]
pub fn shade_miss(
    scene: &Scene,
    plan: &RenderPlan,
    path: &PathState,
    radiance: &mut [f32; 3],
) -> VertexResult {
    if plan.escaped {
        if let Some(env) = &scene.environment {
            let arrival = Arrival {
                dir: path.dir,
                t: f32::INFINITY,
                n_geom: Vec3A::ZERO,
            };
            // The pick probability multiplies the density only where MIS needs it.
            let (le, env_pdf) = env.eval_and_pdf(&arrival, 1.0, plan.env_sampling);
            add_escaped(scene, plan, path, le, env_pdf, radiance);
        }
    }
    DEAD
}

/// What `shade_miss` adds for an escaped ray that finds radiance `le` whose environment
/// sampling density (without the pick probability) is `env_pdf`.
#[inline(always)]
pub fn add_escaped(
    scene: &Scene,
    plan: &RenderPlan,
    path: &PathState,
    le: Vec3A,
    env_pdf: f32,
    radiance: &mut [f32; 3],
) {
    let weight = match (plan.light_strategy, scene.lights.environment_index()) {
        _ if !plan.nee || path.prev_pdf == f32::INFINITY => 1.0,
        (LightStrategy::BsdfOnly, _) | (_, None) => 1.0,
        (LightStrategy::LightOnly, _) => 0.0,
        (LightStrategy::Mis, Some(i)) => {
            power_heuristic(path.prev_pdf, scene.lights.pick_pmf(i) * env_pdf)
        }
    };
    add(radiance, path.beta * le * weight);
}

/// Emission seen by the ray of `path` at `hit` (geometric normal `n_geom`), MIS-weighted against
/// having sampled this point as a light, added to `radiance`.
#[inline(always)]
pub fn add_emission(
    scene: &Scene,
    plan: &RenderPlan,
    path: &PathState,
    hit: &Hit,
    n_geom: Vec3A,
    radiance: &mut [f32; 3],
) {
    let emitter = scene.prim_emitter[hit.prim as usize];
    if emitter == NO_EMITTER {
        return;
    }
    let e = &scene.lights.emitters[emitter as usize];
    let arrival = Arrival {
        dir: path.dir,
        t: hit.t,
        n_geom,
    };
    let le = e.eval(&arrival);
    if le != Vec3A::ZERO {
        let weight = match plan.light_strategy {
            _ if !plan.nee || path.prev_pdf == f32::INFINITY => 1.0,
            LightStrategy::BsdfOnly => 1.0,
            LightStrategy::LightOnly => 0.0,
            LightStrategy::Mis => {
                let pick_pmf = scene.lights.pick_pmf(emitter as usize);
                power_heuristic(
                    path.prev_pdf,
                    e.pdf_li(&arrival, pick_pmf, plan.env_sampling),
                )
            }
        };
        add(radiance, path.beta * le * weight);
    }
}

/// A direction toward light `li` (picked with probability `pick_pmf`) from `at`, with `u` the
/// light's two numbers; None where the strategy samples no such light or the sample fails.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn sample_picked_light(
    scene: &Scene,
    plan: &RenderPlan,
    li: usize,
    pick_pmf: f32,
    at: &Receiver,
    u: Vec2,
    key: u64,
    stream: u32,
) -> Option<LightLi> {
    let l = scene.light(li);
    if plan.light_strategy == LightStrategy::BsdfOnly && !l.is_delta() {
        return None;
    }
    // Drawn here rather than in a closure that draws them: a closure with work in it stays a
    // function of its own, compiled for the baseline level and called.
    let more = match l {
        LightRef::Environment(_) => samples::<2>(key, stream, Dim::ENV_BIN),
        _ => [0.0; 2],
    };
    l.sample_li(at, pick_pmf, u, move || more, plan.env_sampling)
}

/// Shades one path at bounce `depth` on a hit whose material is of kind `B`.
#[inline(always)]
pub fn shade_surface<B: FromHit>(
    scene: &Scene,
    plan: &RenderPlan,
    depth: u32,
    path: &mut PathState,
    hit: Hit,
    radiance: &mut [f32; 3],
) -> VertexResult {
    let prim = hit.prim as usize;
    let beta = path.beta;
    let sp = scene.surface(&hit, path.origin, path.dir);
    let wo = -path.dir;

    add_emission(scene, plan, path, &hit, sp.n_geom, radiance);
    if depth >= plan.max_depth {
        return DEAD;
    }

    // Two-sided shading: turn both normals to the side the ray came from.
    let front = sp.n_geom.dot(wo) >= 0.0;
    let flip = if front { 1.0 } else { -1.0 };
    let n_geom = sp.n_geom * flip;
    let frame = Frame::from_normal(sp.n_shading * flip);
    let wo_local = frame.to_local(wo);
    let bsdf = B::from_hit(
        scene,
        &scene.materials[scene.prim_material[prim] as usize],
        &hit,
        front,
    );
    let key = path.key;
    let stream = bounce_stream(depth);

    // Next-event estimation: one light (`LightSet::pick`), then one direction toward it. With
    // `BsdfOnly`, only delta lights (which BSDF sampling cannot find) are sampled.
    let mut light = None;
    let sample_lights = plan.light_strategy != LightStrategy::BsdfOnly || plan.delta_lights;
    if plan.nee && !B::DELTA && sample_lights {
        let [u_pick, u_keep, lu, lv] = samples::<4>(key, stream, Dim::LIGHT_PICK);
        let at = Receiver {
            p: sp.p,
            p_error: sp.p_error,
            n: n_geom,
        };
        let sampled = match scene.lights.pick(u_pick, u_keep) {
            Some((li, pick_pmf)) => sample_picked_light(
                scene,
                plan,
                li,
                pick_pmf,
                &at,
                Vec2::new(lu, lv),
                key,
                stream,
            ),
            None => None,
        };
        if let Some(ls) = sampled {
            let wi_local = frame.to_local(ls.wi);
            // The light must lie on the side of the geometric surface that its local direction
            // says (shading normals can disagree); behind the surface only a transmitting BSDF
            // can receive it, through refraction.
            let above = ls.wi.dot(n_geom) > 0.0;
            let receivable = (above || B::TRANSMISSION) && above == (wi_local.z > 0.0);
            if ls.radiance != Vec3A::ZERO && receivable && ls.pdf > 0.0 {
                let f = bsdf.eval(wo_local, wi_local) * wi_local.z.abs();
                if f != Vec3A::ZERO {
                    let weight = match plan.light_strategy {
                        LightStrategy::Mis if !ls.delta => {
                            power_heuristic(ls.pdf, bsdf.pdf(wo_local, wi_local))
                        }
                        _ => 1.0,
                    };
                    light = Some(LightSample {
                        origin: ls.origin,
                        dir: ls.dir,
                        tmax: ls.tmax,
                        contribution: beta * f * ls.radiance * (weight / ls.pdf),
                    });
                }
            }
        }
    }

    // BSDF sampling for the next ray; a direction on the wrong side of the geometric surface
    // (possible with shading normals) ends the path instead of leaking light.
    let [u_lobe, bu, bv] = samples::<3>(key, stream, Dim::BSDF_LOBE);
    let u = Vec2::new(bu, bv);
    let next = match bsdf.sample(wo_local, u_lobe, u) {
        Some(s) => {
            let wi = frame.to_world(s.wi);
            let same_side = (wi.dot(n_geom) > 0.0) == (s.wi.z > 0.0);
            (same_side && s.wi.z != 0.0 && s.weight.is_finite() && s.pdf > 0.0 && wi.is_finite())
                .then_some((wi, s))
        }
        None => None,
    };
    match next {
        Some((wi, s)) => {
            path.beta = beta * s.weight;
            path.eta_scale *= s.eta * s.eta;
            path.origin = offset_ray_origin(sp.p, sp.p_error, n_geom, wi);
            path.dir = wi;
            path.prev_pdf = if s.delta { f32::INFINITY } else { s.pdf };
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

/// The shading of one vertex, dispatching on the hit's material kind (the megakernel's entry).
#[inline(always)]
pub fn shade_vertex(
    scene: &Scene,
    plan: &RenderPlan,
    depth: u32,
    path: &mut PathState,
    hit: Option<Hit>,
    radiance: &mut [f32; 3],
) -> VertexResult {
    let Some(hit) = hit else {
        return shade_miss(scene, plan, path, radiance);
    };
    with_bsdf!(scene.prim_kind(hit.prim), B => shade_surface::<B>(scene, plan, depth, path, hit, radiance))
}

#[inline(always)]
pub fn add(l: &mut [f32; 3], c: Vec3A) {
    l[0] += c.x;
    l[1] += c.y;
    l[2] += c.z;
}
