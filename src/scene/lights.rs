//! Emitters and their selection: every emissive primitive is one emitter, picked with probability
//! proportional to its power through an alias table, and sampled uniformly by area. Reads the scene's
//! primitive geometry; writes light samples.

use crate::geometry::{sphere_surface, SurfacePoint};
use crate::math::{gamma, luminance};
use crate::sampling::{warps, AliasTable};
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

    /// Radiant power up to a constant factor (pi): luminance x area x sides.
    pub fn power(&self) -> f64 {
        luminance(self.radiance) as f64 * self.area as f64 * if self.two_sided { 2.0 } else { 1.0 }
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

/// The scene's emitters (and the environment, as the last entry) and the power-proportional
/// table that picks one.
#[derive(Clone, Debug, Default)]
pub struct LightSet {
    pub emitters: Vec<Emitter>,
    pub table: Option<AliasTable>,
    /// The environment takes part, as entry `emitters.len()`.
    pub has_environment: bool,
}

impl LightSet {
    /// `environment_power`: the environment's power on the same scale as `Emitter::power`
    /// (pi r^2 x its luminance integral over the sphere, r = the scene's bounding radius).
    pub fn new(emitters: Vec<Emitter>, environment_power: Option<f64>) -> LightSet {
        let mut weights: Vec<f64> = emitters.iter().map(Emitter::power).collect();
        if let Some(p) = environment_power {
            weights.push(p);
        }
        let table = AliasTable::new(&weights).ok();
        LightSet {
            emitters,
            table,
            has_environment: environment_power.is_some(),
        }
    }

    /// The pick index of the environment, when it is a light.
    #[inline(always)]
    pub fn environment_index(&self) -> Option<usize> {
        self.has_environment.then_some(self.emitters.len())
    }

    pub fn is_empty(&self) -> bool {
        self.table.is_none()
    }

    /// Probability that `pick` returns emitter `i`.
    #[inline(always)]
    pub fn pick_pmf(&self, i: usize) -> f32 {
        self.table.as_ref().map_or(0.0, |t| t.pmf(i))
    }

    #[inline(always)]
    pub fn pick(&self, u_bin: f32, u_keep: f32) -> Option<(usize, f32)> {
        self.table.as_ref().map(|t| t.sample(u_bin, u_keep))
    }
}
