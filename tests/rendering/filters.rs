//! Pixel reconstruction filters seen in an image: a sharp edge between an emitter and black,
//! on the film line between two pixel columns, is blurred by exactly the filter. Pixel j
//! (centre j + 0.5) sees the emitter with the probability that its sample's offset lands beyond
//! the edge, 1 - CDF(edge - centre).

use std::path::Path;
use wavepath::sampling::filter::gaussian;
use wavepath::{parse_scene, render, Overrides, RenderOptions};

/// An emitting half-plane x > 0 at z = -10, seen from the origin; the image's middle film line
/// (x = 4 of 8 columns) is the edge. Returns each column's mean radiance.
fn edge_profile(filter: &str) -> Vec<f64> {
    let src = format!(
        r#"
[camera]
position = [0, 0, 0]
look_at = [0, 0, -10]
fov = 10
resolution = [8, 2]
{filter}

[render]
spp = 4096
max_depth = 0
seed = 3

[[shapes]]
type = "quad"
corner = [0, -100, -10]
edge1 = [100, 0, 0]
edge2 = [0, 200, 0]
emission = [1, 1, 1]
two_sided = true
"#
    );
    let s = parse_scene(&src, "edge.toml", Path::new("."), &Overrides::default()).unwrap();
    let f = render(&s, &RenderOptions::default()).film;
    (0..8)
        .map(|x| (f.pixels[x].mean()[1] + f.pixels[8 + x].mean()[1]) / 2.0)
        .collect()
}

/// P(offset > d) for a 1D filter `f` on [-r, r], by the midpoint rule.
fn beyond(f: impl Fn(f32) -> f32, r: f32, d: f32) -> f64 {
    let n = 100_000;
    let h = 2.0 * r / n as f32;
    let (mut all, mut past) = (0.0f64, 0.0f64);
    for i in 0..n {
        let x = -r + (i as f32 + 0.5) * h;
        let v = f(x) as f64;
        all += v;
        if x > d {
            past += v;
        }
    }
    past / all
}

#[test]
fn an_edge_is_blurred_by_exactly_the_filter() {
    // 8192 samples per column: standard error at most 0.0055; tolerance 0.025 (> 4.5 sigma,
    // false-failure rate < 1e-5 per column).
    let check = |name: &str, profile: Vec<f64>, expect: &dyn Fn(f32) -> f64| {
        for (j, v) in profile.iter().enumerate() {
            let want = expect(4.0 - (j as f32 + 0.5));
            assert!(
                (v - want).abs() < 0.025,
                "{name}: column {j}: {v} vs {want}"
            );
        }
        println!("{name}: {profile:?}");
    };
    check("box", edge_profile(""), &|d| {
        if d < 0.0 {
            1.0
        } else {
            0.0
        }
    });
    let tent = |r: f32| move |x: f32| (1.0 - x.abs() / r).max(0.0);
    check("tent", edge_profile("filter = \"tent\""), &|d| {
        beyond(tent(1.0), 1.0, d)
    });
    check(
        "tent 2",
        edge_profile("filter = \"tent\"\nfilter_radius = 2"),
        &|d| beyond(tent(2.0), 2.0, d),
    );
    check("gaussian", edge_profile("filter = \"gaussian\""), &|d| {
        beyond(|x| gaussian(x, 0.5), 2.0, d)
    });
    // The blur is real: next to the edge the tent leaves 1/8 and 7/8.
    let t = edge_profile("filter = \"tent\"");
    assert!(
        (t[3] - 0.125).abs() < 0.025 && (t[4] - 0.875).abs() < 0.025,
        "{t:?}"
    );
}
