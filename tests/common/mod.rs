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

/// Green-channel irradiance on an upward plane from a piecewise-constant map: per texel, L x the
/// exact integral of cos(theta) over it, dphi x (sin^2 theta1 - sin^2 theta0) / 2, for rows above
/// the horizon (the map must not be rotated).
pub fn plane_irradiance(m: &EnvMap) -> f64 {
    let (w, h) = (m.width as usize, m.height as usize);
    let mut e = 0.0;
    for r in 0..h / 2 {
        let (t0, t1) = (
            std::f64::consts::PI * r as f64 / h as f64,
            std::f64::consts::PI * (r + 1) as f64 / h as f64,
        );
        let band =
            (t1.sin().powi(2) - t0.sin().powi(2)) * 0.5 * 2.0 * std::f64::consts::PI / w as f64;
        e += (0..w).map(|c| m.texels[r * w + c].y as f64).sum::<f64>() * band;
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
