//! The Lambertian BSDF with cosine-weighted sampling. Local-frame contracts: see `materials`.

use super::BsdfSample;
use crate::sampling::warps::{cosine_hemisphere_pdf, sample_cosine_hemisphere};
use glam::{Vec2, Vec3A};
use std::f32::consts::FRAC_1_PI;

#[inline(always)]
pub fn eval(albedo: Vec3A, wo: Vec3A, wi: Vec3A) -> Vec3A {
    if wo.z > 0.0 && wi.z > 0.0 {
        albedo * FRAC_1_PI
    } else {
        Vec3A::ZERO
    }
}

#[inline(always)]
pub fn pdf(wo: Vec3A, wi: Vec3A) -> f32 {
    if wo.z > 0.0 {
        cosine_hemisphere_pdf(wi)
    } else {
        0.0
    }
}

#[inline(always)]
pub fn sample(albedo: Vec3A, wo: Vec3A, u: Vec2) -> Option<BsdfSample> {
    let wi = sample_cosine_hemisphere(u);
    let pdf = cosine_hemisphere_pdf(wi);
    if wo.z <= 0.0 || !(pdf > 0.0) {
        return None;
    }
    // f cos / pdf = (albedo / pi) cos / (cos / pi) = albedo.
    Some(BsdfSample {
        wi,
        weight: albedo,
        pdf,
        delta: false,
        eta: 1.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reciprocal_and_energy_conserving() {
        let a = Vec3A::new(0.2, 0.5, 0.9);
        let wo = Vec3A::new(0.3, 0.1, 0.9).normalize();
        let wi = Vec3A::new(-0.5, 0.2, 0.4).normalize();
        assert_eq!(eval(a, wo, wi), eval(a, wi, wo));
        for i in 0..64 {
            let u = Vec2::new((i as f32 * 0.618).fract(), (i as f32 * 0.377).fract());
            if let Some(s) = sample(a, wo, u) {
                let w = eval(a, wo, s.wi) * s.wi.z / s.pdf;
                assert!((w - s.weight).abs().max_element() < 1e-4, "{w}");
            }
        }
        assert!(sample(a, -wo, Vec2::splat(0.5)).is_none());
    }
}
