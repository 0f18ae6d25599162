//! Materials: chi-square of every sampling routine against its pdf, reciprocity, energy bounds,
//! the exact behaviour of the delta lobes, and MTL / TOML mapping.

use crate::common::Rng;
use glam::{Vec2, Vec3A};
use wavepath::materials::specular::{
    fresnel_dielectric, sample_dielectric, sample_mirror, sample_thin_dielectric,
    thin_dielectric_reflectance,
};
use wavepath::materials::MetallicRoughness;
use wavepath::sampling::chi2::{chi2_test_sphere, chi2_test_sphere_with, sidak_alpha, Points};
use wavepath::sampling::rng::mix64;

const ANGLES_DEG: [f32; 4] = [0.0, 30.0, 60.0, 85.0];
const ROUGHNESS: [f32; 4] = [0.05, 0.3, 0.6, 1.0];
const METALNESS: [f32; 2] = [0.0, 1.0];

fn wo_at(deg: f32) -> Vec3A {
    let t = deg.to_radians();
    Vec3A::new(t.sin(), 0.0, t.cos()).normalize()
}

fn material(roughness: f32, metalness: f32) -> MetallicRoughness {
    MetallicRoughness::new(Vec3A::new(0.9, 0.6, 0.3), roughness, metalness)
}

trait RngExt {
    fn dir(&mut self) -> Vec3A;
}

impl RngExt for Rng {
    fn dir(&mut self) -> Vec3A {
        let w = wavepath::sampling::warps::sample_cosine_hemisphere(Vec2::new(self.f(), self.f()));
        w.normalize()
    }
}

/// The lobe-choice number of a chi-square sample, derived from the hash of its two uniforms
/// (the harness hands the sampler two).
fn lobe_of(u: Vec2) -> f32 {
    (mix64((u.x.to_bits() as u64) << 32 | u.y.to_bits() as u64) >> 40) as f32 / (1u64 << 24) as f32
}

/// Runs one chi-square test per configuration, each at the Sidak-corrected level that makes the
/// whole family fail falsely with p = 0.01; prints the lowest p-value.
fn chi2_family<C: std::fmt::Debug>(
    configs: &[C],
    run: impl Fn(&C) -> wavepath::sampling::chi2::Chi2Result,
) {
    let alpha = sidak_alpha(0.01, configs.len() as u32);
    let mut worst = (1.0f64, String::new());
    for c in configs {
        let result = run(c);
        let label = format!("{c:?}: {result:?}");
        if result.p_value < worst.0 {
            worst = (result.p_value, label.clone());
        }
        assert!(result.p_value > alpha, "{label}");
    }
    println!("lowest p-value: {:?}", worst);
}

#[test]
fn metallic_roughness_sampling_passes_chi2() {
    // 4 angles x 4 roughnesses x 2 metalnesses.
    let mut configs = Vec::new();
    for &deg in &ANGLES_DEG {
        for &r in &ROUGHNESS {
            for &m in &METALNESS {
                configs.push((deg, r, m));
            }
        }
    }
    chi2_family(&configs, |&(deg, r, m)| {
        let mat = material(r, m);
        let wo = wo_at(deg);
        chi2_test_sphere(
            |u| mat.sample(wo, lobe_of(u), u).map(|s| s.wi),
            |wi| mat.pdf(wo, wi),
            1_000_000,
            101,
            (deg as u64) * 100 + (r * 10.0) as u64 + m as u64,
        )
    });
}

#[test]
fn metallic_roughness_sampling_passes_chi2_with_padded_points() {
    // The renderer's default numbers: one pixel's padded (0,2)-sequence (epochs of 2^16 samples)
    // feeds the direction, at 2 angles x 2 roughnesses x 2 metalnesses.
    let mut configs = Vec::new();
    for deg in [10.0, 70.0] {
        for r in [0.05, 0.6] {
            for m in [0.0, 1.0] {
                configs.push((deg, r, m));
            }
        }
    }
    chi2_family(&configs, |&(deg, r, m)| {
        let mat = material(r, m);
        let wo = wo_at(deg);
        chi2_test_sphere_with(
            Points::Padded((deg as u64) * 100 + (r * 10.0) as u64 + m as u64),
            |u| mat.sample(wo, lobe_of(u), u).map(|s| s.wi),
            |wi| mat.pdf(wo, wi),
            1_000_000,
            101,
        )
    });
}

