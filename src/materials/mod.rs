//! Materials (BSDFs). Every BSDF works in the local shading frame: +z is the shading normal turned
//! to the side of `wo`, and `wo`, `wi` are unit vectors pointing away from the surface.
//! Contracts shared by every material:
//! - `eval(wo, wi)` is the BSDF value f(wo, wi) (no cosine); zero when `wi` is under the surface,
//!   and zero for delta lobes;
//! - `pdf(wo, wi)` is the solid-angle density with which `sample` returns `wi` (zero for delta lobes);
//! - `sample` returns `None` when it cannot produce a direction (the path ends, and the failure is
//!   counted); otherwise `weight` = f |cos(wi)| / pdf (for delta lobes, the lobe's throughput), and
//!   `f`, `pdf` agree with `eval` and `pdf`.

pub mod diffuse;
pub mod metallic_roughness;
pub mod microfacet;
pub mod rough_dielectric;
pub mod specular;
pub mod texture;

use glam::Vec3A;
pub use metallic_roughness::MetallicRoughness;
pub use rough_dielectric::RoughDielectricBsdf;

/// One BSDF sample, in the local frame.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wi: Vec3A,
    /// f |cos theta_i| / pdf.
    pub weight: Vec3A,
    /// Solid-angle density; infinity for delta lobes.
    pub pdf: f32,
    pub delta: bool,
    /// Relative index of refraction crossed (1 unless the sample refracts).
    pub eta: f32,
}

/// A material as the scene stores it.
#[derive(Clone, Debug, PartialEq)]
pub enum Material {
    /// Lambertian; `texture` (an index into the scene's textures) replaces `albedo` where set.
    Diffuse {
        albedo: Vec3A,
        texture: Option<u32>,
    },
    MetallicRoughness(MetallicRoughness),
    Mirror {
        tint: Vec3A,
    },
    Dielectric {
        ior: f32,
    },
    /// A thin glass sheet (a window pane): Fresnel reflection summed over the inner bounces, the
    /// rest passes straight through (no refraction, no change of medium).
    ThinDielectric {
        ior: f32,
    },
    /// Rough glass: GGX reflection and refraction; alpha = roughness^2.
    RoughDielectric {
        ior: f32,
        roughness: f32,
    },
}

/// The kind of a material: the key the shade stage groups hits by.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MaterialKind {
    Diffuse = 0,
    MetallicRoughness = 1,
    Mirror = 2,
    Dielectric = 3,
    ThinDielectric = 4,
    RoughDielectric = 5,
}

impl MaterialKind {
    pub const COUNT: usize = 6;
    pub const ALL: [MaterialKind; 6] = [
        MaterialKind::Diffuse,
        MaterialKind::MetallicRoughness,
        MaterialKind::Mirror,
        MaterialKind::Dielectric,
        MaterialKind::ThinDielectric,
        MaterialKind::RoughDielectric,
    ];

    pub fn name(self) -> &'static str {
        match self {
            MaterialKind::Diffuse => "diffuse",
            MaterialKind::MetallicRoughness => "metallic_roughness",
            MaterialKind::Mirror => "mirror",
            MaterialKind::Dielectric => "dielectric",
            MaterialKind::ThinDielectric => "thin_dielectric",
            MaterialKind::RoughDielectric => "rough_dielectric",
        }
    }

    pub fn is_delta(self) -> bool {
        matches!(
            self,
            MaterialKind::Mirror | MaterialKind::Dielectric | MaterialKind::ThinDielectric
        )
    }
}

impl Material {
    pub fn kind(&self) -> MaterialKind {
        match self {
            Material::Diffuse { .. } => MaterialKind::Diffuse,
            Material::MetallicRoughness(_) => MaterialKind::MetallicRoughness,
            Material::Mirror { .. } => MaterialKind::Mirror,
            Material::Dielectric { .. } => MaterialKind::Dielectric,
            Material::ThinDielectric { .. } => MaterialKind::ThinDielectric,
            Material::RoughDielectric { .. } => MaterialKind::RoughDielectric,
        }
    }
}

