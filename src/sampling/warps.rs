//! Warps from [0,1)^2 to shapes and directions, each with its density and, where it is cheap,
//! its inverse (`sample_x`, `x_pdf`, `invert_x`). Directions are in a local frame with +z as the
//! normal. Every warp returns finite values for every input in [0, 1]^2, corners included.

use crate::simd::lanes::F32s;
use glam::{Vec2, Vec3A};
use std::f32::consts::{FRAC_1_PI, FRAC_PI_4, PI};

/// Concentric map of the square onto the unit disk (Shirley & Chiu).
#[inline(always)]
pub fn sample_concentric_disk(u: Vec2) -> Vec2 {
    let o = u * 2.0 - Vec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return Vec2::ZERO;
    }
    // theta = x in the first sector and pi/2 - x in the second, x in [-pi/4, pi/4]; sin and cos
    // of pi/2 - x are cos and sin of x, so only |x| <= pi/4 is ever evaluated.
    if o.x.abs() > o.y.abs() {
        let (s, c) = sin_cos_quarter(FRAC_PI_4 * (o.y / o.x));
        Vec2::new(o.x * c, o.x * s)
    } else {
        let (s, c) = sin_cos_quarter(FRAC_PI_4 * (o.x / o.y));
        Vec2::new(o.y * s, o.y * c)
    }
}

/// sin and cos of |x| <= pi/4 by their Taylor series to x^9 and x^10 (truncation below 2e-9,
/// so the f32 rounding dominates: within 2e-7 of the exact values; checked in the tests). About
/// twelve multiply-adds, no range reduction and no libm call.
#[inline(always)]
pub fn sin_cos_quarter(x: f32) -> (f32, f32) {
    let x2 = x * x;
    let s = x
        * (1.0
            + x2 * (-1.0 / 6.0
                + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362880.0)))));
    let c = 1.0
        + x2 * (-0.5
            + x2 * (1.0 / 24.0
                + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40320.0 + x2 * (-1.0 / 3628800.0)))));
    (s, c)
}

/// `sin_cos_quarter` in lanes, the same operations in the same order.
#[inline(always)]
pub fn sin_cos_quarter_lanes<const W: usize>(x: F32s<W>) -> (F32s<W>, F32s<W>) {
    let c = F32s::<W>::splat;
    let x2 = x * x;
    let s = x
        * (c(1.0)
            + x2 * (c(-1.0 / 6.0)
                + x2 * (c(1.0 / 120.0) + x2 * (c(-1.0 / 5040.0) + x2 * c(1.0 / 362880.0)))));
    let co = c(1.0)
        + x2 * (c(-0.5)
            + x2 * (c(1.0 / 24.0)
                + x2 * (c(-1.0 / 720.0) + x2 * (c(1.0 / 40320.0) + x2 * c(-1.0 / 3628800.0)))));
    (s, co)
}

/// 1.5 * 2^23: adding it to |x| < 2^22 rounds x to an integer, ties to even, with one addition
/// (the lanes' version has no rounding instruction at the SSE2 level).
pub const ROUND_MAGIC: f32 = 12_582_912.0;

/// sin and cos of 2 pi u for u in [0, 1]: the turn split exactly into quarter turns q and a
/// remainder f in [-1/2, 1/2] (u * 4 - q, both steps exact), `sin_cos_quarter` of f pi / 2, and
/// the quadrant's swap and signs. Within 3e-7 of the exact values (tested), where libm's sinf of
/// a rounded 2 pi u is off by up to half an ulp of 2 pi (2.4e-7) in the angle alone; written with
/// additions, products and comparisons only, so `shade_lanes` computes the same bits in lanes.
#[inline(always)]
pub fn sin_cos_turn(u: f32) -> (f32, f32) {
    let x = u * 4.0;
    let q = (x + ROUND_MAGIC) - ROUND_MAGIC;
    let (s, c) = sin_cos_quarter((x - q) * std::f32::consts::FRAC_PI_2);
    let (s, c) = if q == 1.0 || q == 3.0 { (c, s) } else { (s, c) };
    let s = if q == 2.0 || q == 3.0 { -s } else { s };
    let c = if q == 1.0 || q == 2.0 { -c } else { c };
    (s, c)
}

