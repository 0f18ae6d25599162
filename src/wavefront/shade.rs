//! Stage `shade_hits`: runs the shared vertex shading (`transport::shade_surface`,
//! `transport::shade_miss`) over the wave's path queue. Reads `PathQueue`, `HitQueue` and the
//! scene; writes the wave radiance buffer, each path's next ray, beta, eta_scale, prev_pdf and alive
//! flag, and appends to `ShadowQueue`.
//!
//! Hits are grouped by material kind (misses form their own group) with a counting sort into
//! per-worker scratch (bumpalo), then each group runs one monomorphised kernel, so a kernel never
//! branches on the material kind and a scene without glass never runs glass code.

use super::queues::{
    HitQueue, HitView, PathColumns, PathQueue, ShadowItem, ShadowQueue, ShadowWriter, NO_HIT,
};
use super::shade_lanes::{LaneBsdf, SurfaceLanes};
use crate::materials::{with_bsdf, DiffuseBsdf, MaterialKind, MetallicRoughness};
use crate::sampling::{rng::bounce_stream, samples, Dim};
use crate::scene::environment::{EnvMap, MapPoint};
use crate::scene::{EnvSampling, Environment, LightStrategy, Scene};
use crate::simd::Kernel;
use crate::transport::{
    add_escaped, shade_miss, shade_surface, shade_vertex, FromHit, PathState, RenderPlan,
    VertexResult,
};
use bumpalo::Bump;
use glam::Vec3A;
use std::marker::PhantomData;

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

/// One kind's group of paths and what its kernel reads and writes.
pub struct Group<'a, 'w> {
    pub scene: &'a Scene,
    pub plan: &'a RenderPlan,
    pub depth: u32,
    /// The group's paths: indices into the queues.
    pub idx: &'a [u32],
    pub paths: PathColumns<'a>,
    pub hits: HitView<'a>,
    pub radiance: &'a mut [[f32; 3]],
    pub shadows: &'a mut ShadowWriter<'w>,
    pub failed: &'a mut u64,
}

/// One kind's kernel over its group, compiled per vector level (`simd::Isa`): the shading is
/// scalar, one path at a time, and gains from the wider levels' encodings only.
#[inline(never)]
fn shade_group<B: FromHit>(g: Group) {
    g.plan.isa.run_kernel(ShadeGroup::<B> {
        g,
        kind: PhantomData,
    });
}

/// The group of a kind the lanes can shade, by `SurfaceLanes`.
#[inline(never)]
fn shade_in_lanes<B: LaneBsdf>(g: Group) {
    g.plan.isa.run_kernel(SurfaceLanes::<B> {
        g,
        kind: PhantomData,
    });
}

struct ShadeGroup<'a, 'w, B> {
    g: Group<'a, 'w>,
    kind: PhantomData<B>,
}

/// Every path of the queue in queue order, each dispatching on its material kind (one kind in
/// the scene, or `--no-material-split`).
struct ShadeAll<'a, 'w> {
    scene: &'a Scene,
    plan: &'a RenderPlan,
    depth: u32,
    paths: PathColumns<'a>,
    hits: HitView<'a>,
    radiance: &'a mut [[f32; 3]],
    shadows: &'a mut ShadowWriter<'w>,
    failed: &'a mut u64,
}

impl Kernel for ShadeAll<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn run<const W: usize>(mut self) {
        for i in 0..self.paths.slot.len() {
            let mut path = load(&self.paths, i);
            let hit = if self.hits.prim[i] != NO_HIT {
                Some(self.hits.at(i))
            } else {
                None
            };
            let r = shade_vertex(
                self.scene,
                self.plan,
                self.depth,
                &mut path,
                hit,
                &mut self.radiance[self.paths.slot[i] as usize],
            );
            store(&mut self.paths, i, &path, &r, self.shadows, self.failed);
        }
    }
}

impl<B: FromHit> Kernel for ShadeGroup<'_, '_, B> {
    type Output = ();

