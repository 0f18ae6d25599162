//! Plastic: a dielectric coating of relative index `eta` over a diffuse base (Mitsuba's `plastic`
//! and `roughplastic`, linear or `nonlinear`). The coating reflects by a microfacet lobe with the
//! exact dielectric Fresnel, f_s = tint F(wo . h) D G2 / (4 cos_o cos_i); the light it transmits
//! reaches the base, scatters diffusely and leaves through it again:
//!   f_d = rho' t(cos_o) t(cos_i) / (pi eta^2),  t(mu) = 1 - E(mu),
//! with E(mu) the coating's directional reflectance (the specular lobe's albedo, tabulated at load
//! over cos theta), and rho' = rho / (1 - R_int) (linear) or rho / (1 - rho R_int) (nonlinear),
//! R_int the coating's hemispherical reflectance seen from inside (index 1 / eta): the base's
//! light bouncing under the coating. A smooth plastic is the lobe at `MIN_ALPHA`. Sampling picks
//! the specular lobe with probability proportional to its share (1 - t(cos_o)) times the tint,
//! against t(cos_o) times the base's mean albedo; `pdf` is the combined density.
//! Local-frame contracts: see `materials`.

use super::microfacet::{reflect, Microfacet};
use super::specular::fresnel_dielectric;
use super::BsdfSample;
use crate::sampling::warps::{cosine_hemisphere_pdf, sample_cosine_hemisphere};
use glam::{Vec2, Vec3A};
use std::f32::consts::FRAC_1_PI;

/// Entries of the transmittance table, at cos theta = i / (TABLE - 1).
pub const TABLE: usize = 64;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlasticBsdf {
    pub eta: f32,
    pub microfacet: Microfacet,
    /// Multiplies the specular lobe (Mitsuba's `specular_reflectance`).
    pub tint: Vec3A,
    /// rho' / eta^2: the base's albedo with the light it loses under the coating, per channel.
    pub diffuse: Vec3A,
    /// t(mu) = 1 - E(mu) at mu = i / (TABLE - 1).
    pub transmittance: [f32; TABLE],
    /// Weight of the specular lobe in the sampling choice: mean tint / (mean tint + mean rho).
    pub specular_weight: f32,
}

/// Directional reflectance of the microfacet lobe with Fresnel of index `eta`, seen at cos theta
/// `mu`: E(mu) = integral of F D G2 / (4 mu) over the hemisphere, by visible-normal samples on a
/// 32 x 32 stratified grid (the estimator F G2 / G1 per sample), in f64.
fn directional_reflectance(m: &Microfacet, eta: f32, mu: f32) -> f64 {
    let mu = mu.clamp(1e-4, 1.0);
    let wo = Vec3A::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
    let n = 32;
    let mut sum = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            let u = Vec2::new((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
            let h = m.sample_visible_normal(wo, u);
            let wi = reflect(wo, h);
            if h == Vec3A::ZERO || wi.z <= 0.0 {
                continue;
            }
            let f = fresnel_dielectric(wo.dot(h), eta) as f64;
            sum += f * (m.g2(wo, wi) / m.g1(wo)) as f64;
        }
    }
    sum / (n * n) as f64
}

/// How R_int, the coating's hemispherical reflectance from inside, is integrated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InternalReflectance {
    /// 2 int E(mu) mu dmu, accurately (0.596 for a smooth coating of index 1.5; Mitsuba's
    /// `plastic` gets the same from a fit).
    Integral,
    /// 2 x the mean of E(mu) mu over the table's 64 cosines, endpoints included: Mitsuba 3's
    /// `roughplastic` rule, which reads low (0.588 for the smooth index-1.5 coating, so the base
    /// is 2% darker). Imported rough plastics use it, to render as Mitsuba renders them.
    TableMean,
}

