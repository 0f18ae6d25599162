//! Chi-square goodness-of-fit harness for sampling routines (the procedure of Mitsuba's `chi2.py`):
//! draw 10^6 samples, histogram them on an odd-resolution grid, integrate the claimed density over
//! each cell, pool cells expecting fewer than 5 samples, and report the p-value. A sample landing in a
//! cell of zero expected mass fails the test outright. Used by unit tests; reads only its arguments.

use super::rng::{bounce_stream, mix64, path_key_for, samples, Dim, SamplerKind};
use glam::{Vec2, Vec3A};
use std::f64::consts::PI;

#[derive(Debug, Clone)]
pub struct Chi2Result {
    pub p_value: f64,
    pub statistic: f64,
    pub dof: usize,
    /// Samples that fell into cells whose expected count is zero.
    pub zero_mass_hits: u64,
    /// Samples the routine declined to produce (returned `None`).
    pub failed: u64,
}

/// Per-test significance that keeps the family-wise false-failure rate at `alpha` over `tests` tests.
pub fn sidak_alpha(alpha: f64, tests: u32) -> f64 {
    1.0 - (1.0 - alpha).powf(1.0 / tests as f64)
}

/// The uniform pairs a test feeds to the sampler under test.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Points {
    /// Independent hashes of (seed, i).
    Independent(u64),
    /// The renderer's padded (0,2)-sequence: pair i is the BSDF-direction pair of sample i of
    /// pixel `seed` (bounce 0), as the renderer draws it; every 2^16 samples a new epoch.
    Padded(u64),
}

impl Points {
    fn pair(self, i: u64) -> Vec2 {
        match self {
            Points::Independent(seed) => {
                let h = mix64(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ i);
                let a = (h >> 40) as f32 / (1u64 << 24) as f32;
                let b = ((h >> 8) & 0xff_ffff) as f32 / (1u64 << 24) as f32;
                Vec2::new(a, b)
            }
            Points::Padded(pixel) => {
                let key = path_key_for(SamplerKind::PaddedSobol, 0x5eed, pixel as u32, i as u32);
                let [a, b] = samples::<2>(key, bounce_stream(0), Dim::BSDF_U);
                Vec2::new(a, b)
            }
        }
    }
}

/// The general test on the unit square: `sample` maps uniform numbers to a point of [0,1]^2 (or
/// fails), `cell_mass(x0, x1, y0, y1)` is the claimed probability of the cell.
pub fn chi2_test(
    sample: impl Fn(Vec2) -> Option<Vec2>,
    cell_mass: impl Fn(f64, f64, f64, f64) -> f64,
    n: u64,
    res: usize,
    seed: u64,
) -> Chi2Result {
    chi2_test_with(Points::Independent(seed), sample, cell_mass, n, res)
}

/// `chi2_test` fed by `points`. Low-discrepancy points make the statistic smaller than the
/// multinomial law assumes when the density is right (p-values near 1), and no less large when it
/// is wrong.
pub fn chi2_test_with(
    points: Points,
    sample: impl Fn(Vec2) -> Option<Vec2>,
    cell_mass: impl Fn(f64, f64, f64, f64) -> f64,
    n: u64,
    res: usize,
) -> Chi2Result {
    let mut observed = vec![0u64; res * res];
    let mut failed = 0;
    for i in 0..n {
        match sample(points.pair(i)) {
            Some(p) if p.is_finite() => {
                let x = ((p.x.clamp(0.0, 1.0) * res as f32) as usize).min(res - 1);
                let y = ((p.y.clamp(0.0, 1.0) * res as f32) as usize).min(res - 1);
                observed[y * res + x] += 1;
            }
            _ => failed += 1,
        }
    }
    let step = 1.0 / res as f64;
    let mut expected = vec![0.0f64; res * res];
    for y in 0..res {
        for x in 0..res {
            let (x0, y0) = (x as f64 * step, y as f64 * step);
            expected[y * res + x] = n as f64 * cell_mass(x0, x0 + step, y0, y0 + step);
        }
    }
    chi2_from_counts(&observed, &expected, failed)
}

