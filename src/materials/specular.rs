//! Delta BSDFs: the perfect mirror (optional tint) and smooth glass (exact dielectric Fresnel,
//! total internal reflection, radiance scaled by 1/eta^2 across the boundary). Their samples have
//! `delta = true` and `pdf = infinity`; `eval` and `pdf` of a delta lobe are zero for every pair of
//! directions, so light sampling is skipped and the next emitter hit counts with full weight.

use super::BsdfSample;
use glam::Vec3A;

/// Mirror: wi = reflection of wo about +z; weight = tint.
#[inline(always)]
pub fn sample_mirror(tint: Vec3A, wo: Vec3A) -> Option<BsdfSample> {
    if wo.z <= 0.0 {
        return None;
    }
    Some(BsdfSample {
        wi: Vec3A::new(-wo.x, -wo.y, wo.z),
        weight: tint,
        pdf: f32::INFINITY,
        delta: true,
        eta: 1.0,
    })
}

/// Unpolarised Fresnel reflectance for light arriving at cos_i (> 0) from the side where the
/// relative index of refraction is `eta` = n_transmitted / n_incident. 1 under total internal reflection.
#[inline(always)]
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let r_parl = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (r_parl * r_parl + r_perp * r_perp)
}

/// Reflectance of a thin sheet of relative index `eta` seen at cos_i: the single-surface Fresnel
/// reflectance R summed over the inner bounces, R + T^2 R / (1 - R^2) = 2R / (1 + R).
#[inline(always)]
pub fn thin_dielectric_reflectance(cos_i: f32, eta: f32) -> f32 {
    let r = fresnel_dielectric(cos_i, eta);
    if r >= 1.0 {
        1.0
    } else {
        2.0 * r / (1.0 + r)
    }
}

/// Thin sheet: mirror reflection with the probability of `thin_dielectric_reflectance`, else the
/// ray passes straight through (wi = -wo); both lobes have weight 1 and no change of medium.
#[inline(always)]
pub fn sample_thin_dielectric(eta: f32, wo: Vec3A, u: f32) -> Option<BsdfSample> {
    if wo.z <= 0.0 {
        return None;
    }
    let wi = if u < thin_dielectric_reflectance(wo.z, eta) {
        Vec3A::new(-wo.x, -wo.y, wo.z)
    } else {
        -wo
    };
    Some(BsdfSample {
        wi,
        weight: Vec3A::ONE,
        pdf: f32::INFINITY,
        delta: true,
        eta: 1.0,
    })
}

/// Smooth dielectric. `eta` = n on the far side / n on the side of wo (wo.z > 0).
/// Reflection with probability F, else refraction; the refracted weight is 1 / eta^2 (radiance),
/// and `eta` of the sample is the relative index crossed (1 for reflection).
#[inline(always)]
pub fn sample_dielectric(eta: f32, wo: Vec3A, u: f32) -> Option<BsdfSample> {
    if wo.z <= 0.0 {
        return None;
    }
    let f = fresnel_dielectric(wo.z, eta);
    if u < f {
        return Some(BsdfSample {
            wi: Vec3A::new(-wo.x, -wo.y, wo.z),
            weight: Vec3A::ONE,
            pdf: f32::INFINITY,
            delta: true,
            eta: 1.0,
        });
    }
    let sin2_t = (1.0 - wo.z * wo.z) / (eta * eta);
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let wi = Vec3A::new(-wo.x / eta, -wo.y / eta, -cos_t).normalize();
    Some(BsdfSample {
        wi,
        weight: Vec3A::splat(1.0 / (eta * eta)),
        pdf: f32::INFINITY,
        delta: true,
        eta,
    })
}
