//! Extreme dynamic range: a radiance-1e6 emitter of area 1e-6 beside a radiance-1e-6 one, and a
//! sun of radiance 1e5. All output is finite, and the light reaching a white diffuse plane matches
//! the analytic irradiance.

use crate::common;

use std::path::Path;
use wavepath::scene::Environment;
use wavepath::{parse_scene, render, Overrides, RenderOptions};

fn plane_radiance(src: &str) -> (f64, f64, u64) {
    let scene = parse_scene(src, "range.toml", Path::new("."), &Overrides::default()).unwrap();
    let film = render(&scene, &RenderOptions::default()).film;
    let (mean, se) = common::green_mean_se(&film);
    assert!(film
        .pixels
        .iter()
        .all(|p| p.mean().iter().all(|c| c.is_finite())));
    (mean, se, film.nonfinite())
}

const PLANE: &str = r#"
[materials.white]
type = "diffuse"
albedo = [1, 1, 1]

[[shapes]]
type = "quad"
corner = [-50, 0, -50]
edge1 = [0, 0, 100]
edge2 = [100, 0, 0]
material = "white"
"#;

#[test]
fn tiny_bright_light_next_to_a_dim_one() {
    // A 1e-3 x 1e-3 light of radiance 1e6 at height 1, facing down: irradiance at the origin
    // E = L A / d^2 = 1 (the square subtends so little that cos^4 falloff is < 1e-6 across it),
    // so the plane shows E / pi; a 2-degree view keeps the patch within 0.1% of that. The dim
    // light (radiance 1e-6, area 1) adds ~1e-6 and takes ~1e-6 of the light picks.
    let src = format!(
        r#"
[camera]
position = [0.6, 1.2, -0.8]
look_at = [0, 0, 0]
fov = 2
resolution = [16, 16]

[render]
spp = 256
max_depth = 1

[[shapes]]
type = "quad"
corner = [-0.0005, 1, -0.0005]
edge1 = [0.001, 0, 0]
edge2 = [0, 0, 0.001]
emission = [1e6, 1e6, 1e6]

[[shapes]]
type = "quad"
corner = [2, 1, 2]
edge1 = [1, 0, 0]
edge2 = [0, 0, 1]
emission = [1e-6, 1e-6, 1e-6]
{PLANE}"#
    );
    let (mean, se, nonfinite) = plane_radiance(&src);
    let expect = 1.0 / std::f64::consts::PI;
    println!("tiny light: plane radiance {mean} (se {se:.1e}) vs {expect}");
    assert_eq!(nonfinite, 0);
    assert!((mean - expect).abs() < 0.01 * expect, "{mean} vs {expect}");
}

#[test]
fn sun_of_radiance_1e5() {
    // Sun of radiance 1e5 and 2 degrees across at 60 degrees elevation, black sky: the plane's
    // irradiance is the map's integral of L cos(theta) over the upper hemisphere (computed here
    // from the rasterised texels, exactly as the map is sampled).
    let src = format!(
        r#"
[camera]
position = [0.6, 1.2, -0.8]
look_at = [0, 0, 0]
fov = 2
resolution = [16, 16]

[render]
spp = 64
max_depth = 1

[environment]
type = "sky"
sun_direction = [0.5, 0.866, 0.0]
sun_radiance = [1e5, 1e5, 1e5]
sun_angle_degrees = 2
zenith = [0, 0, 0]
horizon = [0, 0, 0]
ground = [0, 0, 0]
width = 1024
{PLANE}"#
    );
    let scene = parse_scene(&src, "sun.toml", Path::new("."), &Overrides::default()).unwrap();
    let Some(Environment::Map(m)) = &scene.environment else {
        panic!()
    };
    let e = common::plane_irradiance(m);
    let expect = e / std::f64::consts::PI;
    let (mean, se, nonfinite) = plane_radiance(&src);
    println!("sun 1e5: plane radiance {mean} (se {se:.1e}) vs {expect}");
    assert_eq!(nonfinite, 0);
    assert!((mean - expect).abs() < 0.01 * expect, "{mean} vs {expect}");
    // And the analytic value for a 2-degree disk at 60 degrees: L x solid angle x cos / pi.
    let disk = 1e5
        * 2.0
        * std::f64::consts::PI
        * (1.0 - (1f64.to_radians()).cos())
        * 60f64.to_radians().sin()
        / std::f64::consts::PI;
    assert!(
        (expect - disk).abs() < 0.02 * disk,
        "rasterised sun {expect} vs analytic {disk}"
    );
}