#[test]
fn sample_weights_match_eval_and_pdf() {
    let mut rng = Rng(3);
    for &r in &ROUGHNESS {
        for &m in &METALNESS {
            let mat = material(r, m);
            for &deg in &ANGLES_DEG {
                let wo = wo_at(deg);
                for _ in 0..2000 {
                    let Some(s) = mat.sample(wo, rng.f(), Vec2::new(rng.f(), rng.f())) else {
                        continue;
                    };
                    let expect = mat.eval(wo, s.wi) * s.wi.z / mat.pdf(wo, s.wi);
                    assert!(
                        (s.weight - expect).abs().max_element()
                            <= 1e-4 * expect.max_element().max(1.0)
                    );
                    assert!(s.weight.is_finite() && s.pdf.is_finite() && s.pdf > 0.0 && !s.delta);
                }
            }
        }
    }
}

#[test]
fn metallic_roughness_is_reciprocal() {
    let mut rng = Rng(4);
    for &r in &ROUGHNESS {
        for &m in &[0.0, 0.5, 1.0] {
            let mat = material(r, m);
            for _ in 0..10_000 {
                let (a, b) = (rng.dir(), rng.dir());
                let (f_ab, f_ba) = (mat.eval(a, b), mat.eval(b, a));
                assert!(
                    (f_ab - f_ba).abs().max_element() <= 1e-5 * f_ab.max_element().max(1e-3),
                    "{f_ab} vs {f_ba}"
                );
            }
        }
    }
}

#[test]
fn directional_albedo_never_exceeds_one() {
    // E[weight] = directional albedo. 2e5 samples; the bound allows 1% plus 5 standard errors.
    let mut rng = Rng(5);
    for &r in &ROUGHNESS {
        for &m in &[0.0, 0.5, 1.0] {
            let mat = MetallicRoughness::new(Vec3A::ONE, r, m);
            for &deg in &ANGLES_DEG {
                let wo = wo_at(deg);
                let n = 200_000;
                let (mut sum, mut sum2) = (0.0f64, 0.0f64);
                for _ in 0..n {
                    let w = mat
                        .sample(wo, rng.f(), Vec2::new(rng.f(), rng.f()))
                        .map_or(0.0, |s| s.weight.max_element() as f64);
                    sum += w;
                    sum2 += w * w;
                }
                let mean = sum / n as f64;
                let se = ((sum2 / n as f64 - mean * mean).max(0.0) / n as f64).sqrt();
                assert!(
                    mean <= 1.01 + 5.0 * se,
                    "albedo {mean} (se {se}) at roughness {r}, metalness {m}, {deg} deg"
                );
                // Single-scattering GGX loses energy at high roughness and grazing angles, but
                // never all of it.
                assert!(
                    mean > 0.1,
                    "implausibly dark: {mean} at roughness {r}, metalness {m}, {deg} deg"
                );
            }
        }
    }
}

#[test]
fn white_mirror_and_glass_conserve_energy_exactly() {
    let mut rng = Rng(6);
    for &deg in &ANGLES_DEG {
        let wo = wo_at(deg);
        let s = sample_mirror(Vec3A::ONE, wo).unwrap();
        assert_eq!(s.weight, Vec3A::ONE);
        assert!((s.wi - Vec3A::new(-wo.x, -wo.y, wo.z)).length() < 1e-6 && s.delta);
        for eta in [1.5f32, 1.0 / 1.5, 1.33] {
            // Reflection frequency = F within binomial error (5 sigma on 1e5 draws), and the
            // importance-carrying throughput weight x eta^2 (for refraction) is exactly 1.
            let f = fresnel_dielectric(wo.z, eta) as f64;
            let n = 100_000;
            let mut reflected = 0;
            for _ in 0..n {
                let s = sample_dielectric(eta, wo, rng.f()).unwrap();
                let energy = s.weight.x * s.eta * s.eta;
                assert!((energy - 1.0).abs() < 1e-5, "energy {energy}");
                if s.wi.z > 0.0 {
                    reflected += 1;
                } else {
                    // Snell: eta sin(theta_t) = sin(theta_i), and the tangent direction flips.
                    let sin_i = (1.0 - wo.z * wo.z).sqrt();
                    let sin_t = (1.0 - s.wi.z * s.wi.z).sqrt();
                    assert!(
                        (eta * sin_t - sin_i).abs() < 1e-4,
                        "snell {eta} {sin_i} {sin_t}"
                    );
                    assert!(s.wi.x * wo.x <= 0.0 && (s.wi.length() - 1.0).abs() < 1e-5);
                }
            }
            let freq = reflected as f64 / n as f64;
            let sigma = (f * (1.0 - f) / n as f64).sqrt().max(1e-4);
            assert!(
                (freq - f).abs() < 5.0 * sigma,
                "eta {eta}, {deg} deg: reflected {freq} vs F {f}"
            );
        }
    }
    // Total internal reflection from inside glass beyond the critical angle (41.8 deg).
    assert_eq!(fresnel_dielectric(wo_at(60.0).z, 1.0 / 1.5), 1.0);
    assert!(
        sample_dielectric(1.0 / 1.5, wo_at(60.0), 0.999)
            .unwrap()
            .wi
            .z
            > 0.0
    );
}