/// Chi-square of observed against expected counts, pooling cells that expect fewer than 5.
pub fn chi2_from_counts(observed: &[u64], expected: &[f64], failed: u64) -> Chi2Result {
    let mut zero_mass_hits = 0;
    let mut order: Vec<usize> = (0..observed.len()).collect();
    order.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
    let (mut stat, mut bins) = (0.0, 0usize);
    let (mut pool_obs, mut pool_exp) = (0.0f64, 0.0f64);
    for &i in &order {
        let (o, e) = (observed[i] as f64, expected[i]);
        if e <= 0.0 {
            zero_mass_hits += observed[i];
            continue;
        }
        if e < 5.0 || pool_exp > 0.0 && pool_exp < 5.0 {
            pool_obs += o;
            pool_exp += e;
            continue;
        }
        stat += (o - e) * (o - e) / e;
        bins += 1;
    }
    if pool_exp > 0.0 {
        stat += (pool_obs - pool_exp) * (pool_obs - pool_exp) / pool_exp;
        bins += 1;
    }
    let dof = bins.saturating_sub(1).max(1);
    let p_value = if zero_mass_hits > 0 {
        0.0
    } else {
        regularized_gamma_q(dof as f64 / 2.0, stat / 2.0)
    };
    Chi2Result {
        p_value,
        statistic: stat,
        dof,
        zero_mass_hits,
        failed,
    }
}

/// Direction test: the sphere is parametrised by (x, y) = (theta / pi, phi / 2 pi), so a lobe
/// around the pole keeps its angular width (in cos theta it would shrink quadratically);
/// `pdf` is a solid-angle density, integrated as pdf sin(theta) 2 pi^2. Each cell's expected
/// mass is integrated adaptively (midpoint rule, refined where refinement changes the estimate),
/// and cells that received samples are refined at least three levels deep, so that lobes narrower
/// than a cell (GGX at alpha = 0.0025) are integrated rather than missed.
pub fn chi2_test_sphere(
    sample: impl Fn(Vec2) -> Option<Vec3A>,
    pdf: impl Fn(Vec3A) -> f32,
    n: u64,
    res: usize,
    seed: u64,
) -> Chi2Result {
    chi2_test_sphere_with(Points::Independent(seed), sample, pdf, n, res)
}

/// `chi2_test_sphere` fed by `points`.
pub fn chi2_test_sphere_with(
    points: Points,
    sample: impl Fn(Vec2) -> Option<Vec3A>,
    pdf: impl Fn(Vec3A) -> f32,
    n: u64,
    res: usize,
) -> Chi2Result {
    let to_square = |w: Vec3A| {
        let mut phi = (w.y as f64).atan2(w.x as f64);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        // atan2 rather than acos: near the poles z = cos(theta) loses the angle to rounding.
        let theta = ((w.x as f64).hypot(w.y as f64)).atan2(w.z as f64);
        Vec2::new((theta / PI) as f32, (phi / (2.0 * PI)) as f32)
    };
    let density = |x: f64, y: f64| {
        let (theta, phi) = (x * PI, y * 2.0 * PI);
        let w = Vec3A::new(
            (theta.sin() * phi.cos()) as f32,
            (theta.sin() * phi.sin()) as f32,
            theta.cos() as f32,
        );
        pdf(w) as f64 * theta.sin() * 2.0 * PI * PI
    };
    // First pass: where do the samples land?
    let mut observed = vec![0u64; res * res];
    let mut failed = 0;
    for i in 0..n {
        match sample(points.pair(i)).map(to_square) {
            Some(p) if p.is_finite() => {
                let x = ((p.x.clamp(0.0, 1.0) * res as f32) as usize).min(res - 1);
                let y = ((p.y.clamp(0.0, 1.0) * res as f32) as usize).min(res - 1);
                observed[y * res + x] += 1;
            }
            _ => failed += 1,
        }
    }
    let step = 1.0 / res as f64;
    let tol = 0.05 / n as f64;
    let mut expected = vec![0.0f64; res * res];
    for y in 0..res {
        for x in 0..res {
            let (x0, y0) = (x as f64 * step, y as f64 * step);
            let min_depth = if observed[y * res + x] > 0 { 3 } else { 0 };
            expected[y * res + x] =
                n as f64 * integrate_cell(&density, x0, y0, step, tol, min_depth, 7);
        }
    }
    if std::env::var_os("WAVEPATH_CHI2_DEBUG").is_some() {
        let mut cells: Vec<usize> = (0..res * res).collect();
        cells.sort_by(|&a, &b| {
            let c = |i: usize| {
                if expected[i] < 5.0 {
                    0.0
                } else {
                    (observed[i] as f64 - expected[i]).powi(2) / expected[i]
                }
            };
            c(b).total_cmp(&c(a))
        });
        for &i in cells.iter().take(12) {
            eprintln!(
                "cell x {} y {}: observed {} expected {:.1}",
                i % res,
                i / res,
                observed[i],
                expected[i]
            );
        }
    }
    chi2_from_counts(&observed, &expected, failed)
}

