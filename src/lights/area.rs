//! Area lights: every emissive primitive (triangle or sphere) is one emitter of constant radiance,
//! one- or two-sided, sampled uniformly by area. Reads the primitive's geometry; writes light
//! samples.

use super::{Arrival, Light, LightLi, Receiver};
use crate::geometry::{sphere_surface, SurfacePoint};
use crate::math::{gamma, luminance, offset_ray_origin};
use crate::sampling::warps;
use crate::scene::EnvSampling;
use crate::transport::SHADOW_TMAX;
use glam::{Vec2, Vec3A};
use std::f32::consts::PI;

#[derive(Clone, Copy, Debug)]
pub enum EmitterShape {
    Triangle([Vec3A; 3]),
    Sphere { center: Vec3A, radius: f32 },
}

#[derive(Clone, Debug)]
pub struct Emitter {
    pub shape: EmitterShape,
    pub radiance: Vec3A,
    pub two_sided: bool,
    pub area: f32,
}

impl Emitter {
    pub fn new(shape: EmitterShape, radiance: Vec3A, two_sided: bool) -> Emitter {
        let area = match shape {
            EmitterShape::Triangle(v) => 0.5 * (v[1] - v[0]).cross(v[2] - v[0]).length(),
            EmitterShape::Sphere { radius, .. } => 4.0 * PI * radius * radius,
        };
        Emitter {
            shape,
            radiance,
            two_sided,
            area,
        }
    }

    /// Radiance leaving the emitter's surface with normal `n_geom` towards `w` (unit, pointing away).
    #[inline(always)]
    pub fn radiance_towards(&self, n_geom: Vec3A, w: Vec3A) -> Vec3A {
        if self.two_sided || n_geom.dot(w) > 0.0 {
            self.radiance
        } else {
            Vec3A::ZERO
        }
    }

    /// A point uniformly distributed by area; its density is 1 / area.
    #[inline(always)]
    pub fn sample_point(&self, u: Vec2) -> SurfacePoint {
        match self.shape {
            EmitterShape::Triangle(v) => {
                let b = warps::sample_uniform_triangle(u);
                let p = v[0] * b[0] + v[1] * b[1] + v[2] * b[2];
                let p_error =
                    gamma(6) * ((v[0] * b[0]).abs() + (v[1] * b[1]).abs() + (v[2] * b[2]).abs());
                let n = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
                SurfacePoint {
                    p,
                    p_error,
                    n_geom: n,
                    n_shading: n,
                }
            }
            EmitterShape::Sphere { center, radius } => {
                let w = warps::sample_uniform_sphere(u);
                sphere_surface(center, radius, center + w * radius)
            }
        }
    }
}

impl Light for Emitter {
    #[inline(always)]
    fn sample_li(
        &self,
        at: &Receiver,
        pick_pmf: f32,
        u: Vec2,
        _more: impl FnOnce() -> [f32; 2],
        _mode: EnvSampling,
    ) -> Option<LightLi> {
        let lp = self.sample_point(u);
        let to_light = lp.p - at.p;
        let dist2 = to_light.length_squared();
        let wi = to_light / dist2.sqrt();
        let cos_light = lp.n_geom.dot(wi).abs();
        let pdf = pick_pmf * dist2 / (cos_light * self.area);
        // An `if`, not `bool::then` with a closure: a closure is compiled apart from the
        // vector-level kernel this is inlined into, at the baseline level, and called.
        if !(cos_light > 0.0 && dist2 > 0.0 && pdf.is_finite()) {
            return None;
        }
        let origin = offset_ray_origin(at.p, at.p_error, at.n, wi);
        // The shadow ray ends at the light point moved off its surface toward the receiver.
        let target = offset_ray_origin(lp.p, lp.p_error, lp.n_geom, origin - lp.p);
        Some(LightLi {
            wi,
            radiance: self.radiance_towards(lp.n_geom, -wi),
            pdf,
            delta: false,
            origin,
            dir: target - origin,
            tmax: SHADOW_TMAX,
        })
    }

    #[inline(always)]
    fn eval(&self, arrival: &Arrival) -> Vec3A {
        self.radiance_towards(arrival.n_geom, -arrival.dir)
    }

    /// Area density converted to solid angle at the receiver: t^2 / (|cos| area).
    #[inline(always)]
    fn pdf_li(&self, arrival: &Arrival, pick_pmf: f32, _mode: EnvSampling) -> f32 {
        let cos_light = arrival.n_geom.dot(-arrival.dir).abs();
        pick_pmf * arrival.t * arrival.t / (cos_light * self.area)
    }

    /// Luminance x area x sides.
    fn power(&self, _scene_radius: f64) -> f64 {
        luminance(self.radiance) as f64 * self.area as f64 * if self.two_sided { 2.0 } else { 1.0 }
    }

    fn is_delta(&self) -> bool {
        false
    }
}
