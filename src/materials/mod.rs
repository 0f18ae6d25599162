//! Materials (BSDFs). Every BSDF works in the local shading frame: +z is the shading normal turned
//! to the side of `wo`, and `wo`, `wi` are unit vectors pointing away from the surface.
//! Contracts shared by every material:
//! - `eval(wo, wi)` is the BSDF value f(wo, wi) (no cosine), zero when `wi` is under the surface;
//! - `pdf(wo, wi)` is the solid-angle density with which `sample` returns `wi`;
//! - `sample(wo, u)` returns `None` when it cannot produce a direction (the path ends, and the
//!   failure is counted); otherwise `f` and `pdf` agree with `eval` and `pdf`.

pub mod diffuse;

use glam::Vec3A;

/// One BSDF sample, in the local frame.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wi: Vec3A,
    pub f: Vec3A,
    pub pdf: f32,
}

/// A material as the shade stage sees it.
#[derive(Clone, Debug, PartialEq)]
pub enum Material {
    Diffuse { albedo: Vec3A },
}

/// The kind of a material: the key the shade stage groups hits by.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MaterialKind {
    Diffuse,
}

impl Material {
    pub fn kind(&self) -> MaterialKind {
        match self {
            Material::Diffuse { .. } => MaterialKind::Diffuse,
        }
    }

    /// Reflectance a light path keeps at most; used to spot black (non-scattering) surfaces.
    pub fn max_albedo(&self) -> f32 {
        match self {
            Material::Diffuse { albedo } => albedo.max_element(),
        }
    }
}
