//! Ray dumps, for measuring the traversal against other ray tracers on the same rays. `dump`
//! renders a scene's waves on one thread and records every batch of closest-hit rays (camera and
//! extension) and shadow rays the stages trace, with the BVH's triangles, all in the scene's
//! normalised frame; `trace` builds a BVH over dumped triangles and times wavepath's stream
//! traversal (the intersect and shadow stages' work: ray setup and traversal) over dumped rays.
//! Reads a scene or a dump folder; writes the dump folder:
//!
//! - `triangles.f32`: per triangle 9 little-endian f32, the vertices v0, v1, v2;
//! - `closest-D.f32`, `shadow-D.f32`: per ray 7 f32, origin, direction, tmax, for bounce D
//!   (0 = camera rays and the shadow rays of their hits);
//! - `rays.json`: the counts (`{"triangles": n, "batches": [{"file", "kind", "depth", "rays"}]}`).

use crate::bvh::{build_rays_at, Accel, BuildQuality, BvhPrimitive};
use crate::film::Film;
use crate::scene::Scene;
use crate::simd::Isa;
use crate::transport::RenderPlan;
use crate::wavefront::queues::{PathQueue, ShadowQueue};
use crate::wavefront::{render_wave_observed, RayObserver, Workspace};
use bumpalo::Bump;
use glam::Vec3A;
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

/// Floats per dumped ray: origin, direction, tmax.
const RAY_FLOATS: usize = 7;
/// Rays per traced batch, the renderer's default wave size.
const BATCH: usize = 4096;

/// One dumped file of rays.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Batch {
    pub file: String,
    /// "closest" or "shadow".
    pub kind: String,
    pub depth: u32,
    pub rays: usize,
}

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct DumpIndex {
    pub triangles: usize,
    pub batches: Vec<Batch>,
}

/// The rays of every bounce, as the stages see them.
struct Recorder<'a> {
    scene: &'a Scene,
    closest: Vec<Vec<f32>>,
    shadow: Vec<Vec<f32>>,
}

fn bounce(v: &mut Vec<Vec<f32>>, depth: u32) -> &mut Vec<f32> {
    while v.len() <= depth as usize {
        v.push(Vec::new());
    }
    &mut v[depth as usize]
}

impl RayObserver for Recorder<'_> {
    fn closest(&mut self, depth: u32, p: &PathQueue) {
        let camera = &self.scene.camera;
        let clip = depth == 0 && camera.far_clip < f32::INFINITY;
        let out = bounce(&mut self.closest, depth);
        for i in 0..p.len() {
            let dir = Vec3A::new(p.dir_x[i], p.dir_y[i], p.dir_z[i]);
            let tmax = if clip {
                camera.clip_distance(dir)
            } else {
                f32::INFINITY
            };
            out.extend([
                p.origin_x[i],
                p.origin_y[i],
                p.origin_z[i],
                dir.x,
                dir.y,
                dir.z,
                tmax,
            ]);
        }
    }

    fn shadow(&mut self, depth: u32, q: &ShadowQueue) {
        let s = &q.rays;
        let out = bounce(&mut self.shadow, depth);
        for i in 0..q.len() {
            out.extend([
                s.origin_x[i],
                s.origin_y[i],
                s.origin_z[i],
                s.dir_x[i],
                s.dir_y[i],
                s.dir_z[i],
                s.tmax[i],
            ]);
        }
    }
}

fn write_f32s(path: &Path, v: &[f32]) -> Result<(), String> {
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    std::fs::write(path, bytes).map_err(|e| format!("cannot write '{}': {e}", path.display()))
}

fn read_f32s(path: &Path, per: usize) -> Result<Vec<f32>, String> {
    let bytes =
        std::fs::read(path).map_err(|e| format!("cannot read '{}': {e}", path.display()))?;
    if bytes.len() % (4 * per) != 0 {
        return Err(format!(
            "'{}' holds {} bytes, not a whole number of {per}-float records",
            path.display(),
            bytes.len()
        ));
    }
    let v: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    if let Some(i) = v.iter().position(|x| x.is_nan()) {
        return Err(format!(
            "'{}': record {} holds NaN",
            path.display(),
            i / per
        ));
    }
    Ok(v)
}