    #[inline(always)]
    fn run<const W: usize>(self) {
        let mut g = self.g;
        let stream = bounce_stream(g.depth);
        let (scene, plan, idx) = (g.scene, g.plan, g.idx);
        let (first, second) = (span(idx, 0, AHEAD), span(idx, AHEAD, AHEAD));
        let mut ahead = if B::DELTA {
            None
        } else {
            Some(EnvPipeline::start(
                scene,
                plan,
                stream,
                first,
                second,
                g.paths.key,
            ))
        };
        for (k, &i) in idx.iter().enumerate() {
            if let (0, Some(ahead)) = (k % AHEAD, ahead.as_mut()) {
                let after = span(idx, k + 2 * AHEAD, AHEAD);
                ahead.advance(scene, plan, stream, after, g.paths.key);
            }
            let i = i as usize;
            let mut path = load(&g.paths, i);
            let r = shade_surface::<B>(
                g.scene,
                g.plan,
                g.depth,
                &mut path,
                g.hits.at(i),
                &mut g.radiance[g.paths.slot[i] as usize],
            );
            store(&mut g.paths, i, &path, &r, g.shadows, g.failed);
        }
    }
}

/// The misses of a scene lit by an environment map (sampled by its alias table): located and
/// prefetched a batch at a time, then looked up, so the texel and bin fetches of a batch overlap
/// (a sky map is far larger than the caches). What `shade_miss` computes, path for path.
struct ShadeMapMisses<'a> {
    scene: &'a Scene,
    plan: &'a RenderPlan,
    map: &'a EnvMap,
    idx: &'a [u32],
    paths: PathColumns<'a>,
    radiance: &'a mut [[f32; 3]],
}

impl Kernel for ShadeMapMisses<'_> {
    type Output = ();

    #[inline(always)]
    fn run<const W: usize>(self) {
        const BATCH: usize = 16;
        let ShadeMapMisses {
            scene,
            plan,
            map,
            idx,
            paths,
            radiance,
        } = self;
        // Batch b + 1 is located and its texels requested before batch b is looked up, so
        // the fetches have a batch's time to arrive.
        let mut points = [[MapPoint::default(); BATCH]; 2];
        let batches = idx.len().div_ceil(BATCH);
        for b in 0..=batches {
            if b < batches {
                let batch = span(idx, b * BATCH, BATCH);
                for (point, &i) in points[b % 2].iter_mut().zip(batch) {
                    let i = i as usize;
                    let dir = Vec3A::new(paths.dir_x[i], paths.dir_y[i], paths.dir_z[i]);
                    *point = map.point_of(dir);
                    map.prefetch_point(point);
                }
            }
            if b == 0 {
                continue;
            }
            let b = b - 1;
            let batch = span(idx, b * BATCH, BATCH);
            for (point, &i) in points[b % 2].iter().zip(batch) {
                let i = i as usize;
                let path = load(&paths, i);
                // `Light::eval_and_pdf` at pick probability 1, as `shade_miss` asks.
                let (le, pdf) = map.radiance_pdf_at(point);
                let radiance = &mut radiance[paths.slot[i] as usize];
                add_escaped(scene, plan, &path, le, 1.0 * pdf, radiance);
                paths.alive[i] = false;
            }
        }
    }
}

/// At most this many paths of a batch have their environment samples fetched ahead.
const AHEAD: usize = 16;

/// Environment maps (texels and sampling table) up to this size are not fetched ahead.
const CACHED_MAP_BYTES: usize = 1 << 20;

/// The environment samples a batch of paths will draw, their alias bins requested
/// (`prefetch_env_bins`); `texels` then requests the texels of the cells those bins choose.
struct EnvAhead<'a> {
    map: Option<&'a EnvMap>,
    picked: [(f32, f32); AHEAD],
    n: usize,
}

impl EnvAhead<'_> {
    const NONE: EnvAhead<'static> = EnvAhead {
        map: None,
        picked: [(0.0, 0.0); AHEAD],
        n: 0,
    };

    /// Requests the texels the located samples will read. It reads their bins: call it once the
    /// bins have had time to arrive.
    #[inline(always)]
    fn texels(&self) {
        if let Some(map) = self.map {
            for &(u_bin, u_keep) in &self.picked[..self.n] {
                map.prefetch_sample_texels(u_bin, u_keep);
            }
        }
    }
}

/// The `n` entries of `idx` from `from` on (fewer at the end, none past it).
#[inline(always)]
pub fn span(idx: &[u32], from: usize, n: usize) -> &[u32] {
    &idx[from.min(idx.len())..(from + n).min(idx.len())]
}