/// Adaptive midpoint integration of `f` over the square [x0, x0 + size] x [y0, y0 + size].
fn integrate_cell(
    f: &impl Fn(f64, f64) -> f64,
    x0: f64,
    y0: f64,
    size: f64,
    tol: f64,
    min_depth: u32,
    max_depth: u32,
) -> f64 {
    let grid = |x0: f64, y0: f64, size: f64, k: usize| {
        let d = size / k as f64;
        let mut s = 0.0;
        for j in 0..k {
            for i in 0..k {
                s += f(x0 + (i as f64 + 0.5) * d, y0 + (j as f64 + 0.5) * d);
            }
        }
        s * d * d
    };
    let coarse = grid(x0, y0, size, 4);
    let h = size * 0.5;
    let quads = [(x0, y0), (x0 + h, y0), (x0, y0 + h), (x0 + h, y0 + h)];
    let fine: f64 = quads.iter().map(|&(qx, qy)| grid(qx, qy, h, 4)).sum();
    if max_depth == 0 || (min_depth == 0 && (fine - coarse).abs() <= tol) {
        return fine;
    }
    quads
        .iter()
        .map(|&(qx, qy)| {
            integrate_cell(
                f,
                qx,
                qy,
                h,
                tol * 0.25,
                min_depth.saturating_sub(1),
                max_depth - 1,
            )
        })
        .sum()
}

/// Square test with a density over [0,1]^2 integrated numerically, except that cells cut by the
/// diagonal x + y = 1 are integrated exactly when `density` is the uniform triangle (b0 + b1 <= 1).
pub fn chi2_test_square(
    sample: impl Fn(Vec2) -> Option<Vec2>,
    density: impl Fn(Vec2) -> f32,
    n: u64,
    res: usize,
    seed: u64,
) -> Chi2Result {
    chi2_test_square_with(Points::Independent(seed), sample, density, n, res)
}

/// `chi2_test_square` fed by `points`.
pub fn chi2_test_square_with(
    points: Points,
    sample: impl Fn(Vec2) -> Option<Vec2>,
    density: impl Fn(Vec2) -> f32,
    n: u64,
    res: usize,
) -> Chi2Result {
    let sub = 8;
    chi2_test_with(
        points,
        sample,
        |x0, x1, y0, y1| {
            // Exact for piecewise-constant densities with the cut x + y = 1: split at the diagonal.
            let full_below = x1 + y1 <= 1.0;
            let full_above = x0 + y0 >= 1.0;
            if !full_below && !full_above {
                let below = area_below_diagonal(x0, x1, y0, y1);
                let cell = (x1 - x0) * (y1 - y0);
                let d_below = density(Vec2::new(x0 as f32, y0 as f32)) as f64;
                let d_above = density(Vec2::new(x1 as f32, y1 as f32)) as f64;
                return d_below * below + d_above * (cell - below);
            }
            let (dx, dy) = ((x1 - x0) / sub as f64, (y1 - y0) / sub as f64);
            let mut sum = 0.0;
            for j in 0..sub {
                for i in 0..sub {
                    let p = Vec2::new(
                        (x0 + (i as f64 + 0.5) * dx) as f32,
                        (y0 + (j as f64 + 0.5) * dy) as f32,
                    );
                    sum += density(p) as f64;
                }
            }
            sum * dx * dy
        },
        n,
        res,
    )
}