#[test]
fn thin_sheet_reflects_2r_over_1_plus_r_and_passes_the_rest_straight_through() {
    // A sheet reflects more than one surface (the inner bounces add up) but never more than 1,
    // and at normal incidence of glass: R = 0.04, 2R / (1 + R) = 0.0769.
    let r0 = thin_dielectric_reflectance(1.0, 1.5);
    assert!((r0 - 0.08 / 1.04).abs() < 1e-5, "{r0}");
    let mut rng = Rng(8);
    for &deg in &ANGLES_DEG {
        let wo = wo_at(deg);
        let r = thin_dielectric_reflectance(wo.z, 1.5) as f64;
        assert!(r >= fresnel_dielectric(wo.z, 1.5) as f64 && r <= 1.0);
        let n = 100_000;
        let mut reflected = 0;
        for _ in 0..n {
            let s = sample_thin_dielectric(1.5, wo, rng.f()).unwrap();
            assert_eq!((s.weight, s.eta, s.delta), (Vec3A::ONE, 1.0, true));
            if s.wi.z > 0.0 {
                reflected += 1;
                assert!((s.wi - Vec3A::new(-wo.x, -wo.y, wo.z)).length() < 1e-6);
            } else {
                assert_eq!(s.wi, -wo);
            }
        }
        // 5 sigma binomial bound: a false failure about once in 1.7 million runs per angle.
        let freq = reflected as f64 / n as f64;
        let sigma = (r * (1.0 - r) / n as f64).sqrt().max(1e-4);
        assert!((freq - r).abs() < 5.0 * sigma, "{deg} deg: {freq} vs {r}");
    }
}

#[test]
fn edge_inputs_give_finite_samples() {
    let one = 1.0 - f32::EPSILON / 2.0;
    let us = [
        Vec2::ZERO,
        Vec2::ONE,
        Vec2::new(one, one),
        Vec2::new(0.0, one),
        Vec2::new(one, 0.0),
    ];
    for &r in &[0.0f32, 0.05, 1.0] {
        for &m in &METALNESS {
            let mat = material(r, m);
            for &deg in &[0.0f32, 89.9] {
                for u in us {
                    for lobe in [0.0, one] {
                        if let Some(s) = mat.sample(wo_at(deg), lobe, u) {
                            assert!(
                                s.wi.is_finite()
                                    && s.weight.is_finite()
                                    && s.pdf.is_finite()
                                    && s.pdf > 0.0,
                                "{s:?}"
                            );
                        }
                    }
                }
            }
        }
    }
}

mod rough_glass {
    use super::*;
    use wavepath::materials::RoughDielectricBsdf;

    const ETAS: [f32; 2] = [1.5, 1.0 / 1.5];

    fn rough_glass(eta: f32, roughness: f32) -> RoughDielectricBsdf {
        RoughDielectricBsdf {
            eta,
            microfacet: wavepath::materials::Microfacet::ggx(roughness * roughness),
        }
    }
    const ROUGH: [f32; 3] = [0.1, 0.3, 0.7];

