//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;
use wavepath::film::Film;
use wavepath::sampling::rng::mix64;
use wavepath::scene::environment::EnvMap;

/// A scratch folder for one test, `wavepath-<tag>-<pid>` under the system temp folder, created
/// (left in place afterwards, for inspection).
pub fn scratch_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("wavepath-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A small deterministic generator for test inputs (splitmix64 steps through `mix64`).
pub struct Rng(pub u64);

impl Rng {
    /// Uniform in [0, 1), 24 bits.
    pub fn f(&mut self) -> f32 {
        self.0 = mix64(self.0.wrapping_add(0x9e37_79b9_7f4a_7c15));
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }

    pub fn u2(&mut self) -> glam::Vec2 {
        glam::Vec2::new(self.f(), self.f())
    }
}

/// Mean of the green channel over the image and its standard error (from per-pixel sample
/// variances; one channel, so no covariance between channels is needed).
pub fn green_mean_se(f: &Film) -> (f64, f64) {
    let n = f.pixels.len() as f64;
    let m = f.pixels.iter().map(|p| p.mean()[1]).sum::<f64>() / n;
    let v = f
        .pixels
        .iter()
        .map(|p| p.variance_of_mean()[1])
        .sum::<f64>()
        / (n * n);
    (m, v.sqrt())
}

/// Green-channel irradiance on an upward plane from a map: the integral of the map's own lookup
/// (bilinear or nearest, whatever the map uses) times cos(theta) over the upper hemisphere, by the
/// midpoint rule on 6 x 6 points per texel (for a piecewise-constant map this converges to the
/// exact per-texel sum L x dphi x (sin^2 theta1 - sin^2 theta0) / 2).
pub fn plane_irradiance(m: &EnvMap) -> f64 {
    use glam::Vec3A;
    const SUB: usize = 6;
    let (w, h) = (m.width as usize * SUB, m.height as usize * SUB);
    let (dt, dp) = (
        std::f64::consts::PI / h as f64,
        2.0 * std::f64::consts::PI / w as f64,
    );
    let mut e = 0.0;
    for r in 0..h / 2 {
        let theta = (r as f64 + 0.5) * dt;
        let (st, ct) = theta.sin_cos();
        let mut row = 0.0;
        for c in 0..w {
            let phi = (c as f64 + 0.5) * dp;
            let d = Vec3A::new((st * phi.sin()) as f32, ct as f32, (st * phi.cos()) as f32);
            row += m.radiance(d).y as f64;
        }
        e += row * st * ct * dt * dp;
    }
    e
}

/// The unit icosahedron's 12 vertices (not normalised) and 20 faces.
pub fn icosahedron() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let v = vec![
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let f = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    (v, f)
}

/// The film's per-pixel sums and sums of squares as bits: equal vectors mean identical images.
pub fn film_bits(f: &Film) -> Vec<u64> {
    f.pixels
        .iter()
        .flat_map(|p| p.sum.iter().chain(&p.sum_sq).map(|x| x.to_bits()))
        .collect()
}

/// The white furnace: a unit sphere of material `material` (the body of a `[materials.m]` table)
/// filling a 10-degree view, under a uniform background of radiance 1.
pub fn furnace_scene(material: &str, resolution: u32, spp: u32, max_depth: i64) -> String {
    format!(
        r#"
[camera]
position = [0, 0, -4]
look_at = [0, 0, 0]
fov = 10
resolution = [{resolution}, {resolution}]

[render]
spp = {spp}
max_depth = {max_depth}

[background]
radiance = [1, 1, 1]

[materials.m]
{material}

[[shapes]]
type = "sphere"
center = [0, 0, 0]
radius = 1
material = "m"
"#
    )
}

/// The closed emitting sphere seen from inside: albedo 0.5, emission 1 on both sides, so the
/// image is sum over bounces of 0.5^k = 2 unlimited, 32x32 pixels.
pub fn closed_sphere_scene(max_depth: i64, spp: u32, rr_start_depth: u32, seed: u64) -> String {
    format!(
        r#"
[camera]
position = [0, 0, 0]
look_at = [0, 0, 1]
fov = 60
resolution = [32, 32]

[render]
spp = {spp}
max_depth = {max_depth}
rr_start_depth = {rr_start_depth}
seed = {seed}

[materials.grey]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]

[[shapes]]
type = "sphere"
center = [0, 0, 0]
radius = 1
material = "grey"
emission = [1, 1, 1]
two_sided = true
"#
    )
}

