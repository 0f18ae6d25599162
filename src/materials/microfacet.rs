//! The GGX (Trowbridge-Reitz) microfacet distribution with height-correlated Smith masking, and
//! visible-normal sampling by spherical caps (Dupuy & Benyoub 2023). Local frame: +z is the normal.

use glam::{Vec2, Vec3A};
use std::f32::consts::PI;

/// Smallest alpha used; below it the lobe is narrower than f32 direction precision.
pub const MIN_ALPHA: f32 = 1e-3;

/// D(h): density of micro-normals per unit solid angle, times cos(theta_h) integrates to 1.
#[inline(always)]
pub fn ggx_d(h: Vec3A, alpha: f32) -> f32 {
    if h.z <= 0.0 {
        return 0.0;
    }
    // cos^2 (a^2 - 1) + 1 written as a^2 cos^2 + sin^2 with sin^2 from x, y: the textbook form
    // cancels catastrophically in f32 near the peak (D was 1.3% high at alpha = 0.0025, found by
    // the chi-square test).
    let a2 = alpha * alpha;
    let d = a2 * h.z * h.z + (h.x * h.x + h.y * h.y);
    a2 / (PI * d * d)
}

/// Smith Lambda(w) for GGX.
#[inline(always)]
pub fn ggx_lambda(w: Vec3A, alpha: f32) -> f32 {
    let c2 = w.z * w.z;
    if c2 <= 0.0 {
        return f32::INFINITY;
    }
    let tan2 = (w.x * w.x + w.y * w.y) / c2;
    ((1.0 + alpha * alpha * tan2).sqrt() - 1.0) * 0.5
}

/// G1(w): masking of one direction.
#[inline(always)]
pub fn ggx_g1(w: Vec3A, alpha: f32) -> f32 {
    1.0 / (1.0 + ggx_lambda(w, alpha))
}

/// Height-correlated masking-shadowing G2(wo, wi).
#[inline(always)]
pub fn ggx_g2(wo: Vec3A, wi: Vec3A, alpha: f32) -> f32 {
    1.0 / (1.0 + ggx_lambda(wo, alpha) + ggx_lambda(wi, alpha))
}

/// Samples a visible micro-normal for `wo` (wo.z > 0) by the spherical-cap method.
#[inline(always)]
pub fn sample_visible_normal(wo: Vec3A, alpha: f32, u: Vec2) -> Vec3A {
    // Stretch to the hemisphere configuration.
    let wo_std = Vec3A::new(wo.x * alpha, wo.y * alpha, wo.z).normalize();
    // Sample the spherical cap (-wo_std.z, 1].
    let phi = 2.0 * PI * u.x;
    let z = (1.0 - u.y) * (1.0 + wo_std.z) - wo_std.z;
    let sin_theta = (1.0 - z * z).clamp(0.0, 1.0).sqrt();
    let (s, c) = phi.sin_cos();
    let cap = Vec3A::new(sin_theta * c, sin_theta * s, z);
    let h_std = cap + wo_std;
    // Unstretch.
    Vec3A::new(h_std.x * alpha, h_std.y * alpha, h_std.z.max(0.0)).normalize_or_zero()
}

/// Density of `sample_visible_normal` in micro-normal solid angle: G1(wo) max(0, wo.h) D(h) / wo.z.
#[inline(always)]
pub fn visible_normal_pdf(wo: Vec3A, h: Vec3A, alpha: f32) -> f32 {
    if wo.z <= 0.0 {
        return 0.0;
    }
    ggx_g1(wo, alpha) * wo.dot(h).max(0.0) * ggx_d(h, alpha) / wo.z
}

/// Schlick's Fresnel approximation.
#[inline(always)]
pub fn schlick(f0: Vec3A, cos_theta: f32) -> Vec3A {
    let m = (1.0 - cos_theta).clamp(0.0, 1.0);
    let m5 = m * m * m * m * m;
    f0 + (Vec3A::ONE - f0) * m5
}

#[inline(always)]
pub fn reflect(w: Vec3A, n: Vec3A) -> Vec3A {
    n * (2.0 * w.dot(n)) - w
}
