//! The metallic-roughness BRDF of the original assignment's framework, done with a modern GGX:
//! F0 = lerp(0.04, albedo, metalness), Schlick Fresnel F(c) = F0 + (1 - F0)(1 - c)^5, a microfacet
//! D (GGX with alpha = roughness^2 by default; Beckmann and anisotropic alphas where a scene asks),
//! height-correlated Smith G2:
//!   f = D G2 F(wo . h) / (4 cos_o cos_i) + (1 - metalness) (1 - F(cos_o)) (1 - F(cos_i)) albedo / pi.
//! The assignment writes the diffuse lobe as (1 - metalness)(1 - F) albedo / pi; with F = F(wo . h)
//! that lobe reflects more than it receives (directional albedo 1.025 for a white dielectric at
//! roughness 0.05 and 60 degrees, measured by tests/rendering/materials.rs), so wavepath uses the reciprocal,
//! energy-bounded product (1 - F(cos_o))(1 - F(cos_i)) for the "(1 - F)".
//! The assignment's alpha = (0.02 + 0.98 r)^2 is roughness' = 0.02 + 0.98 r in this mapping.
//! Sampling picks the specular lobe (visible normals) with probability proportional to the
//! luminance of F(cos_o), else the cosine-weighted diffuse lobe; `pdf` is the combined density.
//! Local-frame contracts: see `materials`.

use super::microfacet::{schlick, Microfacet};
use super::BsdfSample;
use crate::math::luminance;
use crate::sampling::warps::{cosine_hemisphere_pdf, sample_cosine_hemisphere};
use glam::{Vec2, Vec3A};
use std::f32::consts::FRAC_1_PI;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MetallicRoughness {
    pub albedo: Vec3A,
    pub metalness: f32,
    pub microfacet: Microfacet,
}

impl MetallicRoughness {
    /// The assignment's parameters: GGX with alpha = roughness^2.
    pub fn new(albedo: Vec3A, roughness: f32, metalness: f32) -> Self {
        MetallicRoughness {
            albedo,
            metalness,
            microfacet: Microfacet::ggx(roughness * roughness),
        }
    }

    #[inline(always)]
    fn f0(&self) -> Vec3A {
        Vec3A::splat(0.04).lerp(self.albedo, self.metalness)
    }

    /// Probability of sampling the specular lobe for `wo`.
    #[inline(always)]
    fn specular_probability(&self, wo: Vec3A) -> f32 {
        let f = schlick(self.f0(), wo.z);
        let ws = luminance(f);
        let wd = luminance((Vec3A::ONE - f) * self.albedo) * (1.0 - self.metalness);
        if ws + wd > 0.0 {
            ws / (ws + wd)
        } else {
            1.0
        }
    }

    #[inline(always)]
    pub fn eval(&self, wo: Vec3A, wi: Vec3A) -> Vec3A {
        let Some(h) = Microfacet::reflection_half_vector(wo, wi) else {
            return Vec3A::ZERO;
        };
        let m = &self.microfacet;
        let f = schlick(self.f0(), wo.dot(h));
        let spec = f * m.reflection(wo, wi, h);
        let f0 = self.f0();
        let diffuse_fresnel = (Vec3A::ONE - schlick(f0, wo.z)) * (Vec3A::ONE - schlick(f0, wi.z));
        let diff = diffuse_fresnel * self.albedo * ((1.0 - self.metalness) * FRAC_1_PI);
        spec + diff
    }

    #[inline(always)]
    pub fn pdf(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        let Some(h) = Microfacet::reflection_half_vector(wo, wi) else {
            return 0.0;
        };
        let m = &self.microfacet;
        let p_spec = self.specular_probability(wo);
        let spec = m.reflection_pdf(wo, h);
        p_spec * spec + (1.0 - p_spec) * cosine_hemisphere_pdf(wi)
    }

    /// `u_lobe` picks the lobe, `u` samples it.
    #[inline(always)]
    pub fn sample(&self, wo: Vec3A, u_lobe: f32, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = if u_lobe < self.specular_probability(wo) {
            self.microfacet.sample_reflection(wo, u)?
        } else {
            sample_cosine_hemisphere(u)
        };
        super::reflection_sample(self, wo, wi)
    }
}
