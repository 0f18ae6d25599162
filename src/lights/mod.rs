//! Lights: everything a shading point can sample directly. Each kind implements `Light` (sample a
//! direction toward it, evaluate what a BSDF-sampled ray that found it receives, the density of
//! that, and its power): area emitters (emissive primitives), point, spot and directional lights,
//! and the environment. `LightSet` holds them in pick order — area emitters (index = the
//! primitive's emitter id), then point, spot and directional lights, then the environment — and
//! picks one with an alias table: the environment with probability 1/2 when there are other
//! lights, the others in proportion to their power. Built at scene load; reads the scene's
//! light data; writes light samples.
//!
//! Units: `power` is radiant flux divided by pi, so an area emitter's is luminance x area x sides;
//! what `sample_li` returns is the radiance arriving from the sampled direction, or, for a delta
//! light, the irradiance it delivers to a surface facing it (intensity / distance^2, or the
//! directional light's irradiance). Sampled densities include the pick probability.

pub mod area;
pub mod delta;
pub mod environment;

pub use area::{Emitter, EmitterShape};
pub use delta::{DeltaLight, DeltaLightDesc, DirectionalLight, PointLight, SpotLight};

use crate::sampling::AliasTable;
use crate::scene::{EnvSampling, Environment};
use crate::simd::lanes::F32s;
use glam::{Vec2, Vec3A};

/// The point being lit: position, its floating-point error bound and the geometric normal turned
/// to the side the light must be on.
#[derive(Clone, Copy, Debug)]
pub struct Receiver {
    pub p: Vec3A,
    pub p_error: Vec3A,
    pub n: Vec3A,
}

/// A sampled light direction and the shadow ray that tests it.
#[derive(Clone, Copy, Debug)]
pub struct LightLi {
    /// Unit direction from the receiver toward the light.
    pub wi: Vec3A,
    /// Radiance arriving along `wi` (for a delta light: the irradiance at normal incidence).
    pub radiance: Vec3A,
    /// Density of having sampled `wi`, including the pick probability: solid angle for area
    /// lights and the environment, the pick probability alone for delta lights.
    pub pdf: f32,
    /// The light is a delta light: no BSDF sample can find it, so no MIS.
    pub delta: bool,
    /// The shadow ray: origin + t dir must be free for t in (0, tmax).
    pub origin: Vec3A,
    pub dir: Vec3A,
    pub tmax: f32,
}

/// What a BSDF-sampled ray found: a light's surface at distance `t` along unit `dir` with
/// geometric normal `n_geom`, or (`t` infinite) nothing, so the environment.
#[derive(Clone, Copy, Debug)]
pub struct Arrival {
    pub dir: Vec3A,
    pub t: f32,
    pub n_geom: Vec3A,
}

/// The interface every light implements.
pub trait Light {
    /// A direction toward the light from `at`, for the light picked with probability `pick_pmf`.
    /// `u` is the light's 2D sample; `more` draws two more numbers where a light needs them (the
    /// environment's alias table). `None` when the light cannot reach `at`.
    fn sample_li(
        &self,
        at: &Receiver,
        pick_pmf: f32,
        u: Vec2,
        more: impl FnOnce() -> [f32; 2],
        mode: EnvSampling,
    ) -> Option<LightLi>;

    /// Radiance the ray `arrival` receives from this light (zero for delta lights).
    fn eval(&self, arrival: &Arrival) -> Vec3A;

    /// Density with which `sample_li` (after a pick of probability `pick_pmf`) returns the
    /// direction of `arrival` (zero for delta lights).
    fn pdf_li(&self, arrival: &Arrival, pick_pmf: f32, mode: EnvSampling) -> f32;

    /// `eval` and `pdf_li` together (a light that shares work between them overrides this).
    #[inline(always)]
    fn eval_and_pdf(&self, arrival: &Arrival, pick_pmf: f32, mode: EnvSampling) -> (Vec3A, f32) {
        (self.eval(arrival), self.pdf_li(arrival, pick_pmf, mode))
    }

    /// Radiant flux / pi; `scene_radius` bounds the scene (for lights at infinity).
    fn power(&self, scene_radius: f64) -> f64;

    /// No BSDF sample can find it (point, spot, directional).
    fn is_delta(&self) -> bool;
}

