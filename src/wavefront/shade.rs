//! Stage `shade_hits`: for every path, the radiance its hit (or miss) contributes and what happens
//! next. Misses gather the background; hits on emitters add emission weighted by MIS against light
//! sampling; non-final hits on non-delta materials sample one light (a shadow ray), and every
//! non-final hit samples its BSDF for the next ray. Reads `PathQueue`, `HitQueue` and the scene;
//! writes the wave radiance buffer, the path's next ray, beta, eta_scale, prev_pdf and alive flag,
//! and appends to `ShadowQueue`.
//!
//! Hits are grouped by material kind (misses form their own group) with a counting sort into
//! per-worker scratch (bumpalo), then each group runs one monomorphised kernel, so a kernel never
//! branches on the material kind and a scene without glass never runs glass code. The per-path
//! work (`shade_surface`, `shade_miss`, and `shade_vertex` which dispatches between them) is
//! shared with the megakernel integrator: both run the same arithmetic on the same random numbers.

use super::queues::{
    HitQueue, PathColumns, PathQueue, ShadowItem, ShadowQueue, ShadowWriter, NO_HIT, SHADOW_TMAX,
};
use super::{LightStrategy, RenderPlan};
use crate::bvh::Hit;
use crate::materials::{
    Bsdf, DielectricBsdf, DiffuseBsdf, Material, MaterialKind, MetallicRoughness, MirrorBsdf,
    RoughDielectricBsdf, ThinDielectricBsdf,
};
use crate::math::{offset_ray_origin, power_heuristic, Frame};
use crate::sampling::{rng::bounce_stream, samples, Dim};
use crate::scene::{Scene, NO_EMITTER};
use bumpalo::Bump;
use glam::{Vec2, Vec3A};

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

/// A light sample that reaches the path if origin + t dir is free for t in (0, SHADOW_TMAX).
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    pub origin: Vec3A,
    pub dir: Vec3A,
    /// `SHADOW_TMAX` toward a point on an emitter, infinity toward the environment.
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

/// Evaluates `$body` with the type `$B` bound to the BSDF of material kind `$kind`: the one place
/// that maps kinds to kernels (the megakernel's per-path dispatch and the grouped stage use it).
macro_rules! with_bsdf {
    ($kind:expr, $B:ident => $body:expr) => {
        match $kind {
            MaterialKind::Diffuse => {
                type $B = DiffuseBsdf;
                $body
            }
            MaterialKind::MetallicRoughness => {
                type $B = MetallicRoughness;
                $body
            }
            MaterialKind::Mirror => {
                type $B = MirrorBsdf;
                $body
            }
            MaterialKind::Dielectric => {
                type $B = DielectricBsdf;
                $body
            }
            MaterialKind::ThinDielectric => {
                type $B = ThinDielectricBsdf;
                $body
            }
            MaterialKind::RoughDielectric => {
                type $B = RoughDielectricBsdf;
                $body
            }
        }
    };
}

/// Builds a kind's BSDF at a hit. `front`: the ray arrived on the side the geometric normal faces.
pub trait FromHit: Bsdf {
    fn from_hit(scene: &Scene, m: &Material, hit: &Hit, front: bool) -> Self;
}

impl FromHit for DiffuseBsdf {
    #[inline(always)]
    fn from_hit(scene: &Scene, m: &Material, hit: &Hit, _front: bool) -> Self {
        match *m {
            Material::Diffuse {
                texture: Some(t), ..
            } => DiffuseBsdf {
                albedo: scene.textures[t as usize].lookup(scene.uv(hit)),
            },
            Material::Diffuse { albedo, .. } => DiffuseBsdf { albedo },
            _ => unreachable!("diffuse kernel given {m:?}"),
        }
    }
}