/// Renders `scene` (its resolution and spp) on one thread and writes every ray batch and the
/// triangles into `dir`. Scenes with spheres or instances are refused (the dump is for
/// single-level triangle tracers).
pub fn dump(scene: &Scene, dir: &Path) -> Result<DumpIndex, String> {
    let triangles = scene.accel.triangles().ok_or_else(|| {
        if scene.instance_count() > 0 {
            "the scene has instances: ray dumps are for scenes of plain triangles".to_string()
        } else {
            "the scene has spheres: ray dumps are for triangle-only scenes".to_string()
        }
    })?;
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create '{}': {e}", dir.display()))?;
    let plan = RenderPlan::new(scene);
    let settings = &scene.settings;
    let mut film = Film::new(settings.width, settings.height);
    let mut ws = Workspace::new(BATCH);
    let mut rec = Recorder {
        scene,
        closest: Vec::new(),
        shadow: Vec::new(),
    };
    for sample in 0..settings.spp {
        for (ci, chunk) in film.pixels.chunks_mut(BATCH).enumerate() {
            let first = (ci * BATCH) as u32;
            render_wave_observed(scene, &plan, &mut ws, sample, first, chunk, &mut rec);
        }
    }
    let flat: Vec<f32> = triangles
        .iter()
        .flat_map(|t| t.iter().flat_map(|v| [v.x, v.y, v.z]))
        .collect();
    write_f32s(&dir.join("triangles.f32"), &flat)?;
    let mut batches = Vec::new();
    for (kind, per_depth) in [("closest", &rec.closest), ("shadow", &rec.shadow)] {
        for (depth, rays) in per_depth.iter().enumerate() {
            if rays.is_empty() {
                continue;
            }
            let file = format!("{kind}-{depth}.f32");
            write_f32s(&dir.join(&file), rays)?;
            batches.push(Batch {
                file,
                kind: kind.to_string(),
                depth: depth as u32,
                rays: rays.len() / RAY_FLOATS,
            });
        }
    }
    let index = DumpIndex {
        triangles: triangles.len(),
        batches,
    };
    let json = serde_json::to_string_pretty(&index).map_err(|e| e.to_string())?;
    std::fs::write(dir.join("rays.json"), json)
        .map_err(|e| format!("cannot write '{}': {e}", dir.join("rays.json").display()))?;
    Ok(index)
}

/// What tracing one batch of dumped rays measured.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TraceResult {
    pub file: String,
    pub kind: String,
    pub depth: u32,
    pub rays: usize,
    pub threads: usize,
    /// Fastest of the repetitions.
    pub seconds: f64,
    pub mrays_per_second: f64,
    /// Rays that hit something (closest) or are blocked (shadow): the check that another tracer
    /// traced the same rays.
    pub hits: usize,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct TraceReport {
    pub triangles: usize,
    /// obvhs's build preset the BVH was built with.
    pub bvh_quality: String,
    pub build_seconds: f64,
    /// BVH nodes plus per-slot triangles and ids, over the triangle count.
    pub bytes_per_triangle: f64,
    pub isa: String,
    pub results: Vec<TraceResult>,
}

/// A dumped batch as SoA columns (origin x, y, z, direction x, y, z, tmax).
fn columns(rays: &[f32]) -> [Vec<f32>; RAY_FLOATS] {
    std::array::from_fn(|c| rays.iter().skip(c).step_by(RAY_FLOATS).copied().collect())
}

/// Traces rays `range` of `cols` as one stream; returns how many hit (or are blocked).
fn trace_range(
    isa: Isa,
    accel: &Accel,
    cols: &[Vec<f32>; RAY_FLOATS],
    range: std::ops::Range<usize>,
    shadow: bool,
    scratch: &mut Bump,
) -> usize {
    scratch.reset();
    let c = |k: usize| &cols[k][range.clone()];
    let tmax = c(6);
    let rays = build_rays_at(
        isa,
        [c(0), c(1), c(2)],
        [c(3), c(4), c(5)],
        |i| tmax[i],
        scratch,
    );
    if shadow {
        let occluded = scratch.alloc_slice_fill_copy(rays.len(), false);
        accel.occluded_stream_at(isa, rays, occluded, scratch);
        occluded.iter().filter(|&&o| o).count()
    } else {
        let found = scratch.alloc_slice_fill_copy(rays.len(), None);
        accel.closest_stream_at(isa, rays, found, scratch);
        found.iter().filter(|h| h.is_some()).count()
    }
}

