//! Delta lights — point, spot and directional: light that arrives at a receiver from exactly one
//! direction, so only light sampling reaches it (BSDF samples never do; no MIS). Point and spot
//! lights are described by their radiant intensity (W/sr), a directional light by the irradiance
//! it delivers to a surface facing it (W/m^2). The spot light's falloff is Mitsuba 3's: full
//! intensity within `beam_width` of the axis, falling linearly in angle to zero at `cutoff`.
//! Reads the light's parameters; writes light samples.

use super::{Arrival, Light, LightLi, Receiver};
use crate::math::{luminance, offset_ray_origin};
use crate::scene::EnvSampling;
use crate::transport::SHADOW_TMAX;
use glam::{DVec3, Vec2, Vec3A};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointLight {
    pub position: Vec3A,
    pub intensity: Vec3A,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotLight {
    pub position: Vec3A,
    /// Unit direction the spot points along.
    pub axis: Vec3A,
    /// Intensity on the axis.
    pub intensity: Vec3A,
    /// Angles from the axis, in radians: zero beyond `cutoff`, full within `beam_width`.
    pub cutoff: f32,
    pub beam_width: f32,
    pub cos_cutoff: f32,
    pub cos_beam_width: f32,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectionalLight {
    /// Unit direction the light travels in.
    pub direction: Vec3A,
    pub irradiance: Vec3A,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DeltaLight {
    Point(PointLight),
    Spot(SpotLight),
    Directional(DirectionalLight),
}

impl SpotLight {
    pub fn new(
        position: Vec3A,
        axis: Vec3A,
        intensity: Vec3A,
        cutoff: f32,
        beam_width: f32,
    ) -> SpotLight {
        SpotLight {
            position,
            axis: axis.normalize(),
            intensity,
            cutoff,
            beam_width,
            cos_cutoff: cutoff.cos(),
            cos_beam_width: beam_width.cos(),
        }
    }

    /// Fraction of the axis intensity emitted at angle acos(`cos_theta`) from the axis.
    #[inline(always)]
    pub fn falloff(&self, cos_theta: f32) -> f32 {
        // NaN falls in the first branch: no light.
        if cos_theta.partial_cmp(&self.cos_cutoff) != Some(std::cmp::Ordering::Greater) {
            0.0
        } else if cos_theta >= self.cos_beam_width {
            1.0
        } else {
            ((self.cutoff - cos_theta.min(1.0).acos()) / (self.cutoff - self.beam_width))
                .clamp(0.0, 1.0)
        }
    }

    /// Integral of `falloff` over the sphere of directions, divided by 2 pi:
    /// 1 - (sin cutoff - sin beam_width) / (cutoff - beam_width).
    pub fn falloff_integral_over_2pi(&self) -> f64 {
        let (c, b) = (self.cutoff as f64, self.beam_width as f64);
        if c - b < 1e-9 {
            1.0 - c.cos()
        } else {
            1.0 - (c.sin() - b.sin()) / (c - b)
        }
    }
}

/// A delta light toward a point at `position`: (wi, the shadow ray origin, dir, distance^2).
#[inline(always)]
fn toward_point(at: &Receiver, position: Vec3A) -> Option<(Vec3A, Vec3A, Vec3A, f32)> {
    let to_light = position - at.p;
    let dist2 = to_light.length_squared();
    if !(dist2 > 0.0 && dist2.is_finite()) {
        return None;
    }
    let wi = to_light / dist2.sqrt();
    let origin = offset_ray_origin(at.p, at.p_error, at.n, wi);
    Some((wi, origin, position - origin, dist2))
}

impl Light for DeltaLight {
    #[inline(always)]
    fn sample_li(
        &self,
        at: &Receiver,
        pick_pmf: f32,
        _u: Vec2,
        _more: impl FnOnce() -> [f32; 2],
        _mode: EnvSampling,
    ) -> Option<LightLi> {
        let (wi, radiance, origin, dir, tmax) = match self {
            DeltaLight::Point(l) => {
                let (wi, origin, dir, dist2) = toward_point(at, l.position)?;
                (wi, l.intensity / dist2, origin, dir, SHADOW_TMAX)
            }
            DeltaLight::Spot(l) => {
                let (wi, origin, dir, dist2) = toward_point(at, l.position)?;
                let falloff = l.falloff(-wi.dot(l.axis));
                if falloff == 0.0 {
                    return None;
                }
                (
                    wi,
                    l.intensity * (falloff / dist2),
                    origin,
                    dir,
                    SHADOW_TMAX,
                )
            }
            DeltaLight::Directional(l) => {
                let wi = -l.direction;
                let origin = offset_ray_origin(at.p, at.p_error, at.n, wi);
                (wi, l.irradiance, origin, wi, f32::INFINITY)
            }
        };
        Some(LightLi {
            wi,
            radiance,
            pdf: pick_pmf,
            delta: true,
            origin,
            dir,
            tmax,
        })
    }

    #[inline(always)]
    fn eval(&self, _arrival: &Arrival) -> Vec3A {
        Vec3A::ZERO
    }

    #[inline(always)]
    fn pdf_li(&self, _arrival: &Arrival, _pick_pmf: f32, _mode: EnvSampling) -> f32 {
        0.0
    }

    /// Point: 4 pi I / pi; spot: 2 pi I x the falloff integral / pi; directional: the flux through
    /// the scene's bounding disk, pi r^2 E / pi.
    fn power(&self, scene_radius: f64) -> f64 {
        match self {
            DeltaLight::Point(l) => 4.0 * luminance(l.intensity) as f64,
            DeltaLight::Spot(l) => {
                2.0 * luminance(l.intensity) as f64 * l.falloff_integral_over_2pi()
            }
            DeltaLight::Directional(l) => {
                scene_radius * scene_radius * luminance(l.irradiance) as f64
            }
        }
    }

    fn is_delta(&self) -> bool {
        true
    }
}

/// A delta light as a scene file gives it, in world units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DeltaLightDesc {
    Point {
        position: DVec3,
        intensity: Vec3A,
    },
    Spot {
        position: DVec3,
        /// The direction it points (need not be unit).
        axis: DVec3,
        intensity: Vec3A,
        cutoff_degrees: f64,
        beam_width_degrees: f64,
    },
    Directional {
        /// The direction light travels (need not be unit).
        direction: DVec3,
        irradiance: Vec3A,
    },
}

impl DeltaLightDesc {
    /// What is wrong with it, if anything (a message without the file's name).
    pub fn check(&self) -> Result<(), String> {
        let colour = |c: Vec3A, what: &str| {
            if c.is_finite() && c.min_element() >= 0.0 {
                Ok(())
            } else {
                Err(format!("{what} must be finite and >= 0, got {c:?}"))
            }
        };
        let direction = |d: DVec3, what: &str| {
            if d.is_finite() && d.length_squared() > 0.0 {
                Ok(())
            } else {
                Err(format!(
                    "{what} must be a finite, non-zero vector, got {d:?}"
                ))
            }
        };
        let position = |p: DVec3| {
            if p.is_finite() {
                Ok(())
            } else {
                Err(format!("position must be finite, got {p:?}"))
            }
        };
        match *self {
            DeltaLightDesc::Point {
                position: p,
                intensity,
            } => {
                position(p)?;
                colour(intensity, "intensity")
            }
            DeltaLightDesc::Spot {
                position: p,
                axis,
                intensity,
                cutoff_degrees,
                beam_width_degrees,
            } => {
                position(p)?;
                direction(axis, "the spot's direction")?;
                colour(intensity, "intensity")?;
                if !(cutoff_degrees > 0.0 && cutoff_degrees <= 90.0) {
                    return Err(format!(
                        "cutoff_angle must be in (0, 90] degrees, got {cutoff_degrees}"
                    ));
                }
                if !(beam_width_degrees >= 0.0 && beam_width_degrees <= cutoff_degrees) {
                    return Err(format!(
                        "beam_width must be in [0, cutoff_angle = {cutoff_degrees}] degrees, got \
                         {beam_width_degrees}"
                    ));
                }
                Ok(())
            }
            DeltaLightDesc::Directional {
                direction: d,
                irradiance,
            } => {
                direction(d, "direction")?;
                colour(irradiance, "irradiance")
            }
        }
    }

    /// The light in the scene's normalised frame (`to_local` maps world points, `scale` is local
    /// units per world unit). Intensities scale by scale^2, so the irradiance at any world point
    /// is unchanged. `None` when its position cannot be represented there.
    pub fn place(&self, to_local: impl Fn(DVec3) -> Vec3A, scale: f64) -> Option<DeltaLight> {
        let area = (scale * scale) as f32;
        let dir = |d: DVec3| d.normalize().as_vec3a();
        let local = |p: DVec3| Some(to_local(p)).filter(|p| p.is_finite());
        Some(match *self {
            DeltaLightDesc::Point {
                position,
                intensity,
            } => DeltaLight::Point(PointLight {
                position: local(position)?,
                intensity: intensity * area,
            }),
            DeltaLightDesc::Spot {
                position,
                axis,
                intensity,
                cutoff_degrees,
                beam_width_degrees,
            } => DeltaLight::Spot(SpotLight::new(
                local(position)?,
                dir(axis),
                intensity * area,
                cutoff_degrees.to_radians() as f32,
                beam_width_degrees.to_radians() as f32,
            )),
            DeltaLightDesc::Directional {
                direction,
                irradiance,
            } => DeltaLight::Directional(DirectionalLight {
                direction: dir(direction),
                irradiance,
            }),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spot_falloff_is_linear_in_angle_and_its_integral_is_closed_form() {
        let s = SpotLight::new(
            Vec3A::ZERO,
            Vec3A::Z,
            Vec3A::ONE,
            25f32.to_radians(),
            15f32.to_radians(),
        );
        let at = |deg: f32| s.falloff(deg.to_radians().cos());
        assert_eq!(at(0.0), 1.0);
        assert_eq!(at(14.9), 1.0);
        assert!((at(20.0) - 0.5).abs() < 1e-4);
        assert!((at(22.5) - 0.25).abs() < 1e-4);
        assert_eq!(at(25.1), 0.0);
        assert_eq!(at(90.0), 0.0);
        // Midpoint rule for the integral over theta of falloff x sin(theta).
        let n = 200_000;
        let dt = std::f64::consts::PI / n as f64;
        let numeric: f64 = (0..n)
            .map(|i| {
                let t = (i as f64 + 0.5) * dt;
                s.falloff(t.cos() as f32) as f64 * t.sin() * dt
            })
            .sum();
        let closed = s.falloff_integral_over_2pi();
        assert!(
            (numeric / closed - 1.0).abs() < 1e-4,
            "{numeric} vs {closed}"
        );
        // A hard-edged spot (beam = cutoff) covers the cap 1 - cos(cutoff).
        let hard = SpotLight::new(Vec3A::ZERO, Vec3A::Z, Vec3A::ONE, 0.3, 0.3);
        assert!((hard.falloff_integral_over_2pi() - (1.0 - 0.3f64.cos())).abs() < 1e-7);
        // Power is flux / pi: 2 pi I x integral / pi.
        let power = DeltaLight::Spot(s).power(1.0);
        assert!((power - 2.0 * closed).abs() < 1e-9);
        let point = DeltaLight::Point(PointLight {
            position: Vec3A::ZERO,
            intensity: Vec3A::ONE,
        });
        assert!((point.power(1.0) - 4.0).abs() < 1e-6);
    }
}