impl FromHit for MetallicRoughness {
    #[inline(always)]
    fn from_hit(_: &Scene, m: &Material, _: &Hit, _: bool) -> Self {
        match *m {
            Material::MetallicRoughness(mr) => mr,
            _ => unreachable!("metallic_roughness kernel given {m:?}"),
        }
    }
}

impl FromHit for MirrorBsdf {
    #[inline(always)]
    fn from_hit(_: &Scene, m: &Material, _: &Hit, _: bool) -> Self {
        match *m {
            Material::Mirror { tint } => MirrorBsdf { tint },
            _ => unreachable!("mirror kernel given {m:?}"),
        }
    }
}

impl FromHit for DielectricBsdf {
    #[inline(always)]
    fn from_hit(_: &Scene, m: &Material, _: &Hit, front: bool) -> Self {
        match *m {
            Material::Dielectric { ior } => DielectricBsdf {
                eta: if front { ior } else { 1.0 / ior },
            },
            _ => unreachable!("dielectric kernel given {m:?}"),
        }
    }
}

impl FromHit for RoughDielectricBsdf {
    #[inline(always)]
    fn from_hit(_: &Scene, m: &Material, _: &Hit, front: bool) -> Self {
        match *m {
            Material::RoughDielectric { ior, roughness } => {
                RoughDielectricBsdf::new(if front { ior } else { 1.0 / ior }, roughness)
            }
            _ => unreachable!("rough dielectric kernel given {m:?}"),
        }
    }
}