/// Builds a BVH over the dump's triangles and traces each batch at every thread count, the
/// fastest of `reps` runs each.
/// Builds a BVH (obvhs preset `quality`) over a dump's triangles and times its rays on each
/// thread count (the fastest of `reps`).
pub fn trace(
    dir: &Path,
    threads: &[usize],
    reps: usize,
    quality: BuildQuality,
) -> Result<TraceReport, String> {
    let index_path = dir.join("rays.json");
    let index: DumpIndex = serde_json::from_str(
        &std::fs::read_to_string(&index_path)
            .map_err(|e| format!("cannot read '{}': {e}", index_path.display()))?,
    )
    .map_err(|e| format!("'{}': {e}", index_path.display()))?;
    let flat = read_f32s(&dir.join("triangles.f32"), 9)?;
    let prims: Vec<BvhPrimitive> = flat
        .chunks_exact(9)
        .map(|t| {
            BvhPrimitive::Triangle([
                Vec3A::new(t[0], t[1], t[2]),
                Vec3A::new(t[3], t[4], t[5]),
                Vec3A::new(t[6], t[7], t[8]),
            ])
        })
        .collect();
    if prims.len() != index.triangles {
        return Err(format!(
            "'{}' lists {} triangles, triangles.f32 holds {}",
            index_path.display(),
            index.triangles,
            prims.len()
        ));
    }
    let start = Instant::now();
    let ids: Vec<u32> = (0..prims.len() as u32).collect();
    let accel = Accel::build_with(&prims, &ids, quality);
    let build_seconds = start.elapsed().as_secs_f64();
    let isa = Isa::active();
    let mut results = Vec::new();
    let pools = threads
        .iter()
        .map(|&t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .map(|pool| (t, pool))
                .map_err(|e| format!("cannot start {t} threads: {e}"))
        })
        .collect::<Result<Vec<_>, String>>()?;
    for batch in &index.batches {
        let rays = read_f32s(&dir.join(&batch.file), RAY_FLOATS)?;
        let cols = columns(&rays);
        let n = rays.len() / RAY_FLOATS;
        let shadow = batch.kind == "shadow";
        for (t, pool) in &pools {
            let t = *t;
            let (mut best, mut hits) = (f64::INFINITY, 0);
            for _ in 0..reps.max(1) {
                let start = Instant::now();
                hits = pool.install(|| {
                    (0..n.div_ceil(BATCH))
                        .into_par_iter()
                        .map_init(Bump::new, |scratch, b| {
                            let range = b * BATCH..(n.min((b + 1) * BATCH));
                            trace_range(isa, &accel, &cols, range, shadow, scratch)
                        })
                        .sum()
                });
                best = best.min(start.elapsed().as_secs_f64());
            }
            results.push(TraceResult {
                file: batch.file.clone(),
                kind: batch.kind.clone(),
                depth: batch.depth,
                rays: n,
                threads: t,
                seconds: best,
                mrays_per_second: n as f64 / best * 1e-6,
                hits,
            });
        }
    }
    Ok(TraceReport {
        triangles: prims.len(),
        bvh_quality: quality.name().to_string(),
        build_seconds,
        bytes_per_triangle: accel.bytes() as f64 / prims.len().max(1) as f64,
        isa: isa.to_string(),
        results,
    })
}