/// Cosine-weighted direction on the +z hemisphere; z >= 0.
#[inline(always)]
pub fn sample_cosine_hemisphere(u: Vec2) -> Vec3A {
    let d = sample_concentric_disk(u);
    let z = (1.0 - d.x * d.x - d.y * d.y).max(0.0).sqrt();
    Vec3A::new(d.x, d.y, z)
}

/// Solid-angle density of [`sample_cosine_hemisphere`]: cos(theta) / pi above, 0 below.
#[inline(always)]
pub fn cosine_hemisphere_pdf(w: Vec3A) -> f32 {
    w.z.max(0.0) * FRAC_1_PI
}

/// Uniform direction on the unit sphere (the azimuth's sine and cosine by `sin_cos_turn`, so
/// `shade_lanes` samples a constant environment in lanes to the same bits).
#[inline(always)]
pub fn sample_uniform_sphere(u: Vec2) -> Vec3A {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = sin_cos_turn(u.y);
    Vec3A::new(r * c, r * s, z)
}

pub const UNIFORM_SPHERE_PDF: f32 = 1.0 / (4.0 * PI);

/// Inverse of [`sample_uniform_sphere`].
pub fn invert_uniform_sphere(w: Vec3A) -> Vec2 {
    let mut phi = w.y.atan2(w.x);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    Vec2::new((1.0 - w.z) * 0.5, phi / (2.0 * PI))
}

/// Uniform point on a triangle as barycentrics (b0, b1, b2), by the square-root parametrisation.
#[inline(always)]
pub fn sample_uniform_triangle(u: Vec2) -> [f32; 3] {
    let su = u.x.sqrt();
    let b0 = 1.0 - su;
    let b1 = u.y * su;
    [b0, b1, (1.0 - b0 - b1).max(0.0)]
}

