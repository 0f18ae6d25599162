//! Microfacet distributions: GGX (Trowbridge-Reitz) and Beckmann, each with anisotropic roughness
//! (alpha_x along the shading frame's s axis, alpha_y along t), height-correlated Smith masking
//! G2 = 1 / (1 + Lambda(wo) + Lambda(wi)), and exact visible-normal sampling: GGX by spherical
//! caps (Dupuy & Benyoub 2023), Beckmann by inverting the visible-slope CDF (Heitz & d'Eon 2014)
//! with a safeguarded Newton solve. Local frame: +z is the normal. Both distributions reduce to
//! the isotropic alpha-1 configuration by stretching directions by (alpha_x, alpha_y).

use glam::{Vec2, Vec3A};
use std::f32::consts::PI;

/// Smallest alpha used; below it the lobe is narrower than f32 direction precision.
pub const MIN_ALPHA: f32 = 1e-3;

const INV_SQRT_PI: f32 = 0.564_189_6;
const SQRT_PI: f32 = 1.772_453_9;

/// The shape of the micro-normal distribution.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Distribution {
    /// Trowbridge-Reitz: long tails (the default, and the metallic-roughness model's).
    #[default]
    Ggx,
    /// Gaussian slopes: shorter tails, a tighter highlight at the same alpha (Mitsuba's default).
    Beckmann,
}

impl Distribution {
    pub fn name(self) -> &'static str {
        match self {
            Distribution::Ggx => "ggx",
            Distribution::Beckmann => "beckmann",
        }
    }

    pub fn from_name(name: &str) -> Option<Distribution> {
        match name {
            "ggx" => Some(Distribution::Ggx),
            "beckmann" => Some(Distribution::Beckmann),
            _ => None,
        }
    }
}

/// A microfacet distribution with its roughness, alphas clamped to `MIN_ALPHA`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Microfacet {
    pub distribution: Distribution,
    pub alpha_x: f32,
    pub alpha_y: f32,
}

impl Microfacet {
    pub fn new(distribution: Distribution, alpha_x: f32, alpha_y: f32) -> Self {
        Microfacet {
            distribution,
            alpha_x: alpha_x.max(MIN_ALPHA),
            alpha_y: alpha_y.max(MIN_ALPHA),
        }
    }

    /// Isotropic GGX with roughness alpha.
    pub fn ggx(alpha: f32) -> Self {
        Microfacet::new(Distribution::Ggx, alpha, alpha)
    }

    /// D(h): density of micro-normals per unit solid angle; D(h) cos(theta_h) integrates to 1.
    #[inline(always)]
    pub fn d(&self, h: Vec3A) -> f32 {
        if h.z <= 0.0 {
            return 0.0;
        }
        let (sx, sy) = (h.x / self.alpha_x, h.y / self.alpha_y);
        let norm = PI * self.alpha_x * self.alpha_y;
        match self.distribution {
            Distribution::Ggx => {
                // A sum of squares, not the textbook cos^2 (a^2 - 1) + 1, which cancels
                // catastrophically in f32 near the peak (D was 1.3% high at alpha = 0.0025).
                let d = sx * sx + sy * sy + h.z * h.z;
                1.0 / (norm * d * d)
            }
            Distribution::Beckmann => {
                let c2 = h.z * h.z;
                let c4 = c2 * c2;
                if c4 == 0.0 {
                    return 0.0;
                }
                (-(sx * sx + sy * sy) / c2).exp() / (norm * c4)
            }
        }
    }

    /// Smith Lambda(w).
    #[inline(always)]
    pub fn lambda(&self, w: Vec3A) -> f32 {
        let c2 = w.z * w.z;
        if c2 <= 0.0 {
            return f32::INFINITY;
        }
        // alpha(phi)^2 tan^2(theta): the squared tangent of w in the stretched configuration.
        let (x, y) = (w.x * self.alpha_x, w.y * self.alpha_y);
        let t2 = (x * x + y * y) / c2;
        match self.distribution {
            Distribution::Ggx => ((1.0 + t2).sqrt() - 1.0) * 0.5,
            Distribution::Beckmann => {
                if t2 == 0.0 {
                    return 0.0;
                }
                let a = (1.0 / t2).sqrt();
                ((-a * a).exp() * INV_SQRT_PI / a - erfc(a)) * 0.5
            }
        }
    }

    /// G1(w): masking of one direction.
    #[inline(always)]
    pub fn g1(&self, w: Vec3A) -> f32 {
        1.0 / (1.0 + self.lambda(w))
    }

    /// Height-correlated masking-shadowing G2(wo, wi).
    #[inline(always)]
    pub fn g2(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        1.0 / (1.0 + self.lambda(wo) + self.lambda(wi))
    }