/// The report as a table: one row per batch and thread count, then totals per kind.
pub fn to_table(r: &TraceReport) -> String {
    let mut s = format!(
        "{} triangles, BVH ({}) build {:.3} s, {:.1} bytes per triangle, {}\n",
        r.triangles, r.bvh_quality, r.build_seconds, r.bytes_per_triangle, r.isa
    );
    s += "batch            rays  threads   Mrays/s   hit or blocked\n";
    for x in &r.results {
        s += &format!(
            "{:<14} {:>8} {:>8} {:>9.2} {:>8.4}\n",
            x.file,
            x.rays,
            x.threads,
            x.mrays_per_second,
            x.hits as f64 / x.rays.max(1) as f64
        );
    }
    let mut threads: Vec<usize> = r.results.iter().map(|x| x.threads).collect();
    threads.sort_unstable();
    threads.dedup();
    for kind in ["closest", "shadow"] {
        for &t in &threads {
            let of: Vec<&TraceResult> = r
                .results
                .iter()
                .filter(|x| x.kind == kind && x.threads == t)
                .collect();
            let rays: usize = of.iter().map(|x| x.rays).sum();
            let secs: f64 = of.iter().map(|x| x.seconds).sum();
            if rays > 0 {
                s += &format!(
                    "all {kind:<10} {rays:>8} {t:>8} {:>9.2}\n",
                    rays as f64 / secs * 1e-6
                );
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::Overrides;

    fn small(path: &str) -> Scene {
        let o = Overrides {
            spp: Some(2),
            width: Some(24),
            height: Some(16),
            ..Default::default()
        };
        crate::load_scene(Path::new(path), &o).unwrap()
    }

    #[test]
    fn dumped_rays_trace_as_the_scene_traces_them() {
        let scene = small("scenes/cornell-box.toml");
        let dir = std::env::temp_dir().join(format!("wavepath-rays-{}", std::process::id()));
        let index = dump(&scene, &dir).unwrap();
        assert_eq!(index.triangles, scene.primitive_count());
        let camera = index.batches.iter().find(|b| b.file == "closest-0.f32");
        assert_eq!(camera.map(|b| b.rays), Some(24 * 16 * 2));
        assert!(index.batches.iter().any(|b| b.kind == "shadow"));
        assert!(index
            .batches
            .iter()
            .any(|b| b.kind == "closest" && b.depth >= 2));
        let report = trace(&dir, &[1, 2], 1, BuildQuality::default()).unwrap();
        assert_eq!(report.results.len(), index.batches.len() * 2);
        // Another build preset: another tree, the same answers.
        let fastest = trace(&dir, &[1], 1, BuildQuality::Fastest).unwrap();
        assert_eq!(
            (report.bvh_quality.as_str(), fastest.bvh_quality.as_str()),
            ("medium", "fastest")
        );
        for f in &fastest.results {
            let medium = report.results.iter().find(|r| r.file == f.file).unwrap();
            assert_eq!(f.hits, medium.hits, "{}", f.file);
        }
        for r in &report.results {
            // The scene's own BVH, one ray at a time, over the rays read back from the file.
            let rays = read_f32s(&dir.join(&r.file), RAY_FLOATS).unwrap();
            let expected = rays
                .chunks_exact(RAY_FLOATS)
                .filter(|x| {
                    let (o, d) = (Vec3A::new(x[0], x[1], x[2]), Vec3A::new(x[3], x[4], x[5]));
                    match r.kind.as_str() {
                        "shadow" => scene.accel.occluded(o, d, x[6]),
                        _ => scene.accel.closest(o, d, x[6]).is_some(),
                    }
                })
                .count();
            assert_eq!(r.hits, expected, "{} at {} threads", r.file, r.threads);
            assert!(r.rays > 0 && r.mrays_per_second > 0.0);
        }
        // Not a trivial answer: some rays of the camera batch hit, some leave through the open front.
        let first = &report.results[0];
        assert!(first.hits > 0 && first.hits < first.rays, "{first:?}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn spheres_and_damaged_dumps_are_refused_by_name() {
        let e = dump(
            &small("scenes/cornell-spheres.toml"),
            Path::new("/nonexistent"),
        )
        .unwrap_err();
        assert!(e.contains("spheres"), "{e}");
        let dir = std::env::temp_dir().join(format!("wavepath-rays-bad-{}", std::process::id()));
        dump(&small("scenes/cornell-box.toml"), &dir).unwrap();
        let f = dir.join("closest-0.f32");
        let mut bytes = std::fs::read(&f).unwrap();
        bytes.pop();
        std::fs::write(&f, bytes).unwrap();
        let e = trace(&dir, &[1], 1, BuildQuality::default()).unwrap_err();
        assert!(
            e.contains("closest-0.f32") && e.contains("whole number"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