impl PlasticBsdf {
    /// The plastic of base albedo `rho` under a coating of relative index `eta` (not 1) with
    /// roughness `microfacet` (isotropic; its alpha is at least `MIN_ALPHA`).
    pub fn new(
        eta: f32,
        microfacet: Microfacet,
        rho: Vec3A,
        tint: Vec3A,
        nonlinear: bool,
        internal_rule: InternalReflectance,
    ) -> Self {
        let mut transmittance = [0.0f32; TABLE];
        for (i, t) in transmittance.iter_mut().enumerate() {
            let mu = i as f32 / (TABLE - 1) as f32;
            *t = (1.0 - directional_reflectance(&microfacet, eta, mu)).clamp(0.0, 1.0) as f32;
        }
        let inside = |mu: f32| directional_reflectance(&microfacet, 1.0 / eta, mu) * mu as f64;
        let internal = match internal_rule {
            // 2 int E mu dmu, midpoint rule on 256 cosines.
            InternalReflectance::Integral => {
                let n = 256;
                (0..n)
                    .map(|i| 2.0 * inside((i as f32 + 0.5) / n as f32))
                    .sum::<f64>()
                    / n as f64
            }
            InternalReflectance::TableMean => {
                (0..TABLE)
                    .map(|i| 2.0 * inside((i as f32 / (TABLE - 1) as f32).max(1e-6)))
                    .sum::<f64>()
                    / TABLE as f64
            }
        } as f32;
        let base = if nonlinear {
            rho / (Vec3A::ONE - rho * internal)
        } else {
            rho / (1.0 - internal)
        };
        let (s, d) = (tint.element_sum() / 3.0, rho.element_sum() / 3.0);
        PlasticBsdf {
            eta,
            microfacet,
            tint,
            diffuse: base / (eta * eta),
            transmittance,
            specular_weight: if s + d > 0.0 { s / (s + d) } else { 1.0 },
        }
    }

    /// t(mu), linear between table entries.
    #[inline(always)]
    pub fn transmittance_at(&self, mu: f32) -> f32 {
        let x = mu.clamp(0.0, 1.0) * (TABLE - 1) as f32;
        let i = (x as usize).min(TABLE - 2);
        let w = x - i as f32;
        self.transmittance[i] * (1.0 - w) + self.transmittance[i + 1] * w
    }

    #[inline(always)]
    fn specular_probability(&self, wo: Vec3A) -> f32 {
        let t = self.transmittance_at(wo.z);
        let s = (1.0 - t) * self.specular_weight;
        let d = t * (1.0 - self.specular_weight);
        if s + d > 0.0 {
            s / (s + d)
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
        let f = fresnel_dielectric(wo.dot(h), self.eta);
        let spec = self.tint * (f * m.reflection(wo, wi, h));
        let t = self.transmittance_at(wo.z) * self.transmittance_at(wi.z);
        spec + self.diffuse * (t * FRAC_1_PI)
    }

    #[inline(always)]
    pub fn pdf(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        let Some(h) = Microfacet::reflection_half_vector(wo, wi) else {
            return 0.0;
        };
        let m = &self.microfacet;
        let p_spec = self.specular_probability(wo);
        p_spec * m.reflection_pdf(wo, h) + (1.0 - p_spec) * cosine_hemisphere_pdf(wi)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::materials::microfacet::{Distribution, MIN_ALPHA};

    #[test]
    fn a_smooth_coating_transmits_one_minus_fresnel_and_matches_the_diffuse_fresnel_integral() {
        let m = Microfacet::ggx(MIN_ALPHA);
        let rho = Vec3A::splat(0.5);
        let p = PlasticBsdf::new(
            1.5,
            m,
            rho,
            Vec3A::ONE,
            false,
            InternalReflectance::Integral,
        );
        // From cos theta 1/63 on (at 1e-4 the 1e-3-wide lobe reaches below the horizon).
        for i in 1..TABLE {
            let mu = (i as f32 / (TABLE - 1) as f32).max(1e-4);
            let want = 1.0 - fresnel_dielectric(mu, 1.5);
            // The last 1e-3 is the narrow lobe's masking loss.
            assert!(
                (p.transmittance[i] - want).abs() < 3e-3,
                "mu {mu}: {} vs {want}",
                p.transmittance[i]
            );
        }
        // The smooth internal reflectance of index 1/1.5 is 0.596 (Fdr_int of n = 1.5); the
        // table's endpoint-weighted mean gives 0.588.
        let internal = |p: &PlasticBsdf| 1.0 - 0.5 / (p.diffuse.x * 1.5 * 1.5);
        assert!((internal(&p) - 0.596).abs() < 0.002, "{}", internal(&p));
        let table = PlasticBsdf::new(
            1.5,
            m,
            rho,
            Vec3A::ONE,
            false,
            InternalReflectance::TableMean,
        );
        assert!(
            (internal(&table) - 0.588).abs() < 0.002,
            "{}",
            internal(&table)
        );
        // A rough coating still reflects F0 = 0.04 at normal incidence, but less than all at
        // grazing (masking), so some light reaches the base there.
        let rough = PlasticBsdf::new(
            1.5,
            Microfacet::new(Distribution::Beckmann, 0.3, 0.3),
            Vec3A::splat(0.5),
            Vec3A::ONE,
            false,
            InternalReflectance::Integral,
        );
        assert!((rough.transmittance[TABLE - 1] - 0.96).abs() < 0.005);
        assert!(rough.transmittance[0] > 0.1, "{}", rough.transmittance[0]);
    }
}