    #[test]
    fn rough_dielectric_sampling_passes_chi2_on_the_whole_sphere() {
        // 4 angles x 3 roughnesses x 2 sides (entering, leaving); reflection and refraction
        // share one histogram over the sphere.
        let mut configs = Vec::new();
        for &deg in &ANGLES_DEG {
            for &r in &ROUGH {
                for &eta in &ETAS {
                    configs.push((deg, r, eta));
                }
            }
        }
        chi2_family(&configs, |&(deg, r, eta)| {
            let b = rough_glass(eta, r);
            let wo = wo_at(deg);
            chi2_test_sphere(
                |u| b.sample(wo, lobe_of(u), u).map(|s| s.wi),
                |wi| b.pdf(wo, wi),
                1_000_000,
                101,
                (deg as u64) * 1000 + (r * 10.0) as u64 + (eta * 100.0) as u64,
            )
        });
    }

    #[test]
    fn rough_dielectric_weights_match_eval_and_energy_is_bounded() {
        let mut rng = Rng(11);
        for &r in &ROUGH {
            for &eta in &ETAS {
                let b = rough_glass(eta, r);
                for &deg in &ANGLES_DEG {
                    let wo = wo_at(deg);
                    // Energy in importance units: refracted weights times eta^2 undo the radiance
                    // scaling. A microfacet surface loses some to masking, never gains.
                    let (mut sum, mut sum2, n) = (0.0f64, 0.0f64, 200_000);
                    let mut transmitted = 0;
                    for _ in 0..n {
                        let Some(s) = b.sample(wo, rng.f(), Vec2::new(rng.f(), rng.f())) else {
                            continue;
                        };
                        let expect = b.eval(wo, s.wi) * s.wi.z.abs() / b.pdf(wo, s.wi);
                        assert!(
                            (s.weight - expect).abs().max_element()
                                <= 1e-3 * expect.max_element().max(1.0),
                            "{:?} vs {expect}",
                            s.weight
                        );
                        assert!(!s.delta && s.pdf > 0.0 && s.weight.is_finite());
                        let e = if s.wi.z < 0.0 {
                            transmitted += 1;
                            assert_eq!(s.eta, eta);
                            s.weight.x as f64 * (eta * eta) as f64
                        } else {
                            s.weight.x as f64
                        };
                        sum += e;
                        sum2 += e * e;
                    }
                    let mean = sum / n as f64;
                    let se = ((sum2 / n as f64 - mean * mean) / n as f64).sqrt();
                    // 5 sigma: a false failure in about 1 of 3.5 million runs per case.
                    assert!(
                        mean <= 1.0 + 5.0 * se + 1e-6,
                        "r {r} eta {eta} {deg} deg: energy {mean}"
                    );
                    let floor = if r <= 0.3 { 0.85 } else { 0.6 };
                    assert!(
                        mean > floor,
                        "r {r} eta {eta} {deg} deg: energy {mean} too low"
                    );
                    if eta > 1.0 && deg <= 60.0 {
                        assert!(transmitted > n / 2, "entering glass mostly refracts");
                    }
                }
            }
        }
    }

    #[test]
    fn nearly_smooth_rough_glass_matches_the_fresnel_split() {
        // At roughness 0.01 the reflected fraction approaches F(cos theta) of the smooth interface.
        let mut rng = Rng(12);
        let b = rough_glass(1.5, 0.01);
        for &deg in &[0.0f32, 60.0] {
            let wo = wo_at(deg);
            let n = 100_000;
            let mut reflected = 0;
            for _ in 0..n {
                if let Some(s) = b.sample(wo, rng.f(), Vec2::new(rng.f(), rng.f())) {
                    reflected += (s.wi.z > 0.0) as u32;
                }
            }
            let f = fresnel_dielectric(wo.z, 1.5) as f64;
            let freq = reflected as f64 / n as f64;
            assert!((freq - f).abs() < 0.01, "{deg} deg: {freq} vs {f}");
        }
    }
}

mod conductors {
    //! The conductor BSDFs: exact Fresnel of a complex index (smooth and GGX-rough).
    use super::*;
    use wavepath::materials::conductor::PRESETS;
    use wavepath::materials::{Reflectance, RoughConductor, SmoothConductor};

    fn gold() -> Reflectance {
        let (_, eta, k) = PRESETS.iter().find(|p| p.0 == "Au").unwrap();
        Reflectance::Complex {
            eta: Vec3A::from(*eta),
            k: Vec3A::from(*k),
        }
    }