/// One light of the set, borrowed.
#[derive(Clone, Copy)]
pub enum LightRef<'a> {
    Area(&'a Emitter),
    Delta(&'a DeltaLight),
    Environment(&'a Environment),
}

macro_rules! dispatch {
    ($self:expr, $l:ident => $body:expr) => {
        match $self {
            LightRef::Area($l) => $body,
            LightRef::Delta($l) => $body,
            LightRef::Environment($l) => $body,
        }
    };
}

impl Light for LightRef<'_> {
    #[inline(always)]
    fn sample_li(
        &self,
        at: &Receiver,
        pick_pmf: f32,
        u: Vec2,
        more: impl FnOnce() -> [f32; 2],
        mode: EnvSampling,
    ) -> Option<LightLi> {
        dispatch!(self, l => l.sample_li(at, pick_pmf, u, more, mode))
    }
    #[inline(always)]
    fn eval(&self, arrival: &Arrival) -> Vec3A {
        dispatch!(self, l => l.eval(arrival))
    }
    #[inline(always)]
    fn pdf_li(&self, arrival: &Arrival, pick_pmf: f32, mode: EnvSampling) -> f32 {
        dispatch!(self, l => l.pdf_li(arrival, pick_pmf, mode))
    }
    #[inline(always)]
    fn eval_and_pdf(&self, arrival: &Arrival, pick_pmf: f32, mode: EnvSampling) -> (Vec3A, f32) {
        dispatch!(self, l => l.eval_and_pdf(arrival, pick_pmf, mode))
    }
    fn power(&self, scene_radius: f64) -> f64 {
        dispatch!(self, l => l.power(scene_radius))
    }
    #[inline(always)]
    fn is_delta(&self) -> bool {
        dispatch!(self, l => l.is_delta())
    }
}

/// The scene's lights in pick order and the table that picks one: bounded lights in proportion
/// to their power, the environment (when there are others) with probability 1/2.
#[derive(Clone, Debug, Default)]
pub struct LightSet {
    /// Area emitters; index = the emitter id of the primitives that carry them.
    pub emitters: Vec<Emitter>,
    /// Point, spot and directional lights: pick indices `emitters.len()..`.
    pub delta: Vec<DeltaLight>,
    pub table: Option<AliasTable>,
    /// The environment takes part, as the last pick index.
    pub has_environment: bool,
}

impl LightSet {
    /// `environment_power`: the environment's `Light::power`, when it is a light.
    pub fn new(
        emitters: Vec<Emitter>,
        delta: Vec<DeltaLight>,
        scene_radius: f64,
        environment_power: Option<f64>,
    ) -> LightSet {
        let mut weights: Vec<f64> = emitters.iter().map(|e| e.power(scene_radius)).collect();
        weights.extend(delta.iter().map(|d| d.power(scene_radius)));
        if let Some(p) = environment_power {
            // The environment is picked with probability 1/2 beside other lights (pbrt-v4's
            // split between infinite and bounded lights), not by its power: that power is the
            // flux through the scene's whole bounding disk, so a large floor would hand it
            // nearly every light sample and starve a small bright lamp.
            let bounded: f64 = weights.iter().sum();
            weights.push(if bounded > 0.0 && p > 0.0 { bounded } else { p });
        }
        let table = AliasTable::new(&weights).ok();
        LightSet {
            emitters,
            delta,
            table,
            has_environment: environment_power.is_some(),
        }
    }

    /// The pick index of the environment, when it is a light.
    #[inline(always)]
    pub fn environment_index(&self) -> Option<usize> {
        self.has_environment
            .then_some(self.emitters.len() + self.delta.len())
    }

    /// The light of pick index `i`; `environment` is the scene's.
    #[inline(always)]
    pub fn get<'a>(&'a self, i: usize, environment: Option<&'a Environment>) -> LightRef<'a> {
        if let Some(e) = self.emitters.get(i) {
            return LightRef::Area(e);
        }
        match self.delta.get(i - self.emitters.len()) {
            Some(d) => LightRef::Delta(d),
            None => LightRef::Environment(
                environment.expect("the environment is a light but the scene has none"),
            ),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.table.is_none()
    }

    /// Number of lights that can be picked.
    pub fn len(&self) -> usize {
        self.emitters.len() + self.delta.len() + self.has_environment as usize
    }

    /// Probability that `pick` returns light `i`.
    #[inline(always)]
    pub fn pick_pmf(&self, i: usize) -> f32 {
        self.table.as_ref().map_or(0.0, |t| t.pmf(i))
    }

    #[inline(always)]
    pub fn pick(&self, u_bin: f32, u_keep: f32) -> Option<(usize, f32)> {
        self.table.as_ref().map(|t| t.sample(u_bin, u_keep))
    }

    /// `pick` for W pairs of numbers at once: lane l's light and its probability.
    #[inline(always)]
    pub fn pick_lanes<const W: usize>(
        &self,
        u_bin: F32s<W>,
        u_keep: F32s<W>,
    ) -> Option<([u32; W], F32s<W>)> {
        self.table.as_ref().map(|t| t.sample_lanes(u_bin, u_keep))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(intensity: f32) -> DeltaLight {
        DeltaLight::Point(delta::PointLight {
            position: Vec3A::ZERO,
            intensity: Vec3A::splat(intensity),
        })
    }

    #[test]
    fn the_environment_gets_half_the_picks_beside_other_lights() {
        // Powers 4 and 12 (point lights of intensity 1 and 3); the environment's power is
        // irrelevant beside them, however large the scene.
        for env_power in [1e-3, 1.0, 1e9] {
            let s = LightSet::new(vec![], vec![point(1.0), point(3.0)], 10.0, Some(env_power));
            let pmf: Vec<f32> = (0..3).map(|i| s.pick_pmf(i)).collect();
            assert!((pmf[2] - 0.5).abs() < 1e-6, "{pmf:?}");
            assert!(
                (pmf[0] - 0.125).abs() < 1e-6 && (pmf[1] - 0.375).abs() < 1e-6,
                "{pmf:?}"
            );
        }
        // Alone it is always picked; without it the others keep their power shares.
        let alone = LightSet::new(vec![], vec![], 10.0, Some(5.0));
        assert_eq!(alone.pick_pmf(0), 1.0);
        let none = LightSet::new(vec![], vec![point(1.0), point(3.0)], 10.0, None);
        assert!((none.pick_pmf(0) - 0.25).abs() < 1e-6);
    }
}
