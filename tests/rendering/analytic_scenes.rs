//! Scenes with a known answer: the closed emitting sphere (Le (1 - a^(D+1)) / (1 - a)) and the white
//! furnace (a diffuse convex object under a uniform background shows albedo x background).

use std::path::Path;
use wavepath::{parse_scene, render, Overrides, RenderOptions};

fn closed_sphere(max_depth: i64) -> String {
    crate::common::closed_sphere_scene(max_depth, 64, 3, 11)
}

fn mean_of(src: &str) -> ([f64; 3], f64) {
    let scene = parse_scene(src, "analytic.toml", Path::new("."), &Overrides::default()).unwrap();
    let out = render(&scene, &RenderOptions::default());
    assert_eq!(out.film.nonfinite(), 0);
    let mean = out.film.image_mean();
    // Standard error of the image mean from the per-pixel sample variances.
    let n_px = out.film.pixels.len() as f64;
    let var: f64 = out
        .film
        .pixels
        .iter()
        .map(|p| p.variance_of_mean()[1])
        .sum::<f64>()
        / (n_px * n_px);
    (mean, var.sqrt())
}

#[test]
fn closed_emitting_sphere_matches_the_truncated_series() {
    // 65536 samples per case; the measured standard error is printed and must itself be well
    // below the 1% tolerance, so the tolerance is >= 5 sigma (false-failure rate < 1e-6 per case).
    for (d, expect) in [(0, 1.0), (1, 1.5), (2, 1.75), (5, 1.968_75), (-1, 2.0)] {
        let (mean, se) = mean_of(&closed_sphere(d));
        println!("max_depth {d}: mean {mean:?}, standard error {se:.2e}, expected {expect}");
        assert!(se < 0.002 * expect, "too noisy to test: se {se}");
        for c in mean {
            assert!(
                (c - expect).abs() < 0.01 * expect,
                "max_depth {d}: {c} vs {expect}"
            );
        }
    }
}

#[test]
fn white_furnace_sphere_shows_its_albedo() {
    let src =
        &crate::common::furnace_scene("type = \"diffuse\"\nalbedo = [0.8, 0.8, 0.8]", 24, 64, -1);
    let scene = parse_scene(src, "furnace.toml", Path::new("."), &Overrides::default()).unwrap();
    let out = render(&scene, &RenderOptions::default());
    // A 10-degree view of a unit sphere at distance 4 is filled by the sphere, and a convex
    // Lambertian object under a uniform environment L shows a L. The environment is sampled by
    // NEE (uniform sphere directions, half of them blocked by the sphere itself) and by the BSDF,
    // combined by MIS, so pixels are noisy: the image mean must be within 1%, each pixel within
    // 6 of its own standard errors (false-failure rate < 576 x 2e-9).
    let mut sum = 0.0;
    for p in &out.film.pixels {
        let (m, v) = (p.mean(), p.variance_of_mean());
        for c in 0..3 {
            assert!(
                (m[c] - 0.8).abs() < 6.0 * v[c].sqrt() + 1e-6,
                "pixel {m:?} var {v:?}"
            );
            sum += m[c];
        }
    }
    let mean = sum / (3 * out.film.pixels.len()) as f64;
    assert!((mean - 0.8).abs() < 0.008, "mean {mean}");
}
