//! Conductors with a complex index of refraction eta + i k per RGB channel: the exact unpolarised
//! Fresnel reflectance of a metal, for a smooth surface (a delta reflection) or a rough one (GGX
//! with height-correlated Smith masking and visible-normal sampling, as `microfacet`). `tint`
//! multiplies the reflectance (Mitsuba's `specular_reflectance`). Named presets carry measured
//! (eta, k) at about 650, 550 and 450 nm. Local-frame contracts: see `materials`.

use super::microfacet::{ggx_d, ggx_g1, ggx_g2, reflect, sample_visible_normal, MIN_ALPHA};
use super::BsdfSample;
use glam::{Vec2, Vec3A};

/// (name, eta, k) of the conductor presets Mitsuba names, RGB at about 650, 550 and 450 nm.
pub const PRESETS: &[(&str, [f32; 3], [f32; 3])] = &[
    ("Ag", [0.155, 0.117, 0.138], [4.283, 3.362, 2.378]),
    ("Al", [1.657, 0.880, 0.521], [9.224, 6.270, 4.837]),
    ("Au", [0.143, 0.374, 1.442], [3.983, 2.386, 1.603]),
    ("Cu", [0.200, 0.924, 1.102], [3.912, 2.452, 2.142]),
    ("Cr", [3.180, 3.180, 2.010], [3.300, 3.330, 3.040]),
    ("Hg", [2.390, 1.740, 1.170], [5.470, 4.660, 3.800]),
    ("Ni", [2.030, 1.850, 1.690], [3.830, 3.420, 3.010]),
    ("Pt", [2.380, 2.070, 1.800], [4.260, 3.710, 3.130]),
    ("W", [3.580, 3.490, 3.300], [2.800, 2.700, 2.500]),
];

/// How a conductor reflects: by the Fresnel equations of a complex index, or perfectly (F = 1,
/// Mitsuba's `material = "none"`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reflectance {
    Perfect,
    Complex { eta: Vec3A, k: Vec3A },
}

impl Reflectance {
    #[inline(always)]
    pub fn at(&self, cos_i: f32) -> Vec3A {
        match *self {
            Reflectance::Perfect => Vec3A::ONE,
            Reflectance::Complex { eta, k } => fresnel_conductor(cos_i, eta, k),
        }
    }
}

/// The reflectance of a conductor named by a preset ("none" = perfect) or given by (eta, k): the
/// message says what is wrong otherwise.
pub fn reflectance_of(
    preset: Option<&str>,
    eta: Option<[f64; 3]>,
    k: Option<[f64; 3]>,
) -> Result<Reflectance, String> {
    let v = |c: [f64; 3]| Vec3A::new(c[0] as f32, c[1] as f32, c[2] as f32);
    match (preset, eta, k) {
        (None, Some(eta), Some(k)) => {
            let ok = |c: [f64; 3], lo: f64| c.iter().all(|x| x.is_finite() && *x >= lo && *x < 1e4);
            if !ok(eta, 1e-4) || !ok(k, 0.0) {
                return Err(format!(
                    "eta must be finite and > 0, k finite and >= 0 (both below 1e4), got eta \
                     {eta:?}, k {k:?}"
                ));
            }
            Ok(Reflectance::Complex {
                eta: v(eta),
                k: v(k),
            })
        }
        (None, None, None) | (Some("none"), None, None) => Ok(Reflectance::Perfect),
        (Some(name), None, None) => PRESETS
            .iter()
            .find(|(n, ..)| *n == name)
            .map(|(_, eta, k)| Reflectance::Complex {
                eta: Vec3A::from(*eta),
                k: Vec3A::from(*k),
            })
            .ok_or_else(|| {
                let known: Vec<&str> = PRESETS.iter().map(|p| p.0).collect();
                format!(
                    "unknown conductor '{name}' (known: none, {})",
                    known.join(", ")
                )
            }),
        (Some(_), _, _) => Err("give either a preset or eta and k, not both".into()),
        _ => Err("eta and k come together".into()),
    }
}

