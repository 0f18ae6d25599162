//! Criterion: each wavefront stage on captured queues of realistic rays (camera and first-bounce
//! rays of the shipped Cornell box and material showcase), BVH build, and closest-hit / occlusion
//! traversal of a 32K-triangle icosphere, per ray and as streams. Throughput::Elements = rays (or
//! paths). Run:
//! cargo bench --bench stages
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use glam::Vec3A;
use std::hint::black_box;
use std::path::Path;
use wavepath::bvh::{build_rays, Accel, BvhPrimitive, StreamRay};
use wavepath::film::{accumulate_wave, FilmPixel};
use wavepath::sampling::warps::sample_uniform_sphere;
use wavepath::transport::RenderPlan;
use wavepath::wavefront::queues::{HitQueue, PathQueue, ShadowQueue};
use wavepath::wavefront::{generate, intersect, roulette, shade, shadow};
use wavepath::{load_scene, Overrides, Scene};

const WAVE: u32 = 4096;

struct Captured {
    camera: PathQueue,
    camera_hits: HitQueue,
    bounce: PathQueue,
    bounce_hits: HitQueue,
    shadows: ShadowQueue,
}

fn capture(scene: &Scene, plan: &RenderPlan) -> Captured {
    let mut camera = PathQueue::with_capacity(WAVE as usize);
    generate::generate_camera_rays(
        &scene.camera,
        0,
        Default::default(),
        0,
        100_000,
        WAVE,
        &mut camera,
        plan.isa,
    );
    let mut scratch = bumpalo::Bump::new();
    let mut camera_hits = HitQueue::with_capacity(WAVE as usize);
    intersect::intersect_closest(
        plan.isa,
        &scene.accel,
        &camera,
        &mut camera_hits,
        &mut scratch,
        None,
    );
    let mut bounce = camera.clone();
    let mut shadows = ShadowQueue::with_capacity(WAVE as usize);
    let mut radiance = vec![[0.0f32; 3]; WAVE as usize];
    let mut failed = 0;
    shade::shade_hits(
        scene,
        plan,
        0,
        &mut bounce,
        &camera_hits,
        &mut radiance,
        &mut shadows,
        &mut failed,
        &mut scratch,
    );
    bounce.compact::<4>();
    let mut bounce_hits = HitQueue::with_capacity(WAVE as usize);
    intersect::intersect_closest(
        plan.isa,
        &scene.accel,
        &bounce,
        &mut bounce_hits,
        &mut scratch,
        None,
    );
    Captured {
        camera,
        camera_hits,
        bounce,
        bounce_hits,
        shadows,
    }
}

fn stages(c: &mut Criterion) {
    for file in ["scenes/cornell-box.toml", "scenes/material-showcase.toml"] {
        let scene = load_scene(Path::new(file), &Overrides::default()).unwrap();
        let plan = RenderPlan::new(&scene);
        let cap = capture(&scene, &plan);
        let name = Path::new(file)
            .file_stem()
            .unwrap()
            .to_string_lossy()
            .to_string();
        let mut g = c.benchmark_group(format!("stages/{name}"));
        g.throughput(Throughput::Elements(WAVE as u64));
        g.bench_function("generate_camera_rays", |b| {
            let mut q = PathQueue::with_capacity(WAVE as usize);
            b.iter(|| {
                generate::generate_camera_rays(
                    &scene.camera,
                    0,
                    Default::default(),
                    1,
                    100_000,
                    WAVE,
                    black_box(&mut q),
                    wavepath::simd::Isa::active(),
                )
            })
        });
        for (name, rays) in [("camera", &cap.camera), ("bounce", &cap.bounce)] {
            g.throughput(Throughput::Elements(rays.len() as u64));
            g.bench_function(format!("intersect_closest {name} rays"), |b| {
                let mut h = HitQueue::with_capacity(WAVE as usize);
                let mut scratch = bumpalo::Bump::new();
                b.iter(|| {
                    intersect::intersect_closest(
                        wavepath::simd::Isa::active(),
                        &scene.accel,
                        black_box(rays),
                        &mut h,
                        &mut scratch,
                        None,
                    )
                })
            });
        }
        g.throughput(Throughput::Elements(WAVE as u64));
        g.bench_function("shade_hits camera hits", |b| {
            let mut scratch = bumpalo::Bump::new();
            let mut shadows = ShadowQueue::with_capacity(WAVE as usize);
            let mut radiance = vec![[0.0f32; 3]; WAVE as usize];
            b.iter_batched_ref(
                || cap.camera.clone(),
                |q| {
                    let mut failed = 0;
                    shade::shade_hits(
                        &scene,
                        &plan,
                        0,
                        q,
                        &cap.camera_hits,
                        &mut radiance,
                        &mut shadows,
                        &mut failed,
                        &mut scratch,
                    )
                },
                BatchSize::SmallInput,
            )
        });
        g.throughput(Throughput::Elements(cap.bounce.len() as u64));
        g.bench_function("shade_hits bounce hits", |b| {
            let mut scratch = bumpalo::Bump::new();
            let mut shadows = ShadowQueue::with_capacity(WAVE as usize);
            let mut radiance = vec![[0.0f32; 3]; WAVE as usize];
            b.iter_batched_ref(
                || cap.bounce.clone(),
                |q| {
                    let mut failed = 0;
                    shade::shade_hits(
                        &scene,
                        &plan,
                        1,
                        q,
                        &cap.bounce_hits,
                        &mut radiance,
                        &mut shadows,
                        &mut failed,
                        &mut scratch,
                    )
                },
                BatchSize::SmallInput,
            )
        });
        g.throughput(Throughput::Elements(cap.shadows.len() as u64));
        g.bench_function("trace_shadow_rays", |b| {
            let mut radiance = vec![[0.0f32; 3]; WAVE as usize];
            let mut scratch = bumpalo::Bump::new();
            b.iter(|| {
                shadow::trace_shadow_rays(
                    wavepath::simd::Isa::active(),
                    &scene.accel,
                    black_box(&cap.shadows),
                    &mut radiance,
                    &mut scratch,
                )
            })
        });
        g.throughput(Throughput::Elements(cap.bounce.len() as u64));
        g.bench_function("roulette_and_compact", |b| {
            b.iter_batched_ref(
                || {
                    let mut q = cap.bounce.clone();
                    for i in 0..q.len() {
                        q.alive[i] = i % 3 != 0;
                    }
                    q
                },
                |q| {
                    let mut kills = 0;
                    roulette::roulette_and_compact(
                        q,
                        5,
                        5,
                        None,
                        &mut kills,
                        wavepath::simd::Isa::active(),
                    )
                },
                BatchSize::SmallInput,
            )
        });
        g.throughput(Throughput::Elements(WAVE as u64));
        g.bench_function("accumulate_wave", |b| {
            let mut film = vec![FilmPixel::default(); WAVE as usize];
            let radiance = vec![[0.5f32; 3]; WAVE as usize];
            b.iter(|| accumulate_wave(black_box(&mut film), &radiance))
        });
        g.finish();
    }
}

