//! Lights through the `Light` interface: sample/pdf/eval consistency for area lights and the
//! environment, the analytic irradiance of point, spot and directional lights, and an XML scene
//! with all three rendered against Mitsuba 3's image of it.

use glam::Vec3A;
use std::path::Path;
use wavepath::lights::{Arrival, Light, Receiver};
use wavepath::scene::EnvSampling;
use wavepath::{parse_scene, render, Overrides, RenderOptions, Scene};

fn scene(src: &str) -> Scene {
    parse_scene(
        src,
        "lights.toml",
        Path::new("tests/xml"),
        &Overrides::default(),
    )
    .unwrap()
}

/// A grey (albedo 0.5) floor at y = 0 seen straight down from (0, 2, 0) through a 1 degree field
/// of view, lit only by `light` (a `[[lights]]` table), direct light only.
fn floor_under(light: &str) -> String {
    floor_scene(1.0, light)
}

/// `floor_under` with every length multiplied by `scale`.
fn floor_scene(scale: f64, light: &str) -> String {
    format!(
        r#"
[camera]
position = [0, {h}, 0]
look_at = [0, 0, 0]
up = [0, 0, -1]
fov = 1
resolution = [8, 8]

[render]
spp = 4
max_depth = 1

[materials.grey]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]

[[shapes]]
type = "quad"
corner = [{m}, 0, {m}]
edge1 = [0, 0, {e}]
edge2 = [{e}, 0, 0]
material = "grey"

[[lights]]
{light}
"#,
        h = 2.0 * scale,
        m = -50.0 * scale,
        e = 100.0 * scale
    )
}

fn mean_green(src: &str) -> f64 {
    let out = render(&scene(src), &RenderOptions::default());
    assert_eq!(out.film.nonfinite(), 0);
    out.film.image_mean()[1]
}

#[test]
fn delta_lights_give_the_analytic_irradiance() {
    // Radiance of a Lambertian floor = albedo / pi x irradiance. Direct light from a delta light
    // has no noise; within the 1 degree view, cos^3 varies by < 3e-4.
    let lambert = 0.5 / std::f64::consts::PI;
    let point = mean_green(&floor_under(
        "type = \"point\"\nposition = [0, 2, 0]\nintensity = [3, 3, 3]",
    ));
    let expect = lambert * 3.0 / 4.0;
    assert!(
        (point / expect - 1.0).abs() < 1e-3,
        "point: {point} vs {expect}"
    );

    // A spot at the eye, its axis `alpha` degrees off the view direction: full intensity inside
    // the 15 degree beam, half way (linear in angle) at 20 degrees, nothing past the 25 degree
    // cutoff.
    for (alpha, falloff) in [(10.0f64, 1.0), (20.0, 0.5), (22.5, 0.25), (30.0, 0.0)] {
        let x = 2.0 * alpha.to_radians().tan();
        let l = mean_green(&floor_under(&format!(
            "type = \"spot\"\nposition = [0, 2, 0]\nlook_at = [{x}, 0, 0]\nintensity = [3, 3, 3]\n\
             cutoff_angle = 25\nbeam_width = 15"
        )));
        let expect = lambert * 3.0 / 4.0 * falloff;
        assert!(
            (l - expect).abs() < 2e-3 * lambert * 3.0 / 4.0,
            "spot at {alpha} degrees: {l} vs {expect}"
        );
    }

    // Through the interface: a delta light's sample carries the pick probability as its pdf and
    // is marked delta; no BSDF-sampled ray can find it (eval and pdf_li are zero).
    let sc = scene(&floor_under(
        "type = \"point\"\nposition = [0, 2, 0]\nintensity = [3, 3, 3]",
    ));
    let light = sc.light(0);
    assert!(light.is_delta() && sc.lights.len() == 1);
    let at = Receiver {
        p: Vec3A::ZERO,
        p_error: Vec3A::ZERO,
        n: Vec3A::Y,
    };
    let ls = light
        .sample_li(
            &at,
            0.25,
            glam::Vec2::splat(0.5),
            || [0.5; 2],
            EnvSampling::Alias,
        )
        .unwrap();
    assert!(ls.delta && ls.pdf == 0.25 && ls.tmax < 1.0);
    let wavepath::lights::DeltaLight::Point(point) = sc.lights.delta[0] else {
        panic!("expected a point light, got {:?}", sc.lights.delta[0]);
    };
    assert!((ls.wi - (point.position - at.p).normalize()).length() < 1e-6);
    let arrival = Arrival {
        dir: ls.wi,
        t: 1.0,
        n_geom: -ls.wi,
    };
    assert_eq!(light.eval(&arrival), Vec3A::ZERO);
    assert_eq!(light.pdf_li(&arrival, 0.25, EnvSampling::Alias), 0.0);

    // A directional light 60 degrees from the normal delivers E cos 60.
    let dir = mean_green(&floor_under(
        "type = \"directional\"\ndirection = [0.8660254, -0.5, 0]\nirradiance = [2, 2, 2]",
    ));
    let expect = lambert * 2.0 * 0.5;
    assert!(
        (dir / expect - 1.0).abs() < 1e-3,
        "directional: {dir} vs {expect}"
    );
}