/// Inverse of [`sample_uniform_triangle`] from (b0, b1).
pub fn invert_uniform_triangle(b0: f32, b1: f32) -> Vec2 {
    let su = 1.0 - b0;
    let ux = su * su;
    let uy = if su > 0.0 {
        (b1 / su).clamp(0.0, 1.0)
    } else {
        0.0
    };
    Vec2::new(ux, uy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::{
        chi2_test_sphere_with, chi2_test_square_with, sidak_alpha, Points,
    };

    // Three tests with independent points: the family's false-failure rate is 0.01. The padded
    // points are stratified: their statistic lies far below the multinomial law's (p near 1).
    const TESTS: u32 = 3;

    #[test]
    fn sin_cos_quarter_is_within_2e7_of_f64() {
        let mut worst = 0.0f64;
        for i in 0..=100_000 {
            let x = (i as f32 / 100_000.0 * 2.0 - 1.0) * FRAC_PI_4;
            let (s, c) = sin_cos_quarter(x);
            let (es, ec) = (x as f64).sin_cos();
            worst = worst.max((s as f64 - es).abs()).max((c as f64 - ec).abs());
        }
        assert!(worst < 2e-7, "worst error {worst:e}");
        // The disk map stays on or inside the unit circle at the sector boundaries.
        for u in [
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(1.0, 0.5),
            Vec2::new(0.5, 1.0),
        ] {
            let d = sample_concentric_disk(u);
            assert!((d.length() - 1.0).abs() < 3e-7, "{u} -> {d}");
        }
    }

    #[test]
    fn sin_cos_turn_is_within_3e7_of_f64() {
        let mut worst = 0.0f64;
        let edges = [
            0.0,
            0.125,
            0.25,
            0.375,
            0.5,
            0.625,
            0.75,
            0.875,
            1.0,
            1.0 - f32::EPSILON / 2.0,
        ];
        let grid = (0..=400_000).map(|i| i as f32 / 400_000.0);
        for u in grid.chain(edges) {
            let (s, c) = sin_cos_turn(u);
            let (es, ec) = (2.0 * std::f64::consts::PI * u as f64).sin_cos();
            worst = worst.max((s as f64 - es).abs()).max((c as f64 - ec).abs());
            assert!(s * s + c * c <= 1.0 + 1e-6, "{u}: ({s}, {c})");
        }
        assert!(worst < 3e-7, "worst error {worst:e}");
        assert_eq!(sin_cos_turn(0.0), (0.0, 1.0));
        assert_eq!(sin_cos_turn(0.25), (1.0, -0.0));
    }

    /// Both sources the renderer draws from: independent numbers and its padded (0,2)-sequence.
    const POINTS: [Points; 2] = [Points::Independent(7), Points::Padded(7)];

    #[test]
    fn cosine_hemisphere_passes_chi2() {
        for points in POINTS {
            let r = chi2_test_sphere_with(
                points,
                |u| Some(sample_cosine_hemisphere(u)),
                cosine_hemisphere_pdf,
                1_000_000,
                101,
            );
            assert!(r.p_value > sidak_alpha(0.01, TESTS), "{points:?}: {r:?}");
        }
    }

    #[test]
    fn uniform_sphere_passes_chi2() {
        for points in POINTS {
            let r = chi2_test_sphere_with(
                points,
                |u| Some(sample_uniform_sphere(u)),
                |_| UNIFORM_SPHERE_PDF,
                1_000_000,
                101,
            );
            assert!(r.p_value > sidak_alpha(0.01, TESTS), "{points:?}: {r:?}");
        }
    }

    #[test]
    fn uniform_triangle_passes_chi2() {
        // Barycentrics (b0, b1) are uniform over the lower-left half of the unit square: density 2.
        for points in POINTS {
            let r = chi2_test_square_with(
                points,
                |u| {
                    let b = sample_uniform_triangle(u);
                    Some(Vec2::new(b[0], b[1]))
                },
                |p| if p.x + p.y <= 1.0 { 2.0 } else { 0.0 },
                1_000_000,
                101,
            );
            assert!(r.p_value > sidak_alpha(0.01, TESTS), "{points:?}: {r:?}");
        }
    }

    #[test]
    fn inverses_round_trip() {
        for i in 0..100 {
            let u = Vec2::new(
                (i as f32 * 0.618_034).fract(),
                (i as f32 * 0.414_214).fract(),
            );
            let w = sample_uniform_sphere(u);
            let back = invert_uniform_sphere(w);
            assert!((back - u).abs().max_element() < 1e-4, "{u} -> {back}");
            let b = sample_uniform_triangle(u);
            let back = invert_uniform_triangle(b[0], b[1]);
            assert!((back - u).abs().max_element() < 1e-3, "{u} -> {back}");
        }
    }

    #[test]
    fn edge_inputs_give_finite_results() {
        let one = 1.0 - f32::EPSILON / 2.0;
        for u in [
            Vec2::ZERO,
            Vec2::ONE,
            Vec2::new(one, one),
            Vec2::new(0.0, one),
            Vec2::new(one, 0.0),
            Vec2::splat(0.5),
        ] {
            let w = sample_cosine_hemisphere(u);
            assert!(w.is_finite() && w.z >= 0.0 && (w.length() - 1.0).abs() < 1e-5);
            assert!(cosine_hemisphere_pdf(w).is_finite());
            let s = sample_uniform_sphere(u);
            assert!(s.is_finite() && (s.length() - 1.0).abs() < 1e-5);
            let b = sample_uniform_triangle(u);
            assert!(b.iter().all(|x| x.is_finite() && *x >= 0.0 && *x <= 1.0));
        }
    }
}