fn icosphere_prims(levels: u32) -> Vec<BvhPrimitive> {
    // Subdivided octahedron projected to the unit sphere: 8 x 4^levels triangles.
    let mut tris: Vec<[Vec3A; 3]> = vec![];
    let (x, y, z) = (Vec3A::X, Vec3A::Y, Vec3A::Z);
    for sx in [1.0, -1.0] {
        for sy in [1.0, -1.0] {
            for sz in [1.0, -1.0] {
                tris.push([x * sx, y * sy, z * sz]);
            }
        }
    }
    for _ in 0..levels {
        tris = tris
            .iter()
            .flat_map(|[a, b, c]| {
                let (ab, bc, ca) = (
                    ((*a + *b) * 0.5).normalize(),
                    ((*b + *c) * 0.5).normalize(),
                    ((*c + *a) * 0.5).normalize(),
                );
                [[*a, ab, ca], [*b, bc, ab], [*c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    tris.into_iter().map(BvhPrimitive::Triangle).collect()
}

fn bvh(c: &mut Criterion) {
    let prims = icosphere_prims(6); // 32768 triangles
    let mut g = c.benchmark_group("bvh");
    g.sample_size(10);
    g.throughput(Throughput::Elements(prims.len() as u64));
    g.bench_function("build 32K triangles", |b| {
        b.iter(|| black_box(Accel::build(&prims).node_count()))
    });
    let accel = Accel::build(&prims);
    let n = 1 << 14;
    let rays: Vec<(Vec3A, Vec3A)> = (0..n)
        .map(|i| {
            let h = wavepath::sampling::rng::mix64(i as u64);
            let u = glam::Vec2::new(
                (h >> 40) as f32 / 16777216.0,
                ((h >> 8) & 0xffffff) as f32 / 16777216.0,
            );
            (
                sample_uniform_sphere(u) * 0.3,
                sample_uniform_sphere(glam::Vec2::new(u.y, u.x)),
            )
        })
        .collect();
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("closest hit, incoherent rays from inside", |b| {
        b.iter(|| {
            rays.iter()
                .filter(|(o, d)| accel.closest(*o, *d, f32::INFINITY).is_some())
                .count()
        })
    });
    g.bench_function("occlusion, incoherent rays from inside", |b| {
        b.iter(|| {
            rays.iter()
                .filter(|(o, d)| accel.occluded(*o, *d, 10.0))
                .count()
        })
    });
    // The same rays as the wavefront traces them: streams of one wave (4096 rays) each.
    let col = |f: fn(&(Vec3A, Vec3A)) -> f32| rays.iter().map(f).collect::<Vec<f32>>();
    let (ox, oy, oz) = (col(|r| r.0.x), col(|r| r.0.y), col(|r| r.0.z));
    let (dx, dy, dz) = (col(|r| r.1.x), col(|r| r.1.y), col(|r| r.1.z));
    let mut scratch = bumpalo::Bump::new();
    let mut streams = |tmax: f32, f: &mut dyn FnMut(&[StreamRay], &bumpalo::Bump) -> usize| {
        let mut found = 0;
        for w in (0..n).step_by(4096) {
            scratch.reset();
            let r = w..w + 4096;
            let stream = build_rays(
                [&ox[r.clone()], &oy[r.clone()], &oz[r.clone()]],
                [&dx[r.clone()], &dy[r.clone()], &dz[r]],
                |_| tmax,
                &scratch,
            );
            found += f(stream, &scratch);
        }
        found
    };
    g.bench_function("closest hit, the same rays as 4096-ray streams", |b| {
        b.iter(|| {
            streams(f32::INFINITY, &mut |rays, scratch| {
                let hits = scratch.alloc_slice_fill_copy(rays.len(), None);
                accel.closest_stream(rays, hits, scratch);
                hits.iter().filter(|h| h.is_some()).count()
            })
        })
    });
    g.bench_function("occlusion, the same rays as 4096-ray streams", |b| {
        b.iter(|| {
            streams(10.0, &mut |rays, scratch| {
                let blocked = scratch.alloc_slice_fill_copy(rays.len(), false);
                accel.occluded_stream(rays, blocked, scratch);
                blocked.iter().filter(|&&b| b).count()
            })
        })
    });
    g.finish();
}

criterion_group!(benches, stages, bvh);
criterion_main!(benches);