/// A BSDF ready to shade one hit, in the local frame. Implemented once per material kind, so the
/// shade stage can run one monomorphised, branch-free kernel per kind.
pub trait Bsdf: Copy {
    const KIND: MaterialKind;
    /// Every lobe is a delta lobe: no light sampling, and the next emitter hit has MIS weight 1.
    const DELTA: bool;
    /// Delta-only BSDFs keep these defaults: no direction but the sampled one has a value.
    #[inline(always)]
    fn eval(&self, _wo: Vec3A, _wi: Vec3A) -> Vec3A {
        Vec3A::ZERO
    }
    #[inline(always)]
    fn pdf(&self, _wo: Vec3A, _wi: Vec3A) -> f32 {
        0.0
    }
    fn sample(&self, wo: Vec3A, u_lobe: f32, u: glam::Vec2) -> Option<BsdfSample>;
}

#[derive(Clone, Copy, Debug)]
pub struct DiffuseBsdf {
    pub albedo: Vec3A,
}

impl Bsdf for DiffuseBsdf {
    const KIND: MaterialKind = MaterialKind::Diffuse;
    const DELTA: bool = false;
    #[inline(always)]
    fn eval(&self, wo: Vec3A, wi: Vec3A) -> Vec3A {
        diffuse::eval(self.albedo, wo, wi)
    }
    #[inline(always)]
    fn pdf(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        diffuse::pdf(wo, wi)
    }
    #[inline(always)]
    fn sample(&self, wo: Vec3A, _u_lobe: f32, u: glam::Vec2) -> Option<BsdfSample> {
        diffuse::sample(self.albedo, wo, u)
    }
}

impl Bsdf for MetallicRoughness {
    const KIND: MaterialKind = MaterialKind::MetallicRoughness;
    const DELTA: bool = false;
    #[inline(always)]
    fn eval(&self, wo: Vec3A, wi: Vec3A) -> Vec3A {
        MetallicRoughness::eval(self, wo, wi)
    }
    #[inline(always)]
    fn pdf(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        MetallicRoughness::pdf(self, wo, wi)
    }
    #[inline(always)]
    fn sample(&self, wo: Vec3A, u_lobe: f32, u: glam::Vec2) -> Option<BsdfSample> {
        MetallicRoughness::sample(self, wo, u_lobe, u)
    }
}

#[derive(Clone, Copy, Debug)]
pub struct MirrorBsdf {
    pub tint: Vec3A,
}

impl Bsdf for MirrorBsdf {
    const KIND: MaterialKind = MaterialKind::Mirror;
    const DELTA: bool = true;
    #[inline(always)]
    fn sample(&self, wo: Vec3A, _u_lobe: f32, _u: glam::Vec2) -> Option<BsdfSample> {
        specular::sample_mirror(self.tint, wo)
    }
}

/// Smooth glass at one hit: `eta` is relative (far side over the side of wo).
#[derive(Clone, Copy, Debug)]
pub struct DielectricBsdf {
    pub eta: f32,
}

impl Bsdf for DielectricBsdf {
    const KIND: MaterialKind = MaterialKind::Dielectric;
    const DELTA: bool = true;
    #[inline(always)]
    fn sample(&self, wo: Vec3A, u_lobe: f32, _u: glam::Vec2) -> Option<BsdfSample> {
        specular::sample_dielectric(self.eta, wo, u_lobe)
    }
}

/// A thin dielectric sheet at one hit (`eta` = the sheet's index over the surroundings').
#[derive(Clone, Copy, Debug)]
pub struct ThinDielectricBsdf {
    pub eta: f32,
}

impl Bsdf for ThinDielectricBsdf {
    const KIND: MaterialKind = MaterialKind::ThinDielectric;
    const DELTA: bool = true;
    #[inline(always)]
    fn sample(&self, wo: Vec3A, u_lobe: f32, _u: glam::Vec2) -> Option<BsdfSample> {
        specular::sample_thin_dielectric(self.eta, wo, u_lobe)
    }
}

impl Bsdf for RoughDielectricBsdf {
    const KIND: MaterialKind = MaterialKind::RoughDielectric;
    const DELTA: bool = false;
    #[inline(always)]
    fn eval(&self, wo: Vec3A, wi: Vec3A) -> Vec3A {
        RoughDielectricBsdf::eval(self, wo, wi)
    }
    #[inline(always)]
    fn pdf(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        RoughDielectricBsdf::pdf(self, wo, wi)
    }
    #[inline(always)]
    fn sample(&self, wo: Vec3A, u_lobe: f32, u: glam::Vec2) -> Option<BsdfSample> {
        RoughDielectricBsdf::sample(self, wo, u_lobe, u)
    }
}
