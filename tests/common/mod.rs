//! Helpers shared by the integration tests.
#![allow(dead_code)]

use wavepath::film::Film;
use wavepath::scene::environment::EnvMap;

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
