//! Environment light: chi-square of the alias-table direction sampling against its pdf, the
//! irradiance a map delivers to a plane, and what importance sampling buys on a sun.

use crate::common;

use glam::{Vec2, Vec3A};
use std::path::Path;
use wavepath::sampling::chi2::{chi2_test_sphere, sidak_alpha};
use wavepath::sampling::rng::mix64;
use wavepath::scene::environment::{EnvMap, EnvSampling, Environment, SkyParams};
use wavepath::{parse_scene, render, Overrides, RenderOptions};

fn map_from(w: u32, h: u32, f: impl Fn(f32, f32) -> Vec3A) -> EnvMap {
    // f(theta, phi) at texel centres.
    let texels = (0..h)
        .flat_map(|r| (0..w).map(move |c| (r, c)))
        .map(|(r, c)| {
            f(
                std::f32::consts::PI * (r as f32 + 0.5) / h as f32,
                2.0 * std::f32::consts::PI * (c as f32 + 0.5) / w as f32,
            )
        })
        .collect();
    EnvMap::new(w, h, texels, 1.0, 25.0, "test map", &mut Vec::new()).unwrap()
}

fn sun_map() -> EnvMap {
    let p = SkyParams {
        zenith: Vec3A::new(0.1, 0.2, 0.6),
        horizon: Vec3A::new(0.6, 0.7, 0.9),
        ground: Vec3A::splat(0.1),
        sun_direction: Vec3A::new(0.3, 0.5, -0.8).normalize(),
        sun_radiance: Vec3A::splat(4e4),
        sun_angle_degrees: 3.0,
        width: 128,
    };
    EnvMap::sky(&p, 1.0, 0.0, "sun", &mut Vec::new()).unwrap()
}

#[test]
fn alias_sampling_passes_chi2_on_sun_smooth_and_pole_maps() {
    let smooth = map_from(64, 32, |t, p| {
        Vec3A::splat(1.0 + 0.8 * t.cos() + 0.5 * (2.0 * p).sin())
    });
    let mut pole_texels = vec![Vec3A::splat(0.01); 32 * 16];
    pole_texels[5] = Vec3A::splat(5e3); // row 0: touches +y
    let pole = EnvMap::new(32, 16, pole_texels, 1.0, 0.0, "pole", &mut Vec::new()).unwrap();
    let maps = [("sun", sun_map()), ("smooth", smooth), ("pole", pole)];
    for (name, m) in &maps {
        let env = Environment::Map(Box::new(m.clone()));
        let r = chi2_test_sphere(
            |u| {
                let h = mix64(((u.x.to_bits() as u64) << 32) | u.y.to_bits() as u64);
                let (a, b) = (
                    (h >> 40) as f32 / (1u64 << 24) as f32,
                    ((h >> 8) & 0xff_ffff) as f32 / (1u64 << 24) as f32,
                );
                env.sample(a, b, u, EnvSampling::Alias).map(|s| s.0)
            },
            |w| env.pdf(w, EnvSampling::Alias),
            1_000_000,
            101,
            11,
        );
        println!("{name}: {r:?}");
        assert!(
            r.p_value > sidak_alpha(0.01, maps.len() as u32),
            "{name}: {r:?}"
        );
        // The returned pdf is the pdf function's value, and the radiance the lookup's.
        for i in 0..1000u64 {
            let h = mix64(i);
            let u = Vec2::new(
                (h >> 40) as f32 / (1u64 << 24) as f32,
                ((h >> 8) & 0xff_ffff) as f32 / (1u64 << 24) as f32,
            );
            if let Some((w, l, pdf)) = env.sample(u.x, u.y, u, EnvSampling::Alias) {
                assert!(
                    (pdf - env.pdf(w, EnvSampling::Alias)).abs() <= 1e-3 * pdf,
                    "{name}: pdf {pdf}"
                );
                assert!(
                    (l - env.radiance(w)).abs().max_element() <= 1e-3 * l.max_element().max(1e-3)
                );
            }
        }
    }
}

use crate::common::plane_irradiance;