/// Unpolarised Fresnel reflectance of a conductor of complex relative index eta + i k for light
/// arriving at cos_i (clamped to [0, 1]), per channel: the average of the s and p reflectances,
/// with a^2 + b^2 = |(eta + ik)^2 - sin^2|, a = Re sqrt((eta + ik)^2 - sin^2).
#[inline(always)]
pub fn fresnel_conductor(cos_i: f32, eta: Vec3A, k: Vec3A) -> Vec3A {
    let c = cos_i.clamp(0.0, 1.0);
    let c2 = c * c;
    let s2 = (1.0 - c2).max(0.0);
    let (eta2, k2) = (eta * eta, k * k);
    let t0 = eta2 - k2 - Vec3A::splat(s2);
    let a2b2 = (t0 * t0 + 4.0 * eta2 * k2).max(Vec3A::ZERO).sqrt();
    let a = (0.5 * (a2b2 + t0)).max(Vec3A::ZERO).sqrt();
    let t1 = a2b2 + Vec3A::splat(c2);
    let t2 = 2.0 * c * a;
    let rs = (t1 - t2) / (t1 + t2).max(Vec3A::splat(f32::MIN_POSITIVE));
    let t3 = c2 * a2b2 + Vec3A::splat(s2 * s2);
    let t4 = t2 * s2;
    let rp = rs * (t3 - t4) / (t3 + t4).max(Vec3A::splat(f32::MIN_POSITIVE));
    (0.5 * (rs + rp)).clamp(Vec3A::ZERO, Vec3A::ONE)
}

/// A smooth conductor: wi = the reflection of wo; weight = tint x F(cos_o).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmoothConductor {
    pub reflectance: Reflectance,
    pub tint: Vec3A,
}

impl SmoothConductor {
    #[inline(always)]
    pub fn sample(&self, wo: Vec3A) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        Some(BsdfSample {
            wi: Vec3A::new(-wo.x, -wo.y, wo.z),
            weight: self.tint * self.reflectance.at(wo.z),
            pdf: f32::INFINITY,
            delta: true,
            eta: 1.0,
        })
    }
}

/// A rough conductor: f = tint F(wo . h) D(h) G2(wo, wi) / (4 cos_o cos_i), GGX with `alpha`
/// (clamped to `MIN_ALPHA`), sampled by visible normals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughConductor {
    pub reflectance: Reflectance,
    pub tint: Vec3A,
    pub alpha: f32,
}

impl RoughConductor {
    #[inline(always)]
    fn alpha(&self) -> f32 {
        self.alpha.max(MIN_ALPHA)
    }

    #[inline(always)]
    pub fn eval(&self, wo: Vec3A, wi: Vec3A) -> Vec3A {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3A::ZERO;
        }
        let h = (wo + wi).normalize_or_zero();
        if h == Vec3A::ZERO {
            return Vec3A::ZERO;
        }
        let alpha = self.alpha();
        let f = self.tint * self.reflectance.at(wo.dot(h));
        f * (ggx_d(h, alpha) * ggx_g2(wo, wi, alpha) / (4.0 * wo.z * wi.z))
    }

    #[inline(always)]
    pub fn pdf(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        let h = (wo + wi).normalize_or_zero();
        if h == Vec3A::ZERO {
            return 0.0;
        }
        let alpha = self.alpha();
        ggx_g1(wo, alpha) * ggx_d(h, alpha) / (4.0 * wo.z)
    }

    #[inline(always)]
    pub fn sample(&self, wo: Vec3A, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let h = sample_visible_normal(wo, self.alpha(), u);
        if h == Vec3A::ZERO {
            return None;
        }
        let wi = reflect(wo, h);
        if wi.z <= 0.0 {
            return None;
        }
        let pdf = self.pdf(wo, wi);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        Some(BsdfSample {
            wi,
            weight: self.eval(wo, wi) * (wi.z / pdf),
            pdf,
            delta: false,
            eta: 1.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::materials::specular::fresnel_dielectric;

    #[test]
    fn conductor_fresnel_limits() {
        let (eta, k) = (
            Vec3A::new(0.143, 0.374, 1.442),
            Vec3A::new(3.983, 2.386, 1.603),
        );
        // Normal incidence: ((n - 1)^2 + k^2) / ((n + 1)^2 + k^2).
        let f0 = fresnel_conductor(1.0, eta, k);
        let want = ((eta - 1.0) * (eta - 1.0) + k * k) / ((eta + 1.0) * (eta + 1.0) + k * k);
        assert!((f0 - want).abs().max_element() < 1e-5, "{f0:?} vs {want:?}");
        // Grazing: total reflection.
        assert!(
            (fresnel_conductor(0.0, eta, k) - Vec3A::ONE)
                .abs()
                .max_element()
                < 1e-5
        );
        // k = 0 is a dielectric.
        for c in [0.05f32, 0.3, 0.7, 1.0] {
            let f = fresnel_conductor(c, Vec3A::splat(1.5), Vec3A::ZERO);
            let d = fresnel_dielectric(c, 1.5);
            assert!((f.x - d).abs() < 1e-5, "cos {c}: {} vs {d}", f.x);
        }
        // Gold's reflectance dips below F0 before rising to 1 (the p-polarised minimum) and stays
        // in [0, 1].
        for i in 0..=100 {
            let f = fresnel_conductor(i as f32 / 100.0, eta, k);
            assert!(f.min_element() >= 0.0 && f.max_element() <= 1.0);
        }
    }
}