    fn rough(alpha: f32, reflectance: Reflectance) -> RoughConductor {
        RoughConductor {
            reflectance,
            tint: Vec3A::new(1.0, 0.9, 0.8),
            microfacet: wavepath::materials::Microfacet::ggx(alpha),
        }
    }

    const ALPHAS: [f32; 3] = [0.01, 0.1, 0.5];

    #[test]
    fn rough_conductor_sampling_passes_chi2() {
        let mut configs = Vec::new();
        for &deg in &ANGLES_DEG {
            for &a in &ALPHAS {
                configs.push((deg, a));
            }
        }
        chi2_family(&configs, |&(deg, a)| {
            let mat = rough(a, gold());
            let wo = wo_at(deg);
            chi2_test_sphere(
                |u| mat.sample(wo, u).map(|s| s.wi),
                |wi| mat.pdf(wo, wi),
                1_000_000,
                101,
                700 + deg as u64 * 10 + (a * 100.0) as u64,
            )
        });
    }

    #[test]
    fn weights_reciprocity_and_energy() {
        let mut rng = Rng(21);
        for &a in &ALPHAS {
            for refl in [gold(), Reflectance::Perfect] {
                let mat = rough(a, refl);
                // weight = f cos / pdf.
                for &deg in &ANGLES_DEG {
                    let wo = wo_at(deg);
                    for _ in 0..2000 {
                        let Some(s) = mat.sample(wo, rng.u2()) else {
                            continue;
                        };
                        let expect = mat.eval(wo, s.wi) * s.wi.z / mat.pdf(wo, s.wi);
                        assert!(
                            (s.weight - expect).abs().max_element()
                                <= 1e-4 * expect.max_element().max(1.0)
                        );
                    }
                }
                // Reciprocity.
                for _ in 0..5000 {
                    let (x, y) = (rng.dir(), rng.dir());
                    let (f_xy, f_yx) = (mat.eval(x, y), mat.eval(y, x));
                    assert!(
                        (f_xy - f_yx).abs().max_element() <= 1e-5 * f_xy.max_element().max(1e-3),
                        "{f_xy} vs {f_yx}"
                    );
                }
                // Directional albedo <= 1 (perfect reflectance, white tint: the masking loss
                // only). 2e5 samples; 1% plus 5 standard errors.
                let white = RoughConductor {
                    tint: Vec3A::ONE,
                    ..mat
                };
                for &deg in &ANGLES_DEG {
                    let wo = wo_at(deg);
                    let n = 200_000;
                    let (mut sum, mut sum2) = (0.0f64, 0.0f64);
                    for _ in 0..n {
                        let w = white
                            .sample(wo, rng.u2())
                            .map_or(0.0, |s| s.weight.max_element() as f64);
                        sum += w;
                        sum2 += w * w;
                    }
                    let mean = sum / n as f64;
                    let se = ((sum2 / n as f64 - mean * mean).max(0.0) / n as f64).sqrt();
                    assert!(
                        mean <= 1.01 + 5.0 * se,
                        "alpha {a}, {deg} deg: albedo {mean}"
                    );
                }
            }
        }
    }

    #[test]
    fn conductors_match_mitsuba() {
        // tests/xml/conductors.xml: smooth gold (preset Au), rough copper (eta, k; GGX alpha 0.3)
        // and a tinted rough perfect reflector. Against Mitsuba 3.9.1's 65,536-spp image, 1024 spp
        // of wavepath (seeds 5, 6, 7) measure relMSE 1.28e-3..1.36e-3, mean ratios within 0.15%,
        // 8x8-block differences at most 0.022. (The F0-and-Schlick approximation these replaced:
        // block difference 0.030.) Fixed seed; the bounds leave 1.5x margins.
        crate::common::assert_matches_mitsuba(
            "tests/xml/conductors.xml",
            "tests/xml/conductors-mitsuba.exr",
            (1024, 5, 0),
            (2e-3, 0.01, 0.035),
        );
    }