impl FromHit for ThinDielectricBsdf {
    #[inline(always)]
    fn from_hit(_: &Scene, m: &Material, _: &Hit, _: bool) -> Self {
        match *m {
            Material::ThinDielectric { ior } => ThinDielectricBsdf { eta: ior },
            _ => unreachable!("thin dielectric kernel given {m:?}"),
        }
    }
}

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
            let (le, env_pdf) = env.radiance_pdf(path.dir, plan.env_sampling);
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
    }
    DEAD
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

    // Emission seen by this ray, MIS-weighted against having sampled this point as a light.
    let emitter = scene.prim_emitter[prim];
    if emitter != NO_EMITTER {
        let e = &scene.lights.emitters[emitter as usize];
        let le = e.radiance_towards(sp.n_geom, wo);
        if le != Vec3A::ZERO {
            let weight = match plan.light_strategy {
                _ if !plan.nee || path.prev_pdf == f32::INFINITY => 1.0,
                LightStrategy::BsdfOnly => 1.0,
                LightStrategy::LightOnly => 0.0,
                LightStrategy::Mis => {
                    let cos_light = sp.n_geom.dot(wo).abs();
                    let pdf_light = scene.lights.pick_pmf(emitter as usize) * hit.t * hit.t
                        / (cos_light * e.area);
                    power_heuristic(path.prev_pdf, pdf_light)
                }
            };
            add(radiance, beta * le * weight);
        }
    }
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

    // Next-event estimation: one light by power (an emitter, or the environment), then one point
    // on the emitter by area or one direction toward the environment.
    let mut light = None;
    if plan.nee && !B::DELTA && plan.light_strategy != LightStrategy::BsdfOnly {
        let [u_pick, u_keep, lu, lv] = samples::<4>(key, stream, Dim::LIGHT_PICK);
        let u = Vec2::new(lu, lv);
        // (direction, radiance, solid-angle pdf including the pick, shadow-ray direction and tmax)
        let sampled = match scene.lights.pick(u_pick, u_keep) {
            Some((li, pick_pmf)) if Some(li) == scene.lights.environment_index() => {
                let env = scene
                    .environment
                    .as_ref()
                    .expect("environment light without an environment");
                let [u_bin, u_keep] = samples::<2>(key, stream, Dim::ENV_BIN);
                env.sample(u_bin, u_keep, u, plan.env_sampling)
                    .and_then(|(wi, le, pdf)| {
                        let origin = offset_ray_origin(sp.p, sp.p_error, n_geom, wi);
                        (pdf > 0.0).then_some((wi, le, pick_pmf * pdf, origin, wi, f32::INFINITY))
                    })
            }
            Some((li, pick_pmf)) => {
                let e = &scene.lights.emitters[li];
                let lp = e.sample_point(u);
                let to_light = lp.p - sp.p;
                let dist2 = to_light.length_squared();
                let wi = to_light / dist2.sqrt();
                let cos_light = lp.n_geom.dot(wi).abs();
                let pdf = pick_pmf * dist2 / (cos_light * e.area);
                (cos_light > 0.0 && dist2 > 0.0 && pdf.is_finite()).then(|| {
                    let origin = offset_ray_origin(sp.p, sp.p_error, n_geom, wi);
                    let target = offset_ray_origin(lp.p, lp.p_error, lp.n_geom, origin - lp.p);
                    (
                        wi,
                        e.radiance_towards(lp.n_geom, -wi),
                        pdf,
                        origin,
                        target - origin,
                        SHADOW_TMAX,
                    )
                })
            }
            None => None,
        };
        if let Some((wi, le, pdf_light, origin, dir, tmax)) = sampled {
            let wi_local = frame.to_local(wi);
            if le != Vec3A::ZERO && wi.dot(n_geom) > 0.0 && pdf_light > 0.0 {
                let f = bsdf.eval(wo_local, wi_local) * wi_local.z.abs();
                if f != Vec3A::ZERO {
                    let weight = match plan.light_strategy {
                        LightStrategy::Mis => {
                            power_heuristic(pdf_light, bsdf.pdf(wo_local, wi_local))
                        }
                        _ => 1.0,
                    };
                    light = Some(LightSample {
                        origin,
                        dir,
                        tmax,
                        contribution: beta * f * le * (weight / pdf_light),
                    });
                }
            }
        }
    }

    // BSDF sampling for the next ray; a direction on the wrong side of the geometric surface
    // (possible with shading normals) ends the path instead of leaking light.
    let [u_lobe, bu, bv] = samples::<3>(key, stream, Dim::BSDF_LOBE);
    let u = Vec2::new(bu, bv);
    let next = bsdf.sample(wo_local, u_lobe, u).and_then(|s| {
        let wi = frame.to_world(s.wi);
        let same_side = (wi.dot(n_geom) > 0.0) == (s.wi.z > 0.0);
        (same_side && s.wi.z != 0.0 && s.weight.is_finite() && s.pdf > 0.0 && wi.is_finite())
            .then_some((wi, s))
    });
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
fn load(paths: &PathColumns, i: usize) -> PathState {
    PathState {
        key: paths.key[i],
        origin: Vec3A::new(paths.origin_x[i], paths.origin_y[i], paths.origin_z[i]),
        dir: Vec3A::new(paths.dir_x[i], paths.dir_y[i], paths.dir_z[i]),
        beta: Vec3A::new(paths.beta_r[i], paths.beta_g[i], paths.beta_b[i]),
        eta_scale: paths.eta_scale[i],
        prev_pdf: paths.prev_pdf[i],
    }
}

#[inline(always)]
fn store(
    paths: &mut PathColumns,
    i: usize,
    path: &PathState,
    r: &VertexResult,
    shadows: &mut ShadowWriter,
    failed: &mut u64,
) {
    if let Some(l) = r.light {
        shadows.push(ShadowItem {
            origin: l.origin.into(),
            dir: l.dir.into(),
            contribution: l.contribution.into(),
            tmax: l.tmax,
            slot: paths.slot[i],
        });
    }
    *failed += r.failed_sample as u64;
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
        paths.eta_scale[i] = path.eta_scale;
        paths.prev_pdf[i] = path.prev_pdf;
    }
}

/// The hit columns of the first `n` entries, sliced to one length (no per-column bounds checks in
/// loops over `0..n`).
struct HitColumns<'a> {
    t: &'a [f32],
    prim: &'a [u32],
    b1: &'a [f32],
    b2: &'a [f32],
}