/// Area of [x0,x1]x[y0,y1] where x + y <= 1.
fn area_below_diagonal(x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    // Integrate the clipped height min(max(1 - x - y0, 0), y1 - y0) over x; it is piecewise linear,
    // so Simpson on each linear piece is exact. Split at the kinks.
    let h = |x: f64| (1.0 - x - y0).clamp(0.0, y1 - y0);
    let mut knots = vec![x0, x1, 1.0 - y1, 1.0 - y0];
    knots.retain(|k| *k >= x0 && *k <= x1);
    knots.sort_by(f64::total_cmp);
    knots
        .windows(2)
        .map(|w| (w[1] - w[0]) * (h(w[0]) + h(w[1])) * 0.5)
        .sum()
}

/// ln Gamma(x) for x > 0 (Lanczos, g = 7, 9 terms).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Regularised upper incomplete gamma Q(a, x) = 1 - P(a, x): the chi-square survival function
/// at (dof / 2, statistic / 2).
pub fn regularized_gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let ln_prefix = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        // Series for P.
        let (mut sum, mut term, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        (1.0 - sum * ln_prefix.exp()).clamp(0.0, 1.0)
    } else {
        // Continued fraction for Q (modified Lentz).
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (ln_prefix.exp() * h).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_q_matches_known_chi2_quantiles() {
        // chi2 with 1 dof: P(X > 3.841) = 0.05; 10 dof: P(X > 23.209) = 0.01; 100 dof: P(X > 124.342) = 0.05.
        assert!((regularized_gamma_q(0.5, 3.841 / 2.0) - 0.05).abs() < 1e-3);
        assert!((regularized_gamma_q(5.0, 23.209 / 2.0) - 0.01).abs() < 1e-4);
        assert!((regularized_gamma_q(50.0, 124.342 / 2.0) - 0.05).abs() < 1e-3);
    }

    #[test]
    fn harness_rejects_a_wrong_density() {
        // Samples uniform on the square, but the claimed density is linear in x: must fail.
        let r = chi2_test(
            |u| Some(u),
            |x0, x1, y0, y1| (x1 * x1 - x0 * x0) * (y1 - y0),
            200_000,
            21,
            3,
        );
        assert!(r.p_value < 1e-6, "{r:?}");
        let ok = chi2_test(
            |u| Some(u),
            |x0, x1, y0, y1| (x1 - x0) * (y1 - y0),
            200_000,
            21,
            3,
        );
        assert!(ok.p_value > 1e-3, "{ok:?}");
    }

    #[test]
    fn harness_rejects_a_wrong_density_with_padded_points_too() {
        // The same two claims fed by the renderer's padded (0,2)-sequence: the wrong density must
        // still fail, the right one pass (stratified points give it a p-value near 1).
        let wrong = chi2_test_with(
            Points::Padded(3),
            |u| Some(u),
            |x0, x1, y0, y1| (x1 * x1 - x0 * x0) * (y1 - y0),
            200_000,
            21,
        );
        assert!(wrong.p_value < 1e-6, "{wrong:?}");
        let ok = chi2_test_with(
            Points::Padded(3),
            |u| Some(u),
            |x0, x1, y0, y1| (x1 - x0) * (y1 - y0),
            200_000,
            21,
        );
        assert!(ok.p_value > 0.5, "{ok:?}");
    }

    #[test]
    fn diagonal_cell_area_is_exact() {
        assert!((area_below_diagonal(0.0, 1.0, 0.0, 1.0) - 0.5).abs() < 1e-12);
        assert!((area_below_diagonal(0.4, 0.6, 0.4, 0.6) - 0.02).abs() < 1e-12);
        assert!((area_below_diagonal(0.0, 0.5, 0.0, 0.5) - 0.25).abs() < 1e-12);
    }
}