/// Environment samples fetched ahead of their shading, batch after batch: the alias bins two
/// batches ahead, the texels one ahead (their bins have had a batch's time to arrive), so no
/// batch waits for its own misses. `start` locates batches 0 and 1; `advance` is given batch
/// k + 2 before batch k is shaded.
pub struct EnvPipeline<'a> {
    next: EnvAhead<'a>,
}

impl<'a> EnvPipeline<'a> {
    #[inline(always)]
    pub fn start(
        scene: &'a Scene,
        plan: &RenderPlan,
        stream: u32,
        first: &[u32],
        second: &[u32],
        keys: &[u64],
    ) -> Self {
        prefetch_env_bins(scene, plan, stream, first, keys).texels();
        EnvPipeline {
            next: prefetch_env_bins(scene, plan, stream, second, keys),
        }
    }

    #[inline(always)]
    pub fn advance(
        &mut self,
        scene: &'a Scene,
        plan: &RenderPlan,
        stream: u32,
        after: &[u32],
        keys: &[u64],
    ) {
        let after = prefetch_env_bins(scene, plan, stream, after, keys);
        self.next.texels();
        self.next = after;
    }
}

/// For the paths `batch` (indices into `keys`) about to sample a light at `stream`: which will
/// pick an environment map, with the alias bins their samples will read requested (the same
/// numbers as the shading draws; changes nothing but the caches). Then `EnvAhead::texels`.
#[inline(always)]
fn prefetch_env_bins<'a>(
    scene: &'a Scene,
    plan: &RenderPlan,
    stream: u32,
    batch: &[u32],
    keys: &[u64],
) -> EnvAhead<'a> {
    let mut ahead = EnvAhead::NONE;
    let (Some(Environment::Map(map)), EnvSampling::Alias, Some(env)) = (
        &scene.environment,
        plan.env_sampling,
        scene.lights.environment_index(),
    ) else {
        return ahead;
    };
    // A map this small stays in the caches: fetching its samples ahead would only draw them twice.
    if !plan.nee
        || plan.light_strategy == LightStrategy::BsdfOnly
        || map.bytes() <= CACHED_MAP_BYTES
    {
        return ahead;
    }
    ahead.map = Some(map);
    for &i in batch.iter().take(AHEAD) {
        let key = keys[i as usize];
        let [u_pick, u_keep] = samples::<2>(key, stream, Dim::LIGHT_PICK);
        if matches!(scene.lights.pick(u_pick, u_keep), Some((li, _)) if li == env) {
            let [u_bin, u_keep] = samples::<2>(key, stream, Dim::ENV_BIN);
            map.prefetch_sample(u_bin);
            ahead.picked[ahead.n] = (u_bin, u_keep);
            ahead.n += 1;
        }
    }
    ahead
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
        let paths = paths.columns();
        let hits = hits.view(n);
        plan.isa.run_kernel(ShadeAll {
            scene,
            plan,
            depth,
            paths,
            hits,
            radiance,
            shadows,
            failed: failed_samples,
        });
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
        let paths = paths.columns();
        match (&scene.environment, plan.env_sampling) {
            (Some(Environment::Map(map)), EnvSampling::Alias) if plan.escaped => {
                plan.isa.run_kernel(ShadeMapMisses {
                    scene,
                    plan,
                    map,
                    idx: range(0),
                    paths,
                    radiance,
                });
            }
            _ => {
                let mut paths = paths;
                for &i in range(0) {
                    let i = i as usize;
                    let path = load(&paths, i);
                    let r = shade_miss(scene, plan, &path, &mut radiance[paths.slot[i] as usize]);
                    store(&mut paths, i, &path, &r, shadows, failed_samples);
                }
            }
        }
    }
    for &kind in MaterialKind::ALL {
        let idx = range(1 + kind as usize);
        if idx.is_empty() {
            continue;
        }
        let g = Group {
            scene,
            plan,
            depth,
            idx,
            paths: paths.columns(),
            hits: hits.view(n),
            radiance,
            shadows,
            failed: failed_samples,
        };
        let lanes = plan.lane_shading && depth < plan.max_depth;
        match kind {
            MaterialKind::Diffuse if lanes => shade_in_lanes::<DiffuseBsdf>(g),
            MaterialKind::MetallicRoughness if lanes && MetallicRoughness::in_lanes(scene) => {
                shade_in_lanes::<MetallicRoughness>(g)
            }
            _ => with_bsdf!(kind, B => shade_group::<B>(g)),
        }
    }
}