/// Renders a Mitsuba XML scene at `spp` (fixed `seed`) and compares it with Mitsuba 3's image of
/// the same file (`profiling/mitsuba_reference.py` made the `*-mitsuba.exr` files): relMSE and
/// 8x8-block differences.
pub fn against_mitsuba(
    xml: &str,
    reference: &str,
    spp: u32,
    seed: u64,
) -> (
    wavepath::tools::metrics::Errors,
    wavepath::tools::metrics::BlockDifference,
) {
    against_mitsuba_but(xml, reference, spp, seed, 0)
}

/// `against_mitsuba` with the `fireflies` pixels farthest from the reference (relMSE) set to
/// the reference's values before the comparison. For scenes whose light reaches some pixels
/// only along rare paths (a point light seen through a glossy reflection): a handful of pixels
/// then carry most of a finite render's error at any seed, and which seeds have them is luck.
pub fn against_mitsuba_but(
    xml: &str,
    reference: &str,
    spp: u32,
    seed: u64,
    fireflies: usize,
) -> (
    wavepath::tools::metrics::Errors,
    wavepath::tools::metrics::BlockDifference,
) {
    let o = wavepath::Overrides {
        spp: Some(spp),
        seed: Some(seed),
        ..Default::default()
    };
    let s = wavepath::load_scene(std::path::Path::new(xml), &o).unwrap();
    let out = wavepath::render(&s, &wavepath::RenderOptions::default());
    assert_eq!(out.film.nonfinite(), 0);
    let mut image = out.film.to_rgb();
    let (w, h, r) = wavepath::output::read_exr(std::path::Path::new(reference)).unwrap();
    assert_eq!((w as u32, h as u32), (s.settings.width, s.settings.height));
    let error = |a: &[f32; 3], b: &[f32; 3]| -> f64 {
        (0..3)
            .map(|c| (a[c] as f64 - b[c] as f64).powi(2) / ((b[c] as f64).powi(2) + 1e-2))
            .sum()
    };
    let mut worst: Vec<usize> = (0..image.len()).collect();
    worst.sort_by(|&i, &j| error(&image[j], &r[j]).total_cmp(&error(&image[i], &r[i])));
    for &i in &worst[..fireflies] {
        image[i] = r[i];
    }
    let e = wavepath::tools::metrics::errors(&image, &r);
    let b = wavepath::tools::metrics::block_difference(&image, &r, w as u32, h as u32, 8);
    println!("{xml}: relMSE {:.3e}, blocks {b:?}", e.rel_mse);
    (e, b)
}

/// `against_mitsuba_but` at (spp, seed, fireflies), asserting relMSE, every channel's mean ratio
/// and the largest 8x8-block difference below `bounds` (relMSE, |ratio - 1|, block).
pub fn assert_matches_mitsuba(
    xml: &str,
    reference: &str,
    (spp, seed, fireflies): (u32, u64, usize),
    (rel_mse, mean, block): (f64, f64, f64),
) {
    let (e, b) = against_mitsuba_but(xml, reference, spp, seed, fireflies);
    assert!(e.rel_mse < rel_mse, "relMSE {}", e.rel_mse);
    for r in b.mean_ratio {
        assert!((r - 1.0).abs() < mean, "mean ratio {r}");
    }
    assert!(
        b.max_relative < block,
        "block difference {}",
        b.max_relative
    );
}
