//! Rough glass: microfacet reflection and refraction (Walter et al., EGSR 2007), sampled by
//! visible normals, the lobe chosen by the exact Fresnel reflectance of the sampled micro-normal.
//! Local frame with wo.z > 0; `eta` = index on the far side / index on the side of wo. Refracted
//! radiance is scaled by 1 / eta^2 (the same convention as the smooth dielectric).

use super::microfacet::{reflect, Microfacet};
use super::specular::fresnel_dielectric;
use super::BsdfSample;
use glam::{Vec2, Vec3A};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughDielectricBsdf {
    pub eta: f32,
    pub microfacet: Microfacet,
}

/// The micro-normal that takes wo to wi (reflection when they share a side, refraction otherwise),
/// on the side of the macro normal; None where no micro-normal does (back-facing configurations).
#[inline(always)]
fn half_vector(wo: Vec3A, wi: Vec3A, eta: f32) -> Option<(Vec3A, bool)> {
    let reflect = wi.z > 0.0;
    let etap = if reflect { 1.0 } else { eta };
    let h = (wi * etap + wo).normalize_or_zero();
    if h == Vec3A::ZERO {
        return None;
    }
    let h = if h.z < 0.0 { -h } else { h };
    // wo must see the front of the micro-facet, wi its front (reflection) or back (refraction).
    if wo.dot(h) <= 0.0 || (wi.dot(h) > 0.0) != reflect {
        return None;
    }
    Some((h, reflect))
}

impl RoughDielectricBsdf {
    #[inline(always)]
    pub fn eval(&self, wo: Vec3A, wi: Vec3A) -> Vec3A {
        if wo.z <= 0.0 || wi.z == 0.0 {
            return Vec3A::ZERO;
        }
        let Some((h, reflect)) = half_vector(wo, wi, self.eta) else {
            return Vec3A::ZERO;
        };
        let f = fresnel_dielectric(wo.dot(h), self.eta);
        let dg = self.microfacet.d(h) * self.microfacet.g2(wo, wi);
        let v = if reflect {
            f * dg / (4.0 * wo.z * wi.z)
        } else {
            // Walter's eta^2 |wi.h| |wo.h| / (eta wi.h + wo.h)^2, times the 1 / eta^2 of radiance.
            let denom = wi.dot(h) * self.eta + wo.dot(h);
            (1.0 - f) * dg * (wi.dot(h) * wo.dot(h)).abs() / ((wo.z * wi.z).abs() * denom * denom)
        };
        Vec3A::splat(v)
    }

    #[inline(always)]
    pub fn pdf(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        if wo.z <= 0.0 || wi.z == 0.0 {
            return 0.0;
        }
        let Some((h, reflect)) = half_vector(wo, wi, self.eta) else {
            return 0.0;
        };
        let f = fresnel_dielectric(wo.dot(h), self.eta);
        let p_h = self.microfacet.visible_normal_pdf(wo, h);
        if reflect {
            f * p_h / (4.0 * wo.dot(h))
        } else {
            let denom = wi.dot(h) * self.eta + wo.dot(h);
            (1.0 - f) * p_h * self.eta * self.eta * wi.dot(h).abs() / (denom * denom)
        }
    }

    /// `u_lobe` picks reflection (probability F of the sampled micro-normal) or refraction.
    #[inline(always)]
    pub fn sample(&self, wo: Vec3A, u_lobe: f32, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let h = self.microfacet.sample_visible_normal(wo, u);
        if h == Vec3A::ZERO {
            return None;
        }
        let cos_o = wo.dot(h);
        let f = fresnel_dielectric(cos_o, self.eta);
        let (wi, eta) = if u_lobe < f {
            (reflect(wo, h), 1.0)
        } else {
            // Refraction about h: Snell in the micro-facet's frame.
            let sin2_t = (1.0 - cos_o * cos_o).max(0.0) / (self.eta * self.eta);
            if sin2_t >= 1.0 {
                return None;
            }
            let cos_t = (1.0 - sin2_t).sqrt();
            (
                (-wo / self.eta + h * (cos_o / self.eta - cos_t)).normalize(),
                self.eta,
            )
        };
        if (eta == 1.0) != (wi.z > 0.0) || wi.z == 0.0 {
            return None;
        }
        let pdf = self.pdf(wo, wi);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        Some(BsdfSample {
            wi,
            weight: self.eval(wo, wi) * (wi.z.abs() / pdf),
            pdf,
            delta: false,
            eta,
        })
    }
}