#[test]
fn the_irradiance_of_a_point_light_does_not_depend_on_the_scene_scale() {
    // The loader normalises coordinates (and scales intensities by scale^2): the same floor and
    // light in kilometres and in millimetres render the same.
    let at = |s: f64| {
        mean_green(&floor_scene(
            s,
            &format!(
                "type = \"point\"\nposition = [0, {h}, 0]\nintensity = [{i}, {i}, {i}]",
                h = 2.0 * s,
                i = 3.0 * s * s
            ),
        ))
    };
    let (km, mm) = (at(1e3), at(1e-3));
    assert!((km / mm - 1.0).abs() < 1e-4, "{km} vs {mm}");
}

#[test]
fn sampled_densities_match_the_density_of_the_direction_found() {
    // An emitting triangle and a sphere under an environment map: for receivers on the floor,
    // every light's `sample_li` pdf equals `pdf_li` of the ray that direction finds, and its
    // radiance equals `eval` there.
    let s = scene(
        r#"
[camera]
position = [0, 1, 4]
look_at = [0, 0, 0]
fov = 40
resolution = [8, 8]
[environment]
type = "map"
file = "sky.hdr"
[materials.grey]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]
[[shapes]]
type = "quad"
corner = [-2, 0, -2]
edge1 = [0, 0, 4]
edge2 = [4, 0, 0]
material = "grey"
[[shapes]]
type = "sphere"
center = [1, 1.5, 0]
radius = 0.3
emission = [4, 4, 4]
[[shapes]]
type = "quad"
corner = [-1, 1.2, -0.5]
edge1 = [0.6, 0.3, 0]
edge2 = [0, 0.1, 0.6]
emission = [2, 3, 4]
two_sided = true
"#,
    );
    assert_eq!(
        s.lights.len(),
        4,
        "a sphere, two triangles and the environment"
    );
    let mut checked = [0usize; 4];
    let mut grazing = 0;
    let mut rng = crate::common::Rng(7);
    let mut rand = || rng.f();
    for _ in 0..4000 {
        let p = Vec3A::new(rand() * 3.0 - 1.5, 0.0, rand() * 3.0 - 1.5) * s.world_scale as f32
            - (s.world_center.as_vec3a() * s.world_scale as f32);
        let at = Receiver {
            p,
            p_error: Vec3A::splat(1e-6),
            n: Vec3A::Y,
        };
        let i = ((rand() * 4.0) as usize).min(3);
        let pick = s.lights.pick_pmf(i);
        let light = s.light(i);
        let (u, more) = (glam::Vec2::new(rand(), rand()), [rand(), rand()]);
        let Some(ls) = light.sample_li(&at, pick, u, || more, EnvSampling::Alias) else {
            continue;
        };
        assert!(!ls.delta && ls.pdf > 0.0);
        // Points facing away contribute nothing (and may lie on a sphere's silhouette, where
        // the ray toward them grazes past).
        if ls.radiance == Vec3A::ZERO {
            continue;
        }
        // What a ray from the receiver along wi finds: the light's surface, or nothing.
        let hit = s.accel.closest(ls.origin, ls.wi, f32::INFINITY);
        let arrival = match hit {
            Some(h) => {
                let sp = s.surface(&h, ls.origin, ls.wi);
                // At grazing angles the density (1 / cos) is ill-conditioned in the point.
                if sp.n_geom.dot(ls.wi).abs() < 0.2 {
                    continue;
                }
                // The sampled point is hidden (behind another emitter, or on the far side of
                // the sphere): its shadow ray is occluded, and the direction's density is that
                // of the point the ray does find.
                if s.prim_emitter[h.prim as usize] as usize != i
                    || (h.t / ls.dir.length() - 1.0).abs() > 1e-3
                {
                    continue;
                }
                Arrival {
                    dir: ls.wi,
                    t: (sp.p - at.p).length(),
                    n_geom: sp.n_geom,
                }
            }
            // A ray toward a point on a sphere's silhouette can graze past it in floating point.
            None if Some(i) != s.lights.environment_index() => {
                grazing += 1;
                continue;
            }
            None => Arrival {
                dir: ls.wi,
                t: f32::INFINITY,
                n_geom: Vec3A::ZERO,
            },
        };
        let pdf = light.pdf_li(&arrival, pick, EnvSampling::Alias);
        assert!(
            (pdf / ls.pdf - 1.0).abs() < 2e-3,
            "light {i}: sampled pdf {} vs pdf_li {pdf} ({arrival:?}, {ls:?})",
            ls.pdf
        );
        let (le, pdf2) = light.eval_and_pdf(&arrival, pick, EnvSampling::Alias);
        assert_eq!(pdf2.to_bits(), pdf.to_bits());
        assert!(
            (le - ls.radiance).abs().max_element() <= 1e-4 * ls.radiance.max_element(),
            "light {i}: {le:?} vs {:?}",
            ls.radiance
        );
        checked[i] += 1;
    }
    assert!(checked.iter().all(|&n| n > 100), "{checked:?}");
    assert!(
        grazing * 100 < checked.iter().sum::<usize>(),
        "{grazing} misses"
    );
}

