//! The scene's environment as a latitude-longitude map in Mitsuba 3's convention, for comparisons
//! (`wavepath env-map`, used by `profiling/compare_mitsuba.py`). Mitsuba's `envmap` looks a world
//! direction d up at u = atan2(d.x, -d.z) / 2pi, v = acos(d.y) / pi, places column c at
//! u = (c + 0.5) / W (wrapping across the seam) and row r at v = r / (H - 1) (the first and last
//! rows on the poles), and interpolates bilinearly between those points (checked against Mitsuba
//! 3.9.1's `envmap.eval` on a random map by `profiling/check_envmap_convention.py`: equal to float
//! rounding, and 20-40% off under the other placements). Each texel here is the
//! solid-angle-weighted mean of wavepath's own radiance (`Environment::radiance`, after its scale,
//! rotation and filter) over an S x S grid of directions in the texel's cell around that point, so
//! a sun a few texels wide keeps its power. Reads an `Environment`; writes RGB rows.

use crate::scene::Environment;
use glam::Vec3A;
use std::f32::consts::PI;

/// The world direction of Mitsuba map coordinates (u, v) with an identity `to_world`.
pub fn mitsuba_direction(u: f32, v: f32) -> Vec3A {
    let (sin_phi, cos_phi) = (2.0 * PI * u).sin_cos();
    let (sin_theta, cos_theta) = (PI * v).sin_cos();
    Vec3A::new(sin_theta * sin_phi, cos_theta, -sin_theta * cos_phi)
}

/// A `width` x (width / 2 + 1) map of `env` in Mitsuba's convention, `supersample`^2 directions
/// per texel; rows top (+y) to bottom.
pub fn mitsuba_map(env: &Environment, width: u32, supersample: u32) -> (u32, u32, Vec<[f32; 3]>) {
    let (w, h) = (width.max(2), width.max(2) / 2 + 1);
    let s = supersample.max(1);
    let mut rows = vec![[0.0f32; 3]; (w * h) as usize];
    for r in 0..h {
        for c in 0..w {
            let (mut sum, mut weight) = (Vec3A::ZERO, 0.0f32);
            for j in 0..s {
                // The cell spans half a row on either side of the row's v, clamped at the poles.
                let dv = ((j as f32 + 0.5) / s as f32 - 0.5) / (h - 1) as f32;
                let v = (r as f32 / (h - 1) as f32 + dv).clamp(0.0, 1.0);
                let solid_angle = (PI * v).sin().max(1e-6);
                for i in 0..s {
                    let du = ((i as f32 + 0.5) / s as f32 - 0.5) / w as f32;
                    let u = (c as f32 + 0.5) / w as f32 + du;
                    sum += env.radiance(mitsuba_direction(u, v)) * solid_angle;
                    weight += solid_angle;
                }
            }
            rows[(r * w + c) as usize] = (sum / weight).to_array();
        }
    }
    (w, h, rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mitsuba's lookup of `mitsuba_direction(u, v)` gives back (u, v), and the map of a constant
    /// environment is that constant.
    #[test]
    fn directions_round_trip_and_constants_stay() {
        for (u, v) in [(0.1, 0.3), (0.6, 0.5), (0.9, 0.8), (0.25, 0.01)] {
            let d = mitsuba_direction(u, v);
            assert!((d.length() - 1.0).abs() < 1e-6);
            let back_u = (d.x.atan2(-d.z) / (2.0 * PI)).rem_euclid(1.0);
            let back_v = d.y.clamp(-1.0, 1.0).acos() / PI;
            assert!(
                (back_u - u).abs() < 1e-5 && (back_v - v).abs() < 1e-5,
                "{u} {v}"
            );
        }
        let env = Environment::Constant(Vec3A::new(0.5, 1.0, 2.0));
        let (w, h, rows) = mitsuba_map(&env, 16, 3);
        assert_eq!((w, h, rows.len()), (16, 9, 144));
        for p in rows {
            for (k, want) in [0.5f32, 1.0, 2.0].into_iter().enumerate() {
                assert!((p[k] - want).abs() < 1e-6 * want);
            }
        }
    }

    /// The map of the procedural sky keeps the sky's power (sun included) within 1%, and the sun
    /// lands in the texel Mitsuba looks up for the sun's direction.
    #[test]
    fn the_sky_keeps_its_power_and_its_sun() {
        use crate::scene::environment::{EnvMap, SkyParams};
        let sun = Vec3A::new(0.4, 0.6, -0.7).normalize();
        let params = SkyParams {
            zenith: Vec3A::new(0.15, 0.3, 0.8),
            horizon: Vec3A::new(0.7, 0.8, 1.0),
            ground: Vec3A::new(0.2, 0.18, 0.15),
            sun_direction: sun,
            sun_radiance: Vec3A::new(4e4, 3.6e4, 3e4),
            sun_angle_degrees: 2.0,
            width: 512,
        };
        let sky = EnvMap::sky(&params, 1.0, 0.0, "sky", &mut Vec::new()).unwrap();
        let env = Environment::Map(Box::new(sky));
        let (w, h, rows) = mitsuba_map(&env, 512, 4);
        // Mitsuba's bilinear reconstruction integrates to the texel sum weighted by each texel's
        // cell: 2pi / W across, and the band of sin(theta) between the half rows.
        let mut power = 0.0f64;
        for r in 0..h {
            let v0 = ((r as f64 - 0.5) / (h - 1) as f64).max(0.0);
            let v1 = ((r as f64 + 0.5) / (h - 1) as f64).min(1.0);
            let band = (std::f64::consts::PI * v0).cos() - (std::f64::consts::PI * v1).cos();
            for c in 0..w {
                let p = rows[(r * w + c) as usize];
                let l = crate::math::luminance(Vec3A::from(p)) as f64;
                power += l * band * 2.0 * std::f64::consts::PI / w as f64;
            }
        }
        let want = env.luminance_integral();
        assert!((power / want - 1.0).abs() < 0.01, "{power} vs {want}");
        // The brightest texel is the one nearest the sun's (u, v).
        let u = (sun.x.atan2(-sun.z) / (2.0 * PI)).rem_euclid(1.0);
        let v = sun.y.acos() / PI;
        let (c, r) = (
            (u * w as f32) as u32 % w,
            (v * (h - 1) as f32).round() as u32,
        );
        let brightest = (0..rows.len())
            .max_by(|&a, &b| rows[a][0].total_cmp(&rows[b][0]))
            .unwrap() as u32;
        let (bc, br) = (brightest % w, brightest / w);
        assert!(
            bc.abs_diff(c) <= 1 && br.abs_diff(r) <= 1,
            "{bc},{br} vs {c},{r}"
        );
    }
}
