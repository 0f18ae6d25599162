//! The wavefront pipeline and the megakernel integrator agree. They share the per-vertex shading,
//! roulette and random-number keys, so at a fixed seed the images must be identical bit for bit —
//! which implies that a per-pixel Z-test of the two would pass — and a per-tile Z-test against
//! an independent megakernel render (another seed) must accept.

use std::path::Path;
use wavepath::film::Film;
use wavepath::{load_scene, render, Integrator, Overrides, RenderOptions};

fn film(scene_file: &str, integrator: Integrator, seed: u64, spp: u32) -> Film {
    let o = Overrides {
        spp: Some(spp),
        width: Some(64),
        height: Some(64),
        seed: Some(seed),
        ..Default::default()
    };
    let scene = load_scene(Path::new(scene_file), &o).unwrap();
    render(
        &scene,
        &RenderOptions {
            integrator,
            wave_size: 1000,
            ..Default::default()
        },
    )
    .film
}

const SEED_A: u64 = 1;
const SEED_B: u64 = 2;
fn scenes() -> Vec<std::path::PathBuf> {
    let s = wavepath::tools::bench::shipped_scenes(Path::new("scenes"));
    assert!(s.len() >= 5, "shipped scenes missing: {s:?}");
    s
}

#[test]
fn identical_images_at_the_same_seed() {
    for s in scenes() {
        let s = s.to_str().unwrap();
        let a = film(s, Integrator::Wavefront, 3, 4);
        let b = film(s, Integrator::Megakernel, 3, 4);
        assert!(a.pixels == b.pixels, "{s}: wavefront and megakernel differ");
    }
}

#[test]
fn tile_z_test_against_an_independent_render() {
    // 16x16-pixel tiles; per tile, z = (mean difference) / (standard error estimated from the
    // per-pixel sample variances). Every tile must have |z| < 4.5: under the normal approximation
    // the false-failure rate is 16 x 6.8e-6 = 1.1e-4 per scene; the seeds are fixed, so the outcome
    // is reproducible.
    for s in scenes() {
        let s = s.to_str().unwrap();
        let a = film(s, Integrator::Wavefront, SEED_A, 32);
        let b = film(s, Integrator::Megakernel, SEED_B, 32);
        // One channel (green): its variance is estimated exactly, unlike a luminance that would
        // need the channels' covariances.
        let green = |p: &wavepath::film::FilmPixel| (p.mean()[1], p.variance_of_mean()[1]);
        let mut worst: f64 = 0.0;
        for ty in 0..4 {
            for tx in 0..4 {
                let (mut ma, mut va, mut mb, mut vb) = (0.0, 0.0, 0.0, 0.0);
                for y in 0..16 {
                    for x in 0..16 {
                        let i = (ty * 16 + y) * 64 + tx * 16 + x;
                        let (m, v) = green(&a.pixels[i]);
                        ma += m / 256.0;
                        va += v / 65536.0;
                        let (m, v) = green(&b.pixels[i]);
                        mb += m / 256.0;
                        vb += v / 65536.0;
                    }
                }
                let z = (ma - mb) / (va + vb).sqrt().max(1e-12);
                worst = worst.max(z.abs());
                assert!(z.abs() < 4.5, "{s}: tile ({tx}, {ty}) z = {z}");
            }
        }
        println!("{s}: worst tile |z| = {worst:.2}");
    }
}