    #[test]
    fn smooth_conductor_reflects_by_the_fresnel_of_its_index() {
        let mat = SmoothConductor {
            reflectance: gold(),
            tint: Vec3A::ONE,
        };
        for &deg in &ANGLES_DEG {
            let wo = wo_at(deg);
            let s = mat.sample(wo).unwrap();
            assert!(s.delta && s.pdf.is_infinite());
            assert_eq!(s.wi, Vec3A::new(-wo.x, -wo.y, wo.z));
            let Reflectance::Complex { eta, k } = gold() else {
                unreachable!()
            };
            let f = wavepath::materials::conductor::fresnel_conductor(wo.z, eta, k);
            assert_eq!(s.weight, f);
        }
        // Gold at normal incidence: red reflects far more than blue.
        let s = mat.sample(Vec3A::Z).unwrap();
        assert!(s.weight.x > 0.9 && s.weight.z < 0.45, "{:?}", s.weight);
    }
}

mod microfacets {
    //! Beckmann and anisotropic roughness in every microfacet BSDF: chi-square of the sampled
    //! directions (wo at several azimuths, since anisotropic lobes are not symmetric about the
    //! plane of incidence), weight = f cos / pdf, reciprocity and energy, and that alpha_x and
    //! alpha_y stretch the lobe along the frame's s and t axes.
    use super::*;
    use wavepath::materials::{
        Bsdf, Distribution, Microfacet, PlasticBsdf, Reflectance, RoughConductor,
        RoughDielectricBsdf,
    };

    fn microfacets() -> Vec<Microfacet> {
        vec![
            Microfacet::new(Distribution::Beckmann, 0.01, 0.01),
            Microfacet::new(Distribution::Beckmann, 0.2, 0.2),
            Microfacet::new(Distribution::Beckmann, 0.7, 0.7),
            Microfacet::new(Distribution::Ggx, 0.05, 0.4),
            Microfacet::new(Distribution::Beckmann, 0.4, 0.05),
        ]
    }