    /// The half vector of a reflection pair, when both directions lie above the surface (and are
    /// not opposite).
    #[inline(always)]
    pub fn reflection_half_vector(wo: Vec3A, wi: Vec3A) -> Option<Vec3A> {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return None;
        }
        let h = (wo + wi).normalize_or_zero();
        (h != Vec3A::ZERO).then_some(h)
    }

    /// The reflection lobe without its Fresnel factor: D(h) G2(wo, wi) / (4 cos_o cos_i).
    #[inline(always)]
    pub fn reflection(&self, wo: Vec3A, wi: Vec3A, h: Vec3A) -> f32 {
        self.d(h) * self.g2(wo, wi) / (4.0 * wo.z * wi.z)
    }

    /// The density of `wi` reflected about a visible normal sampled from `wo`:
    /// G1(wo) D(h) / (4 cos_o).
    #[inline(always)]
    pub fn reflection_pdf(&self, wo: Vec3A, h: Vec3A) -> f32 {
        self.g1(wo) * self.d(h) / (4.0 * wo.z)
    }

    /// A direction reflected about a visible normal sampled from `wo` (density `reflection_pdf`
    /// where it lies above the surface); None when no normal can be formed.
    #[inline(always)]
    pub fn sample_reflection(&self, wo: Vec3A, u: Vec2) -> Option<Vec3A> {
        let h = self.sample_visible_normal(wo, u);
        if h == Vec3A::ZERO {
            return None;
        }
        Some(reflect(wo, h))
    }

    /// Samples a micro-normal visible from `wo` (wo.z > 0), with density `visible_normal_pdf`.
    /// Zero when no normal can be formed.
    #[inline(always)]
    pub fn sample_visible_normal(&self, wo: Vec3A, u: Vec2) -> Vec3A {
        // Stretch to the alpha = 1 configuration.
        let wo_std = Vec3A::new(wo.x * self.alpha_x, wo.y * self.alpha_y, wo.z).normalize();
        match self.distribution {
            Distribution::Ggx => {
                // Sample the spherical cap (-wo_std.z, 1] and offset by wo_std.
                // (sin, cos) of the azimuth 2 pi u.x without libm, so the lanes can repeat it.
                let (s, c) = crate::sampling::warps::sin_cos_turn(u.x);
                let z = (1.0 - u.y) * (1.0 + wo_std.z) - wo_std.z;
                let sin_theta = (1.0 - z * z).clamp(0.0, 1.0).sqrt();
                let h_std = Vec3A::new(sin_theta * c, sin_theta * s, z) + wo_std;
                Vec3A::new(
                    h_std.x * self.alpha_x,
                    h_std.y * self.alpha_y,
                    h_std.z.max(0.0),
                )
                .normalize_or_zero()
            }
            Distribution::Beckmann => {
                // Visible slopes of the unit Beckmann surface seen from wo_std, in the frame
                // turned so that wo_std has azimuth 0: the slope x along that azimuth has the
                // density (1 - x tan theta) exp(-x^2) on x < cot theta, the slope y across it
                // is Gaussian, independent of x.
                let sin_theta = (wo_std.x * wo_std.x + wo_std.y * wo_std.y).sqrt();
                let (cos_phi, sin_phi) = if sin_theta > 1e-7 {
                    (wo_std.x / sin_theta, wo_std.y / sin_theta)
                } else {
                    (1.0, 0.0)
                };
                let tan_theta = sin_theta / wo_std.z;
                let x = visible_slope(tan_theta, u.x);
                let y = visible_slope(0.0, u.y);
                let sx = (cos_phi * x - sin_phi * y) * self.alpha_x;
                let sy = (sin_phi * x + cos_phi * y) * self.alpha_y;
                Vec3A::new(-sx, -sy, 1.0).normalize_or_zero()
            }
        }
    }

    /// Density of `sample_visible_normal` in micro-normal solid angle: G1(wo) max(0, wo.h) D(h) / wo.z.
    #[inline(always)]
    pub fn visible_normal_pdf(&self, wo: Vec3A, h: Vec3A) -> f32 {
        if wo.z <= 0.0 {
            return 0.0;
        }
        self.g1(wo) * wo.dot(h).max(0.0) * self.d(h) / wo.z
    }
}