#[test]
fn irradiance_on_a_plane_matches_the_integrated_map() {
    // Write a map as EXR, light a white Lambertian plane with it, look straight down: the plane's
    // radiance is E / pi. Direct light only (max_depth 1). 1% tolerance; the render's standard
    // error is printed and is far below it.
    let dir = common::scratch_dir("env");
    let (w, h) = (64usize, 32usize);
    let texel = |r: usize, c: usize| {
        let (t, p) = (
            std::f32::consts::PI * (r as f32 + 0.5) / h as f32,
            2.0 * std::f32::consts::PI * (c as f32 + 0.5) / w as f32,
        );
        let blob = if (t - 0.7).abs() < 0.25 && (p - 2.0).abs() < 0.4 {
            40.0
        } else {
            0.0
        };
        [
            1.0 + t.cos().max(0.0) * 2.0 + blob,
            0.5 + blob,
            0.3 + p.sin().abs() + blob,
        ]
    };
    exr::prelude::write_rgb_file(dir.join("map.exr"), w, h, |x, y| {
        let t = texel(y, x);
        (t[0], t[1], t[2])
    })
    .unwrap();
    let src = r#"
[camera]
position = [0, 1, 0]
look_at = [0, 0, 0]
up = [0, 0, 1]
fov = 2
resolution = [8, 8]

[render]
spp = 4096
max_depth = 1

[environment]
type = "map"
file = "map.exr"

[materials.white]
type = "diffuse"
albedo = [1, 1, 1]

[[shapes]]
type = "quad"
corner = [-1000, 0, -1000]
edge1 = [0, 0, 2000]
edge2 = [2000, 0, 0]
material = "white"
"#;
    let scene = parse_scene(src, "irradiance.toml", &dir, &Overrides::default()).unwrap();
    let Some(Environment::Map(m)) = &scene.environment else {
        panic!("no map")
    };
    let expected = plane_irradiance(m) / std::f64::consts::PI;
    let film = render(&scene, &RenderOptions::default()).film;
    let (mean, se) = common::green_mean_se(&film);
    println!("plane radiance {mean} (se {se}) vs E/pi {expected}");
    assert!(se < 0.002 * expected);
    assert!(
        (mean - expected).abs() < 0.01 * expected,
        "{mean} vs {expected}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

fn rel_mse(a: &wavepath::film::Film, b: &wavepath::film::Film) -> f64 {
    let mut s = 0.0;
    for (x, y) in a.pixels.iter().zip(&b.pixels) {
        let (x, y) = (x.mean(), y.mean());
        for c in 0..3 {
            s += (x[c] - y[c]).powi(2) / (y[c] * y[c] + 1e-2);
        }
    }
    s / (3 * a.pixels.len()) as f64
}

#[test]
fn alias_sampling_beats_uniform_by_ten_times_on_the_sun_scene() {
    let run = |mode, spp, seed| {
        let o = Overrides {
            env_sampling: Some(mode),
            spp: Some(spp),
            width: Some(160),
            height: Some(90),
            seed: Some(seed),
            max_depth: Some(1),
            ..Default::default()
        };
        let scene = wavepath::load_scene(Path::new("scenes/sun-sky.toml"), &o).unwrap();
        render(&scene, &RenderOptions::default()).film
    };
    let reference = run(EnvSampling::Alias, 512, 7);
    let alias = rel_mse(&run(EnvSampling::Alias, 16, 1), &reference);
    let uniform = rel_mse(&run(EnvSampling::Uniform, 16, 1), &reference);
    println!("sun-sky 160x90, 16 spp, max_depth 1 (direct light): relMSE alias {alias:.5}, uniform {uniform:.5}, ratio {:.1}", uniform / alias);
    assert!(uniform > 10.0 * alias, "uniform {uniform} vs alias {alias}");
}

#[test]
fn hdr_and_exr_maps_load_with_scale_and_errors_name_the_file() {
    let dir = common::scratch_dir("maps");
    // A 4x2 Radiance HDR (RGBE keeps ~1% precision) and the same as EXR.
    let px: Vec<image::Rgb<f32>> = (0..8)
        .map(|i| image::Rgb([0.5 + i as f32, 2.0, 0.25]))
        .collect();
    let f = std::fs::File::create(dir.join("m.hdr")).unwrap();
    image::codecs::hdr::HdrEncoder::new(f)
        .encode(&px, 4, 2)
        .unwrap();
    exr::prelude::write_rgb_file(dir.join("m.exr"), 4, 2, |x, y| {
        let p = px[y * 4 + x];
        (p[0], p[1], p[2])
    })
    .unwrap();
    let mut warnings = Vec::new();
    for file in ["m.hdr", "m.exr"] {
        let m = EnvMap::load(&dir.join(file), 2.0, 0.0, "test", &mut warnings).unwrap();
        assert_eq!((m.width, m.height), (4, 2));
        for (t, p) in m.texels.iter().zip(&px) {
            assert!(
                (t.x - 2.0 * p[0]).abs() < 0.02 * 2.0 * p[0] && (t.y - 4.0).abs() < 0.04,
                "{file}: {t} vs {p:?}"
            );
        }
    }
    assert!(warnings.is_empty());
    let e = EnvMap::load(
        &dir.join("missing.hdr"),
        1.0,
        0.0,
        "scene.toml: [environment]",
        &mut warnings,
    )
    .unwrap_err();
    assert!(
        e.contains("missing.hdr") && e.contains("[environment]"),
        "{e}"
    );
    std::fs::write(dir.join("bad.exr"), b"not an exr").unwrap();
    let e = EnvMap::load(&dir.join("bad.exr"), 1.0, 0.0, "ctx", &mut warnings).unwrap_err();
    assert!(e.contains("bad.exr"), "{e}");
    exr::prelude::write_rgb_file(dir.join("black.exr"), 4, 2, |_, _| (0.0f32, 0.0f32, 0.0f32))
        .unwrap();
    let e = EnvMap::load(&dir.join("black.exr"), 1.0, 0.0, "ctx", &mut warnings).unwrap_err();
    assert!(e.contains("black"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