impl<'a> HitColumns<'a> {
    #[inline(always)]
    fn of(hits: &'a HitQueue, n: usize) -> Self {
        HitColumns {
            t: &hits.t[..n],
            prim: &hits.prim[..n],
            b1: &hits.b1[..n],
            b2: &hits.b2[..n],
        }
    }

    #[inline(always)]
    fn at(&self, i: usize) -> Hit {
        Hit {
            t: self.t[i],
            prim: self.prim[i],
            b1: self.b1[i],
            b2: self.b2[i],
        }
    }
}

/// One kind's kernel over its index list.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn shade_group<B: FromHit>(
    scene: &Scene,
    plan: &RenderPlan,
    depth: u32,
    idx: &[u32],
    paths: &mut PathQueue,
    hits: &HitQueue,
    radiance: &mut [[f32; 3]],
    shadows: &mut ShadowWriter,
    failed: &mut u64,
) {
    let mut paths = paths.columns();
    let hits = HitColumns::of(hits, paths.slot.len());
    for &i in idx {
        let i = i as usize;
        let mut path = load(&paths, i);
        let r = shade_surface::<B>(
            scene,
            plan,
            depth,
            &mut path,
            hits.at(i),
            &mut radiance[paths.slot[i] as usize],
        );
        store(&mut paths, i, &path, &r, shadows, failed);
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
    scratch: &mut Bump,
) {
    let n = paths.len();
    let shadows = &mut shadows.writer(n);
    if !plan.split_by_material {
        let mut paths = paths.columns();
        let hits = HitColumns::of(hits, n);
        for i in 0..n {
            let mut path = load(&paths, i);
            let hit = (hits.prim[i] != NO_HIT).then(|| hits.at(i));
            let r = shade_vertex(
                scene,
                plan,
                depth,
                &mut path,
                hit,
                &mut radiance[paths.slot[i] as usize],
            );
            store(&mut paths, i, &path, &r, shadows, failed_samples);
        }
        return;
    }
    // Counting sort of path indices by group: 0 = miss, 1 + kind otherwise.
    scratch.reset();
    const GROUPS: usize = MaterialKind::COUNT + 1;
    let group = bumpalo::collections::Vec::from_iter_in(
        hits.prim[..n].iter().map(|&p| {
            if p == NO_HIT {
                0u8
            } else {
                1 + scene.prim_kind(p) as u8
            }
        }),
        scratch,
    );
    let mut start = [0usize; GROUPS + 1];
    for &g in group.iter() {
        start[g as usize + 1] += 1;
    }
    for g in 0..GROUPS {
        start[g + 1] += start[g];
    }
    let mut fill = start;
    let mut order = bumpalo::collections::Vec::with_capacity_in(n, scratch);
    order.resize(n, 0u32);
    for (i, &g) in group.iter().enumerate() {
        order[fill[g as usize]] = i as u32;
        fill[g as usize] += 1;
    }
    let range = |g: usize| &order[start[g]..start[g + 1]];
    {
        let mut paths = paths.columns();
        for &i in range(0) {
            let i = i as usize;
            let path = load(&paths, i);
            let r = shade_miss(scene, plan, &path, &mut radiance[paths.slot[i] as usize]);
            store(&mut paths, i, &path, &r, shadows, failed_samples);
        }
    }
    for kind in MaterialKind::ALL {
        let idx = range(1 + kind as usize);
        if idx.is_empty() {
            continue;
        }
        with_bsdf!(kind, B => shade_group::<B>(
            scene,
            plan,
            depth,
            idx,
            paths,
            hits,
            radiance,
            shadows,
            failed_samples,
        ));
    }
}

#[inline(always)]
pub fn add(l: &mut [f32; 3], c: Vec3A) {
    l[0] += c.x;
    l[1] += c.y;
    l[2] += c.z;
}
