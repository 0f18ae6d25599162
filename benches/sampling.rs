//! Criterion: alias-table construction for a 4096x2048 environment map and direction sampling
//! from it (throughput in texels and samples per second), and visible-normal sampling plus its
//! density for GGX and Beckmann. Run: cargo bench --bench sampling
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::{Vec2, Vec3A};
use std::hint::black_box;
use wavepath::sampling::rng::{path_key, sample_1d};
use wavepath::scene::environment::{EnvMap, SkyParams};

fn sky_texels(w: u32, h: u32) -> Vec<Vec3A> {
    // A sky gradient plus a small sun, pre-generated once.
    let p = SkyParams {
        zenith: Vec3A::new(0.15, 0.3, 0.8),
        horizon: Vec3A::new(0.7, 0.8, 1.0),
        ground: Vec3A::splat(0.2),
        sun_direction: Vec3A::new(0.5, 0.55, -0.6).normalize(),
        sun_radiance: Vec3A::splat(4e4),
        sun_angle_degrees: 0.5,
        width: w,
    };
    let m = EnvMap::sky(&p, 1.0, 0.0, "bench", &mut Vec::new()).unwrap();
    assert_eq!((m.width, m.height), (w, h));
    m.texels
}

fn env(c: &mut Criterion) {
    let (w, h) = (4096u32, 2048u32);
    let texels = sky_texels(w, h);
    let mut g = c.benchmark_group("environment");
    g.sample_size(10);
    g.throughput(Throughput::Elements((w * h) as u64));
    g.bench_function("alias table build 4096x2048", |b| {
        b.iter(|| {
            black_box(
                EnvMap::new(w, h, texels.clone(), 1.0, 0.0, "bench", &mut Vec::new())
                    .unwrap()
                    .width,
            )
        })
    });
    let map = EnvMap::new(w, h, texels.clone(), 1.0, 0.0, "bench", &mut Vec::new()).unwrap();
    let n = 1 << 16;
    let us: Vec<[f32; 4]> = (0..n)
        .map(|i| {
            let k = path_key(1, i, 0);
            [
                sample_1d(k, 0, 0),
                sample_1d(k, 0, 1),
                sample_1d(k, 0, 2),
                sample_1d(k, 0, 3),
            ]
        })
        .collect();
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("sample direction (alias)", |b| {
        b.iter(|| {
            let mut acc = 0.0f32;
            for u in &us {
                if let Some((d, l, pdf)) = map.sample(u[0], u[1], Vec2::new(u[2], u[3])) {
                    acc += d.x + l.x + pdf;
                }
            }
            black_box(acc)
        })
    });
    g.bench_function("pdf + radiance lookup", |b| {
        b.iter(|| {
            let mut acc = 0.0f32;
            for u in &us {
                let d = wavepath::sampling::warps::sample_uniform_sphere(Vec2::new(u[0], u[1]));
                acc += map.pdf(d) + map.radiance(d).x;
            }
            black_box(acc)
        })
    });
    g.finish();
}

fn microfacets(c: &mut Criterion) {
    use wavepath::materials::{Distribution, Microfacet};
    let mut g = c.benchmark_group("visible normals");
    let wo = Vec3A::new(0.5, 0.1, 0.8).normalize();
    for dist in [Distribution::Ggx, Distribution::Beckmann] {
        let m = Microfacet::new(dist, 0.2, 0.2);
        g.throughput(Throughput::Elements(1024));
        g.bench_function(format!("sample + pdf, {}", dist.name()), |b| {
            b.iter(|| {
                let mut acc = 0.0f32;
                for i in 0..1024u32 {
                    let u = Vec2::new(
                        (i as f32 * 0.618_034).fract(),
                        (i as f32 * 0.754_877_7).fract(),
                    );
                    let h = m.sample_visible_normal(black_box(wo), u);
                    acc += m.visible_normal_pdf(wo, h);
                }
                acc
            })
        });
    }
}

criterion_group!(benches, env, microfacets);
criterion_main!(benches);
