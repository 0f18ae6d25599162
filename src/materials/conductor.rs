//! Conductors with a complex index of refraction eta + i k per RGB channel: the exact unpolarised
//! Fresnel reflectance of a metal, for a smooth surface (a delta reflection) or a rough one (a
//! `Microfacet` distribution, GGX or Beckmann, sampled by visible normals). `tint` multiplies the
//! reflectance (Mitsuba's `specular_reflectance`). Named metals: `PRESETS`. Local-frame
//! contracts: see `materials`.

use super::microfacet::Microfacet;
use super::BsdfSample;
use glam::{Vec2, Vec3A};

/// (name, eta, k) of the named conductors, RGB. Mitsuba 3's names carry the values its RGB
/// variants use (the measured spectra reduced to sRGB; read from Mitsuba 3.9.1 with `mi.traverse`
/// on a `conductor` of that `material`), so an XML scene naming one renders the same metal in
/// both. "Ni" and "Pt" are wavepath's own (not Mitsuba names): measured (eta, k) at about 650,
/// 550 and 450 nm.
pub const PRESETS: &[(&str, [f32; 3], [f32; 3])] = &[
    ("a-C", [2.9440, 2.2271, 1.9682], [0.8875, 0.7993, 0.8153]),
    ("Ag", [0.1553, 0.1167, 0.1384], [4.8284, 3.1222, 2.1469]),
    ("Al", [1.6575, 0.8804, 0.5212], [9.2238, 6.2695, 4.8370]),
    ("AlAs", [3.6053, 3.2329, 2.2163], [0.0007, 0.0000, 0.0075]),
    (
        "AlAs_palik",
        [3.6053, 3.2329, 2.2163],
        [0.0007, 0.0000, 0.0075],
    ),
    ("AlSb", [0.0000, 4.1394, 4.6693], [0.0000, 0.0940, 1.3006]),
    ("Au", [0.1430, 0.3753, 1.4420], [3.9830, 2.3856, 1.6034]),
    ("Be", [4.1850, 3.1850, 2.7841], [3.8355, 3.0101, 2.8690]),
    ("Cr", [4.3697, 2.9165, 1.6549], [5.2065, 4.2313, 3.7547]),
    ("CsI", [2.1449, 1.7023, 1.6624], [0.0000, 0.0000, 0.0000]),
    ("Cu", [0.2010, 0.9237, 1.1022], [3.9133, 2.4530, 2.1421]),
    ("Cu2O", [3.5518, 2.9499, 2.7519], [0.1142, 0.1939, 0.6061]),
    ("CuO", [3.2475, 2.4478, 2.2102], [0.5211, 0.5700, 0.7222]),
    ("d-C", [2.7087, 2.3188, 2.2289], [0.0000, 0.0000, 0.0000]),
    ("Hg", [2.3989, 1.4400, 0.9096], [6.3276, 4.3719, 3.4218]),
    ("HgTe", [4.7790, 3.2312, 2.6599], [1.6316, 1.5808, 1.7293]),
    ("Ir", [3.0863, 2.0822, 1.6179], [5.5922, 4.0671, 3.2673]),
    ("K", [0.0640, 0.0464, 0.0382], [2.1042, 1.3489, 0.9131]),
    ("Li", [0.2658, 0.1956, 0.2209], [3.5402, 2.3111, 1.6686]),
    ("MgO", [2.0896, 1.6507, 1.5949], [0.0000, 0.0000, 0.0000]),
    ("Mo", [4.4840, 3.5251, 2.7763], [4.1114, 3.4208, 3.1506]),
    (
        "Na_palik",
        [0.0603, 0.0561, 0.0620],
        [3.1793, 2.1125, 1.5790],
    ),
    ("Nb", [3.4201, 2.7901, 2.3956], [3.4414, 2.7377, 2.5797]),
    (
        "Ni_palik",
        [2.3673, 1.6634, 1.4671],
        [4.4988, 3.0502, 2.3454],
    ),
    ("Rh", [2.5858, 1.8602, 1.5543], [6.7823, 4.7030, 3.9761]),
    ("Se", [4.0583, 2.8429, 2.8209], [0.7540, 0.6384, 0.5218]),
    ("SiC", [3.1723, 2.5260, 2.4794], [0.0000, 0.0000, 0.0000]),
    ("SnTe", [4.5242, 1.9816, 1.2816], [0.0000, 0.0000, 0.0000]),
    ("Ta", [2.0627, 2.3929, 2.6279], [2.4084, 1.7415, 1.9470]),
    ("Te", [7.3902, 4.4821, 2.6371], [3.2560, 3.5271, 3.2921]),
    ("ThF4", [1.8307, 1.4422, 1.3876], [0.0000, 0.0000, 0.0000]),
    ("TiC", [3.7005, 2.8374, 2.5823], [3.2656, 2.3516, 2.1728]),
    ("TiN", [1.6484, 1.1505, 1.3798], [3.3683, 1.9435, 1.1021]),
    ("TiO2", [3.4566, 2.8017, 2.9052], [0.0001, 0.0000, 0.0007]),
    ("VC", [3.6576, 2.7527, 2.5327], [3.0683, 2.1987, 1.9632]),
    ("VN", [2.8656, 2.1192, 1.9401], [3.0322, 2.0561, 1.6163]),
    ("W", [4.3708, 3.3002, 2.9984], [3.5006, 2.6049, 2.2732]),
    ("Ni", [2.030, 1.850, 1.690], [3.830, 3.420, 3.010]),
    ("Pt", [2.380, 2.070, 1.800], [4.260, 3.710, 3.130]),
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

/// A rough conductor: f = tint F(wo . h) D(h) G2(wo, wi) / (4 cos_o cos_i), sampled by visible
/// normals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughConductor {
    pub reflectance: Reflectance,
    pub tint: Vec3A,
    pub microfacet: Microfacet,
}

impl RoughConductor {
    #[inline(always)]
    pub fn eval(&self, wo: Vec3A, wi: Vec3A) -> Vec3A {
        let Some(h) = Microfacet::reflection_half_vector(wo, wi) else {
            return Vec3A::ZERO;
        };
        let m = &self.microfacet;
        let f = self.tint * self.reflectance.at(wo.dot(h));
        f * m.reflection(wo, wi, h)
    }

    #[inline(always)]
    pub fn pdf(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        let Some(h) = Microfacet::reflection_half_vector(wo, wi) else {
            return 0.0;
        };
        let m = &self.microfacet;
        m.reflection_pdf(wo, h)
    }

    #[inline(always)]
    pub fn sample(&self, wo: Vec3A, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = self.microfacet.sample_reflection(wo, u)?;
        super::reflection_sample(self, wo, wi)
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