/// The complementary error function: the Chebyshev fit of erfc(x) exp(x^2) in t = 1 / (1 + |x| / 2)
/// from Numerical Recipes (erfcc), relative error below 6e-7 (1 + x^2) in f32 (the rounding of x^2
/// in the exponent dominates).
#[inline(always)]
pub fn erfc(x: f32) -> f32 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -1.265_512_2
        + t * (1.000_023_7
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * (-z * z + poly).exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// The inverse error function on (-1, 1) (Giles 2010, single-precision fit); `one_minus` and
/// `one_plus` are 1 - x and 1 + x, passed separately so that arguments near +-1 keep their bits.
#[inline(always)]
fn erfinv(x: f32, one_minus: f32, one_plus: f32) -> f32 {
    let w = -(one_minus * one_plus).max(f32::MIN_POSITIVE).ln();
    let p = if w < 5.0 {
        let w = w - 2.5;
        let mut p = 2.810_226_4e-8;
        for c in [
            3.432_739_4e-7,
            -3.523_387_7e-6,
            -4.391_506_5e-6,
            0.000_218_580_87,
            -0.001_253_725,
            -0.004_177_681_6,
            0.246_640_73,
            1.501_409_4,
        ] {
            p = c + p * w;
        }
        p
    } else {
        let w = w.sqrt() - 3.0;
        let mut p = -0.000_200_214_26;
        for c in [
            0.000_100_950_56,
            0.001_349_343_2,
            -0.003_673_428_4,
            0.005_739_507_7,
            -0.007_622_461,
            0.009_438_870_5,
            1.001_674_1,
            2.832_976_8,
        ] {
            p = c + p * w;
        }
        p
    };
    p * x
}

/// Inverts the CDF of the visible slope x of a unit Beckmann surface seen at tan(theta) = `tan`:
/// density proportional to (1 - x tan) exp(-x^2) on x < 1 / tan (Gaussian for tan = 0). The
/// unnormalised CDF is F(x) = erfc(-x) + tan exp(-x^2) / sqrt(pi); Newton steps on F(x) = u F(max),
/// kept inside a shrinking bracket (bisection where Newton would leave it).
#[inline(always)]
fn visible_slope(tan: f32, u: f32) -> f32 {
    const LIMIT: f32 = 8.0; // erfc(8) = 1e-29: the Gaussian tail beyond is below any u.
                            // The tan = 0 answer, exact for normal incidence (to the fit's 2e-6 in u).
    let gaussian = erfinv(2.0 * u - 1.0, 2.0 * (1.0 - u), 2.0 * u);
    if tan == 0.0 {
        return gaussian;
    }
    let hi_slope = if tan > 1.0 / LIMIT { 1.0 / tan } else { LIMIT };
    let norm = erfc(-hi_slope) + tan * (-hi_slope * hi_slope).exp() * INV_SQRT_PI;
    let target = u * norm;
    let (mut lo, mut hi) = (-LIMIT, hi_slope);
    // First guess: the Gaussian where tan is small; where it is large, the CDF is dominated by
    // its tan exp(-x^2) / sqrt(pi) term, which inverts in closed form.
    let mut x = if tan < 1.0 {
        gaussian
    } else {
        -(-(target * SQRT_PI / tan).min(1.0).ln()).sqrt()
    }
    .clamp(lo, hi);
    for _ in 0..24 {
        let gauss = (-x * x).exp();
        let f = erfc(-x) + tan * gauss * INV_SQRT_PI - target;
        if f > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        let slope = 2.0 * INV_SQRT_PI * gauss * (1.0 - x * tan);
        let next = x - f / slope;
        if next > lo && next < hi {
            x = next;
            // Newton converges quadratically: from within 3e-4 of the CDF, this step lands
            // within about 1e-7, the precision of F in f32.
            if f.abs() <= 3e-4 * norm {
                break;
            }
        } else {
            x = 0.5 * (lo + hi);
        }
    }
    x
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

#[cfg(test)]
mod tests {
    use super::*;

    /// erf by its Taylor series (f64): accurate to 1e-14 for |x| <= 3, 1e-8 at 4.5 (the terms
    /// cancel).
    fn erf_series(x: f64) -> f64 {
        let (mut term, mut sum) = (x, x);
        for n in 1..200 {
            term *= -x * x / n as f64;
            sum += term / (2 * n + 1) as f64;
        }
        sum * 2.0 / std::f64::consts::PI.sqrt()
    }

    #[test]
    fn erfc_and_erfinv_are_accurate() {
        for i in -300..=300 {
            let x = i as f64 / 100.0;
            let want = 1.0 - erf_series(x);
            let got = erfc(x as f32) as f64;
            // f32 rounds x^2 in the exponent: the error grows as x^2 beyond x = 1.
            let bound = 6e-7 * (1.0 + x * x);
            assert!(
                (got - want).abs() <= bound * want,
                "erfc({x}) = {got}, want {want}"
            );
        }
        // Tail: erfc(x) ~ exp(-x^2) / (x sqrt(pi)) (1 - 1/(2x^2) + 3/(4x^4)), error < 15/(8x^6).
        for x in [5.0f64, 6.0, 7.0] {
            let asym = (-x * x).exp() / (x * std::f64::consts::PI.sqrt())
                * (1.0 - 0.5 / (x * x) + 0.75 / x.powi(4));
            assert!(((erfc(x as f32) as f64) - asym).abs() <= 2e-3 * asym);
        }
        for i in 1..1000 {
            let u = i as f32 / 1000.0;
            let y = erfinv(2.0 * u - 1.0, 2.0 * (1.0 - u), 2.0 * u);
            let back = 1.0 - erfc(y);
            assert!((back - (2.0 * u - 1.0)).abs() < 2e-6, "u {u}: {y}");
        }
    }

    #[test]
    fn visible_slope_inverts_its_cdf() {
        for tan in [0.0f32, 0.01, 0.5, 2.0, 50.0] {
            let cdf = |x: f64| {
                1.0 + erf_series(x.clamp(-4.5, 4.5))
                    + tan as f64 * (-x * x).exp() / std::f64::consts::PI.sqrt()
            };
            let hi = if tan > 0.125 { 1.0 / tan as f64 } else { 8.0 };
            for i in 1..100 {
                let u = i as f32 / 100.0;
                let x = visible_slope(tan, u) as f64;
                assert!(x <= hi + 1e-6);
                let got = cdf(x) / cdf(hi);
                assert!((got - u as f64).abs() < 2e-5, "tan {tan}, u {u}: F = {got}");
            }
        }
    }

    /// Integral of `f(h)` over the upper hemisphere (solid angle), midpoint rule in
    /// (cos theta, phi) on `nt` x `np` cells, with theta = (pi/2) s^power so that the cells crowd
    /// toward the pole where the lobes peak.
    fn hemisphere_integral(power: i32, nt: usize, np: usize, f: impl Fn(Vec3A) -> f64) -> f64 {
        let mut sum = 0.0f64;
        for i in 0..nt {
            let (s0, s1) = (i as f64 / nt as f64, (i + 1) as f64 / nt as f64);
            let (t0, t1) = (
                std::f64::consts::FRAC_PI_2 * s0.powi(power),
                std::f64::consts::FRAC_PI_2 * s1.powi(power),
            );
            let t = 0.5 * (t0 + t1);
            let dmu = t0.cos() - t1.cos();
            for j in 0..np {
                let phi = (j as f64 + 0.5) / np as f64 * std::f64::consts::TAU;
                let h = Vec3A::new(
                    (t.sin() * phi.cos()) as f32,
                    (t.sin() * phi.sin()) as f32,
                    t.cos() as f32,
                );
                sum += f(h) * dmu * std::f64::consts::TAU / np as f64;
            }
        }
        sum
    }

    #[test]
    fn distributions_are_normalised_and_isotropic_matches_anisotropic() {
        // Integral of D(h) cos(theta_h) over the hemisphere, cells refined toward the peak.
        for dist in [Distribution::Ggx, Distribution::Beckmann] {
            for (ax, ay) in [(0.05f32, 0.05), (0.3, 0.3), (0.1, 0.6), (1.0, 0.2)] {
                let m = Microfacet::new(dist, ax, ay);
                let sum = hemisphere_integral(3, 4000, 256, |h| m.d(h) as f64 * h.z as f64);
                assert!((sum - 1.0).abs() < 2e-3, "{dist:?} {ax} {ay}: {sum}");
            }
            let iso = Microfacet::new(dist, 0.2, 0.2);
            let h = Vec3A::new(0.3, -0.2, 0.9).normalize();
            let rotated = Vec3A::new(0.2, 0.3, 0.9).normalize();
            assert!((iso.d(h) - iso.d(rotated)).abs() <= 1e-4 * iso.d(h));
        }
    }

    #[test]
    fn smith_masking_satisfies_the_projected_area_identity() {
        // For every direction w: integral of G1(w) max(0, w.h) D(h) dh = w.z, i.e. the visible
        // normal density integrates to 1 (the check that Lambda belongs to D).
        for dist in [Distribution::Ggx, Distribution::Beckmann] {
            for (ax, ay) in [(0.1f32, 0.1), (0.5, 0.5), (0.15, 0.7)] {
                let m = Microfacet::new(dist, ax, ay);
                for w in [
                    Vec3A::new(0.0, 0.0, 1.0),
                    Vec3A::new(0.5, 0.0, 0.866),
                    Vec3A::new(0.6, 0.7, 0.2).normalize(),
                ] {
                    let sum =
                        hemisphere_integral(2, 3000, 256, |h| m.visible_normal_pdf(w, h) as f64);
                    assert!((sum - 1.0).abs() < 3e-3, "{dist:?} {ax} {ay} {w}: {sum}");
                }
            }
        }
    }
}
