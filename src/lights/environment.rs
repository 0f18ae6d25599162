//! The environment as a light: directions sampled by its alias table (or uniformly), radiance and
//! density looked up for escaped rays. The map data and tables live in `scene::environment`.
//! Reads the environment; writes light samples.

use super::{Arrival, Light, LightLi, Receiver};
use crate::math::offset_ray_origin;
use crate::scene::{EnvSampling, Environment};
use glam::{Vec2, Vec3A};

impl Light for Environment {
    #[inline(always)]
    fn sample_li(
        &self,
        at: &Receiver,
        pick_pmf: f32,
        u: Vec2,
        more: impl FnOnce() -> [f32; 2],
        mode: EnvSampling,
    ) -> Option<LightLi> {
        let [u_bin, u_keep] = more();
        // A `match`, not `and_then` with a closure (see `Emitter::sample_li`).
        match self.sample(u_bin, u_keep, u, mode) {
            Some((wi, radiance, pdf)) if pdf > 0.0 => Some(LightLi {
                wi,
                radiance,
                pdf: pick_pmf * pdf,
                delta: false,
                origin: offset_ray_origin(at.p, at.p_error, at.n, wi),
                dir: wi,
                tmax: f32::INFINITY,
            }),
            _ => None,
        }
    }

    #[inline(always)]
    fn eval(&self, arrival: &Arrival) -> Vec3A {
        self.radiance(arrival.dir)
    }

    #[inline(always)]
    fn pdf_li(&self, arrival: &Arrival, pick_pmf: f32, mode: EnvSampling) -> f32 {
        pick_pmf * self.pdf(arrival.dir, mode)
    }

    /// One texel lookup for both.
    #[inline(always)]
    fn eval_and_pdf(&self, arrival: &Arrival, pick_pmf: f32, mode: EnvSampling) -> (Vec3A, f32) {
        let (le, pdf) = self.radiance_pdf(arrival.dir, mode);
        (le, pick_pmf * pdf)
    }

    /// The flux through the scene's bounding disk, pi r^2 x the luminance integral over the
    /// sphere (an upper bound on what reaches the scene; it only sets the pick probability).
    fn power(&self, scene_radius: f64) -> f64 {
        std::f64::consts::PI * scene_radius * scene_radius * self.luminance_integral()
    }

    fn is_delta(&self) -> bool {
        false
    }
}