    /// wo at `deg` from the normal and 40 degrees of azimuth from the s axis.
    fn wo_tilted(deg: f32) -> Vec3A {
        let (t, p) = (deg.to_radians(), 40f32.to_radians());
        Vec3A::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()).normalize()
    }

    fn conductor(m: Microfacet) -> RoughConductor {
        RoughConductor {
            reflectance: Reflectance::Complex {
                eta: Vec3A::new(0.2, 0.92, 1.1),
                k: Vec3A::new(3.9, 2.45, 2.14),
            },
            tint: Vec3A::ONE,
            microfacet: m,
        }
    }

    fn metallic_roughness(m: Microfacet) -> MetallicRoughness {
        MetallicRoughness {
            albedo: Vec3A::new(0.9, 0.6, 0.3),
            metalness: 0.0,
            microfacet: m,
        }
    }

    fn plastic(m: Microfacet) -> PlasticBsdf {
        PlasticBsdf::new(
            1.49,
            m,
            Vec3A::new(0.7, 0.3, 0.2),
            Vec3A::ONE,
            false,
            wavepath::materials::plastic::InternalReflectance::Integral,
        )
    }

    fn glass(eta: f32, m: Microfacet) -> RoughDielectricBsdf {
        RoughDielectricBsdf { eta, microfacet: m }
    }

    fn chi2_of<B: Bsdf>(b: &B, deg: f32, seed: u64) -> wavepath::sampling::chi2::Chi2Result {
        let wo = wo_tilted(deg);
        chi2_test_sphere(
            |u| b.sample(wo, lobe_of(u), u).map(|s| s.wi),
            |wi| b.pdf(wo, wi),
            1_000_000,
            101,
            seed,
        )
    }

    #[test]
    fn every_microfacet_bsdf_passes_chi2_with_beckmann_and_anisotropic_roughness() {
        // 5 distributions x 3 angles x 4 BSDFs (conductor, metallic-roughness, glass entering
        // and leaving), and the coated plastic with the isotropic ones and GGX; GGX's isotropic
        // cases of the others are tested above.
        let mut configs = Vec::new();
        for (i, m) in microfacets().into_iter().enumerate() {
            for deg in [0.0, 50.0, 85.0] {
                for bsdf in 0..4 {
                    configs.push((i, m, deg, bsdf));
                }
                if m.alpha_x == m.alpha_y {
                    configs.push((i, m, deg, 4));
                }
            }
        }
        for deg in [0.0, 50.0, 85.0] {
            configs.push((9, Microfacet::ggx(0.2), deg, 4));
        }
        chi2_family(&configs, |&(i, m, deg, bsdf)| {
            let seed = 9000 + i as u64 * 1000 + deg as u64 * 10 + bsdf;
            match bsdf {
                0 => chi2_of(&conductor(m), deg, seed),
                1 => chi2_of(&metallic_roughness(m), deg, seed),
                2 => chi2_of(&glass(1.5, m), deg, seed),
                3 => chi2_of(&glass(1.0 / 1.5, m), deg, seed),
                _ => chi2_of(&plastic(m), deg, seed),
            }
        });
    }

    /// weight = f |cos| / pdf on 2,000 samples, reciprocity on 5,000 pairs (reflection only for
    /// glass, whose transmission is reciprocal in importance, not radiance), and energy <= 1 (in
    /// importance units: refracted weights times eta^2) on 2e5 samples, 5 standard errors.
    fn check<B: Bsdf>(b: &B, label: &str, rng: &mut Rng) {
        for &deg in &ANGLES_DEG {
            let wo = wo_tilted(deg);
            let n = 200_000;
            let (mut sum, mut sum2) = (0.0f64, 0.0f64);
            for i in 0..n {
                let Some(s) = b.sample(wo, rng.f(), rng.u2()) else {
                    continue;
                };
                assert!(s.weight.is_finite() && s.pdf > 0.0 && s.pdf.is_finite() && !s.delta);
                if i < 2000 {
                    let expect = b.eval(wo, s.wi) * s.wi.z.abs() / b.pdf(wo, s.wi);
                    assert!(
                        (s.weight - expect).abs().max_element()
                            <= 1e-3 * expect.max_element().max(1.0),
                        "{label}, {deg} deg: weight {} vs {expect}",
                        s.weight
                    );
                }
                let w = s.weight.max_element() as f64
                    * if s.wi.z < 0.0 {
                        (s.eta * s.eta) as f64
                    } else {
                        1.0
                    };
                sum += w;
                sum2 += w * w;
            }
            let mean = sum / n as f64;
            let se = ((sum2 / n as f64 - mean * mean).max(0.0) / n as f64).sqrt();
            assert!(
                mean <= 1.0 + 5.0 * se + 1e-6,
                "{label}, {deg} deg: energy {mean}"
            );
            assert!(mean > 0.2, "{label}, {deg} deg: implausibly dark, {mean}");
        }
        for _ in 0..5000 {
            let (x, y) = (rng.dir(), rng.dir());
            let (f_xy, f_yx) = (b.eval(x, y), b.eval(y, x));
            assert!(
                (f_xy - f_yx).abs().max_element() <= 1e-4 * f_xy.max_element().max(1e-3),
                "{label}: {f_xy} vs {f_yx}"
            );
        }
    }

    #[test]
    fn weights_reciprocity_and_energy() {
        let mut rng = Rng(41);
        for m in microfacets() {
            check(&conductor(m), &format!("conductor {m:?}"), &mut rng);
            check(
                &metallic_roughness(m),
                &format!("metallic-roughness {m:?}"),
                &mut rng,
            );
            check(&glass(1.5, m), &format!("glass {m:?}"), &mut rng);
        }
        for m in [
            Microfacet::ggx(wavepath::materials::microfacet::MIN_ALPHA),
            Microfacet::ggx(0.2),
            Microfacet::new(Distribution::Beckmann, 0.5, 0.5),
        ] {
            check(&plastic(m), &format!("plastic {m:?}"), &mut rng);
        }
    }

    #[test]
    fn alpha_x_and_alpha_y_stretch_the_lobe_along_s_and_t() {
        // At normal incidence visible normals follow D cos, whose slopes scale exactly with
        // (alpha_x, alpha_y): the median |slope| along t is 8 times that along s for alphas
        // (0.05, 0.4), and the other way round when swapped. 20,000 samples put each median
        // within about 2% (GGX's slopes are heavy-tailed, so medians, not means).
        for dist in [Distribution::Ggx, Distribution::Beckmann] {
            let mut rng = Rng(42);
            let mut medians = |m: Microfacet| {
                let (mut xs, mut ys): (Vec<f32>, Vec<f32>) = (0..20_000)
                    .map(|_| {
                        let h = m.sample_visible_normal(Vec3A::Z, rng.u2());
                        ((h.x / h.z).abs(), (h.y / h.z).abs())
                    })
                    .unzip();
                xs.sort_by(f32::total_cmp);
                ys.sort_by(f32::total_cmp);
                (xs[xs.len() / 2], ys[ys.len() / 2])
            };
            let (x, y) = medians(Microfacet::new(dist, 0.05, 0.4));
            assert!(
                (y / x - 8.0).abs() < 0.6,
                "{dist:?}: median slopes x {x}, y {y}"
            );
            let (x, y) = medians(Microfacet::new(dist, 0.4, 0.05));
            assert!(
                (x / y - 8.0).abs() < 0.6,
                "{dist:?}: median slopes x {x}, y {y}"
            );
        }
    }

    #[test]
    fn microfacets_match_mitsuba() {
        // tests/xml/microfacets.xml: an anisotropic Beckmann silver floor (preset Ag), a Beckmann
        // copper sphere and Beckmann rough glass, lit by a point light. Against Mitsuba 3.9.1's
        // 65,536-spp image, 1024 spp of wavepath (seeds 5, 6, 7) measure relMSE 4.1e-3..4.5e-3,
        // mean ratios within 0.45%, 8x8-block differences at most 0.037..0.039. It found two
        // faults: light was sampled only above the surface, so the point light was missing
        // through the rough glass (block difference 0.091..0.095, which fails the bound), and the
        // silver preset held (eta, k) at 650/550/450 nm, not Mitsuba's RGB values (mean ratios
        // 0.990..0.9965 red, 1.0035..1.007 blue). Fixed seed; the bounds leave about 1.5x margins.
        crate::common::assert_matches_mitsuba(
            "tests/xml/microfacets.xml",
            "tests/xml/microfacets-mitsuba.exr",
            (1024, 5, 0),
            (6.5e-3, 0.0045 * 1.5, 0.06),
        );
    }

    #[test]
    fn plastics_match_mitsuba() {
        // tests/xml/plastics.xml: a smooth plastic, a rough GGX one (alpha 0.2) and a rough
        // Beckmann one (alpha 0.1) under a point light. The point light reaches the floor through
        // the glossy spheres only along rare paths, so a 1024-spp render carries a few fireflies
        // at most seeds: with them, 15 of 40 renders (seeds 5-8 and 20-35 of the padded sampler,
        // and of a variant with a 32-bit pair hash) failed bounds that a lucky seed had met. The 4
        // pixels farthest from Mitsuba's (0.13% of 3072) are therefore compared as equal; the
        // rest, over those 40 renders, measure relMSE at most 5.7e-5, mean ratios within 0.14%
        // and 8x8-block differences at most 0.028 (the rough GGX sphere's 2%: Mitsuba's
        // separable masking), none near the bounds (0 of 40 fail). Against Mitsuba 3.9.1's
        // 65,536-spp image. The metallic-roughness stand-in this replaced (Schlick F0 0.04,
        // smooth-coating albedo) was 5-13% bright on the rough sphere.
        crate::common::assert_matches_mitsuba(
            "tests/xml/plastics.xml",
            "tests/xml/plastics-mitsuba.exr",
            (1024, 5, 4),
            (1.5e-4, 0.004, 0.042),
        );
    }

    #[test]
    fn beckmann_has_shorter_tails_than_ggx_at_the_same_alpha() {
        // Fraction of visible normals more than 4 alpha (in slope) from the normal, at normal
        // incidence, alpha 0.1: Beckmann's Gaussian slopes leave exp(-16) = 1e-7 there, GGX's
        // Cauchy-like slopes 1 / (1 + 16) = 6%.
        let mut rng = Rng(43);
        for (dist, lo, hi) in [
            (Distribution::Beckmann, 0.0, 1e-4),
            (Distribution::Ggx, 0.04, 0.08),
        ] {
            let m = Microfacet::new(dist, 0.1, 0.1);
            let n = 100_000;
            let far = (0..n)
                .filter(|_| {
                    let h = m.sample_visible_normal(Vec3A::Z, rng.u2());
                    (h.x * h.x + h.y * h.y).sqrt() / h.z > 0.4
                })
                .count();
            let frac = far as f64 / n as f64;
            assert!(frac >= lo && frac <= hi, "{dist:?}: {frac}");
        }
    }
}