#[test]
fn point_spot_and_directional_lights_match_mitsuba() {
    // tests/xml/delta-lights-mitsuba.exr: Mitsuba 3.9.1 (scalar_rgb), 65,536 spp, by
    // `profiling/mitsuba_reference.py tests/xml/delta-lights.xml tests/xml/delta-lights-mitsuba.exr
    // --spp 65536`. Against it, 4096 spp of wavepath measured (seeds 1, 2, 5): relMSE
    // 1.6e-4..1.9e-4, whole-image mean ratios within 0.1%, 8x8-block differences 0.0013..0.0017
    // on average and 0.008..0.017 at most. A spot 10% too bright measured 0.0035 and 0.048, a
    // beam 3 degrees wider fails harder: the block bounds below catch both, with margins of 1.5x
    // and 1.8x over the correct renders. Fixed seed, so the outcome is deterministic.
    let (e, b) = crate::common::against_mitsuba(
        "tests/xml/delta-lights.xml",
        "tests/xml/delta-lights-mitsuba.exr",
        4096,
        5,
    );
    assert!(e.rel_mse < 3e-4, "relMSE {}", e.rel_mse);
    for r in b.mean_ratio {
        assert!((r - 1.0).abs() < 0.005, "mean ratio {r}");
    }
    assert!(
        b.mean_relative < 0.0026,
        "mean block difference {}",
        b.mean_relative
    );
    assert!(b.max_relative < 0.03, "block difference {}", b.max_relative);
}
