//! The shipped Cornell box renders finite, and its mean radiance agrees across seeds within its
//! statistical error.

use std::path::Path;
use wavepath::{load_scene, render, Overrides, RenderOptions};

fn mean_and_se(seed: u64) -> ([f64; 3], [f64; 3], u64) {
    let o = Overrides {
        spp: Some(16),
        width: Some(64),
        height: Some(64),
        seed: Some(seed),
        ..Default::default()
    };
    let scene = load_scene(Path::new("scenes/cornell-box.toml"), &o).unwrap();
    assert!(scene.features.emitters && !scene.features.environment);
    let out = render(&scene, &RenderOptions::default());
    let n = out.film.pixels.len() as f64;
    let mut se = [0.0; 3];
    for p in &out.film.pixels {
        let v = p.variance_of_mean();
        for c in 0..3 {
            se[c] += v[c] / (n * n);
        }
    }
    (
        out.film.image_mean(),
        se.map(f64::sqrt),
        out.film.nonfinite(),
    )
}

#[test]
fn finite_and_stable_across_seeds() {
    // Tolerance: 5 combined standard errors (estimated from the per-pixel sample variance), a
    // false-failure rate below 1e-6 per channel and pair under the normal approximation.
    let runs: Vec<_> = (1..=3).map(mean_and_se).collect();
    for (mean, se, nonfinite) in &runs {
        assert_eq!(*nonfinite, 0);
        assert!(mean.iter().all(|m| m.is_finite() && *m > 0.0));
        assert!(
            se.iter().all(|s| *s < 0.05 * mean[0]),
            "noise {se:?} for mean {mean:?}"
        );
    }
    for a in 0..runs.len() {
        for b in a + 1..runs.len() {
            for c in 0..3 {
                let diff = (runs[a].0[c] - runs[b].0[c]).abs();
                let tol = 5.0 * (runs[a].1[c].powi(2) + runs[b].1[c].powi(2)).sqrt();
                assert!(diff < tol, "seeds {a} vs {b}, channel {c}: {diff} >= {tol}");
            }
        }
    }
    // Red wall left, green wall right (camera looks down +z; +x is to the left).
    let o = Overrides {
        spp: Some(8),
        width: Some(32),
        height: Some(32),
        ..Default::default()
    };
    let scene = load_scene(Path::new("scenes/cornell-box.toml"), &o).unwrap();
    let out = render(&scene, &RenderOptions::default());
    // The mean of a strip of 16 rows x 2 columns at each edge. Converged (2048 spp) the strips'
    // ratios are red / green 13.6 on the left and green / red 2.04 on the right (the green wall
    // reflects much of the red wall's light), so the right one is tested at 1.5 (one pixel at
    // 8 spp against a factor of 2, as before, failed or passed with the seed); a mirrored image
    // gives green / red 0.07.
    let strip = |x0: usize| {
        let mut m = [0.0f64; 3];
        for y in 8..24 {
            for x in x0..x0 + 2 {
                let p = out.film.pixels[y * 32 + x].mean();
                for c in 0..3 {
                    m[c] += p[c] / 32.0;
                }
            }
        }
        m
    };
    let (left, right) = (strip(0), strip(30));
    assert!(
        left[0] > 2.0 * left[1] && right[1] > 1.5 * right[0],
        "left {left:?} right {right:?}"
    );
}
