//! Deep paths: a closed white mirror box and a glass slab at max_depth 10^4. Nothing is absorbed,
//! so only Russian roulette (survival capped at 0.95 from depth 32) ends paths: throughput stays
//! finite, every path ends, and the number of bounces stays bounded (counted, not timed).

use std::path::Path;
use wavepath::{parse_scene, render, Overrides, RenderOptions};

fn check(src: &str, dir: &Path, what: &str) {
    let scene = parse_scene(src, what, dir, &Overrides::default()).unwrap();
    let out = render(&scene, &RenderOptions::default());
    assert_eq!(out.film.nonfinite(), 0, "{what}");
    let s = &out.stats;
    let deepest = s.paths_per_bounce.len();
    let vertices: u64 = s.paths_per_bounce.iter().sum();
    let mean_depth = vertices as f64 / s.camera_rays as f64;
    println!("{what}: deepest bounce {deepest}, mean vertices per path {mean_depth:.1}, roulette kills {}", s.roulette_kills);
    // Expected mean: 32 + 1/0.05 = 52 vertices when nothing escapes; the deepest of ~10^4 paths
    // at a 5% kill rate per bounce past 32 is ~32 + ln(10^4)/0.05 = 216; we allow 1000.
    assert!(deepest < 1000, "{what}: {deepest} bounces");
    assert!(mean_depth < 60.0, "{what}: mean depth {mean_depth}");
    assert!(out
        .film
        .pixels
        .iter()
        .all(|p| p.mean().iter().all(|c| c.is_finite() && *c >= 0.0)));
}

#[test]
fn closed_mirror_box_ends_every_path() {
    let mut src = String::from(
        r#"
[camera]
position = [0, 0, -0.5]
look_at = [0, 0, 1]
fov = 60
resolution = [24, 24]

[render]
spp = 16
max_depth = 10000
rr_start_depth = 5

[materials.mirror]
type = "mirror"

[[shapes]]
type = "sphere"
center = [0.3, 0.3, 0.3]
radius = 0.05
emission = [1, 1, 1]
"#,
    );
    // Six mirror walls of the cube [-1, 1]^3, every one facing inward.
    for (corner, e1, e2) in [
        ([-1, -1, -1], [2, 0, 0], [0, 2, 0]),
        ([-1, -1, 1], [0, 2, 0], [2, 0, 0]),
        ([-1, -1, -1], [0, 2, 0], [0, 0, 2]),
        ([1, -1, -1], [0, 0, 2], [0, 2, 0]),
        ([-1, -1, -1], [0, 0, 2], [2, 0, 0]),
        ([-1, 1, -1], [2, 0, 0], [0, 0, 2]),
    ] {
        src += &format!("\n[[shapes]]\ntype = \"quad\"\ncorner = {corner:?}\nedge1 = {e1:?}\nedge2 = {e2:?}\nmaterial = \"mirror\"\n");
    }
    check(&src, Path::new("."), "mirror-box.toml");
}

#[test]
fn glass_slab_ends_every_path() {
    let src = r#"
[camera]
position = [0, 0, -3]
look_at = [0, 0, 0]
fov = 30
resolution = [24, 24]

[render]
spp = 16
max_depth = 10000
rr_start_depth = 5

[background]
radiance = [1, 1, 1]

[materials.glass]
type = "dielectric"
ior = 1.5

[[shapes]]
type = "obj"
file = "assignment/cube.obj"
material = "glass"
transform = { scale = [2, 2, 0.2], rotate_axis = [1, 1, 0], rotate_degrees = 30 }
"#;
    check(src, Path::new("scenes"), "glass-slab.toml");
}
