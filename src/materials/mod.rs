//! Materials (BSDFs). Every BSDF works in the local shading frame: +z is the shading normal turned
//! to the side of `wo`, and `wo`, `wi` are unit vectors pointing away from the surface.
//! Contracts shared by every material:
//! - `eval(wo, wi)` is the BSDF value f(wo, wi) (no cosine); zero when `wi` is under the surface,
//!   and zero for delta lobes;
//! - `pdf(wo, wi)` is the solid-angle density with which `sample` returns `wi` (zero for delta lobes);
//! - `sample` returns `None` when it cannot produce a direction (the path ends, and the failure is
//!   counted); otherwise `weight` = f |cos(wi)| / pdf (for delta lobes, the lobe's throughput), and
//!   `f`, `pdf` agree with `eval` and `pdf`.

pub mod conductor;
pub mod diffuse;
pub mod metallic_roughness;
pub mod microfacet;
pub mod plastic;
pub mod rough_dielectric;
pub mod specular;
pub mod texture;

pub use conductor::{Reflectance, RoughConductor, SmoothConductor};
use glam::Vec3A;
pub use metallic_roughness::MetallicRoughness;
pub use microfacet::{Distribution, Microfacet};
pub use plastic::PlasticBsdf;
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

/// Completes a sampled reflection direction `wi` of a non-delta reflecting BSDF: its density and
/// weight from the BSDF's own `pdf` and `eval`; None below the surface or where the density fails.
#[inline(always)]
pub(crate) fn reflection_sample<B: Bsdf>(b: &B, wo: Vec3A, wi: Vec3A) -> Option<BsdfSample> {
    if wi.z <= 0.0 {
        return None;
    }
    let pdf = b.pdf(wo, wi);
    if !(pdf > 0.0 && pdf.is_finite()) {
        return None;
    }
    Some(BsdfSample {
        wi,
        weight: b.eval(wo, wi) * (wi.z / pdf),
        pdf,
        delta: false,
        eta: 1.0,
    })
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
    /// Rough glass: microfacet reflection and refraction.
    RoughDielectric {
        ior: f32,
        microfacet: Microfacet,
    },
    /// A metal: exact Fresnel of a complex index (or perfect), times `tint`; smooth without a
    /// microfacet distribution.
    Conductor {
        reflectance: Reflectance,
        tint: Vec3A,
        microfacet: Option<Microfacet>,
    },
    /// A dielectric coating over a diffuse base (Mitsuba's plastic and roughplastic).
    Plastic(PlasticBsdf),
}

/// Declares the material kinds once: each kind's enum variant, BSDF type and name. From this one
/// list come `MaterialKind` (its `ALL`, `COUNT`, `name` and feature flags, read off each BSDF's
/// constants) and `with_bsdf!`, the one place that maps a kind to its kernel type. Adding a kind
/// here without a `Bsdf` (and `transport::FromHit`) implementation does not compile.
macro_rules! material_kinds {
    ($d:tt $( $kind:ident => $bsdf:ident, $name:literal; )*) => {
        /// The kind of a material: the key the shade stage groups hits by.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum MaterialKind {
            $( $kind, )*
        }

        impl MaterialKind {
            pub const ALL: &'static [MaterialKind] = &[$( MaterialKind::$kind, )*];
            pub const COUNT: usize = MaterialKind::ALL.len();

            pub fn name(self) -> &'static str {
                match self {
                    $( MaterialKind::$kind => $name, )*
                }
            }

            /// Every lobe is a delta lobe (mirror, smooth glass).
            pub fn delta(self) -> bool {
                match self {
                    $( MaterialKind::$kind => <$bsdf as Bsdf>::DELTA, )*
                }
            }

            /// Has a microfacet lobe.
            pub fn glossy(self) -> bool {
                match self {
                    $( MaterialKind::$kind => <$bsdf as Bsdf>::GLOSSY, )*
                }
            }

            /// Refracts (changes medium): eta tracking for Russian roulette.
            pub fn transmission(self) -> bool {
                match self {
                    $( MaterialKind::$kind => <$bsdf as Bsdf>::TRANSMISSION, )*
                }
            }
        }

        /// Evaluates `$body` with the type `$B` bound to the BSDF type of material kind `$kind`.
        macro_rules! with_bsdf {
            ($d k:expr, $d B:ident => $d body:expr) => {
                match $d k {
                    $( $crate::materials::MaterialKind::$kind => {
                        type $d B = $crate::materials::$bsdf;
                        $d body
                    } )*
                }
            };
        }
        pub(crate) use with_bsdf;
    };
}

material_kinds! {$
    Diffuse => DiffuseBsdf, "diffuse";
    MetallicRoughness => MetallicRoughness, "metallic_roughness";
    Mirror => MirrorBsdf, "mirror";
    Dielectric => DielectricBsdf, "dielectric";
    ThinDielectric => ThinDielectricBsdf, "thin_dielectric";
    RoughDielectric => RoughDielectricBsdf, "rough_dielectric";
    SmoothConductor => SmoothConductor, "smooth_conductor";
    RoughConductor => RoughConductor, "rough_conductor";
    Plastic => PlasticBsdf, "plastic";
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
            Material::Conductor {
                microfacet: None, ..
            } => MaterialKind::SmoothConductor,
            Material::Conductor { .. } => MaterialKind::RoughConductor,
            Material::Plastic(_) => MaterialKind::Plastic,
        }
    }
}

/// A BSDF ready to shade one hit, in the local frame. Implemented once per material kind, so the
/// shade stage can run one monomorphised, branch-free kernel per kind.
pub trait Bsdf: Copy {
    /// Every lobe is a delta lobe: no light sampling, and the next emitter hit has MIS weight 1.
    const DELTA: bool;
    /// Has a microfacet lobe.
    const GLOSSY: bool;
    /// Refracts into another medium (eta tracking for Russian roulette).
    const TRANSMISSION: bool;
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
    const DELTA: bool = false;
    const GLOSSY: bool = false;
    const TRANSMISSION: bool = false;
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
    const DELTA: bool = false;
    const GLOSSY: bool = true;
    const TRANSMISSION: bool = false;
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
    const DELTA: bool = true;
    const GLOSSY: bool = false;
    const TRANSMISSION: bool = false;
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
    const DELTA: bool = true;
    const GLOSSY: bool = false;
    const TRANSMISSION: bool = true;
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
    const DELTA: bool = true;
    const GLOSSY: bool = false;
    const TRANSMISSION: bool = false;
    #[inline(always)]
    fn sample(&self, wo: Vec3A, u_lobe: f32, _u: glam::Vec2) -> Option<BsdfSample> {
        specular::sample_thin_dielectric(self.eta, wo, u_lobe)
    }
}

impl Bsdf for RoughDielectricBsdf {
    const DELTA: bool = false;
    const GLOSSY: bool = true;
    const TRANSMISSION: bool = true;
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

impl Bsdf for SmoothConductor {
    const DELTA: bool = true;
    const GLOSSY: bool = false;
    const TRANSMISSION: bool = false;
    #[inline(always)]
    fn sample(&self, wo: Vec3A, _u_lobe: f32, _u: glam::Vec2) -> Option<BsdfSample> {
        SmoothConductor::sample(self, wo)
    }
}

impl Bsdf for RoughConductor {
    const DELTA: bool = false;
    const GLOSSY: bool = true;
    const TRANSMISSION: bool = false;
    #[inline(always)]
    fn eval(&self, wo: Vec3A, wi: Vec3A) -> Vec3A {
        RoughConductor::eval(self, wo, wi)
    }
    #[inline(always)]
    fn pdf(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        RoughConductor::pdf(self, wo, wi)
    }
    #[inline(always)]
    fn sample(&self, wo: Vec3A, _u_lobe: f32, u: glam::Vec2) -> Option<BsdfSample> {
        RoughConductor::sample(self, wo, u)
    }
}

impl Bsdf for PlasticBsdf {
    const DELTA: bool = false;
    const GLOSSY: bool = true;
    const TRANSMISSION: bool = false;
    #[inline(always)]
    fn eval(&self, wo: Vec3A, wi: Vec3A) -> Vec3A {
        PlasticBsdf::eval(self, wo, wi)
    }
    #[inline(always)]
    fn pdf(&self, wo: Vec3A, wi: Vec3A) -> f32 {
        PlasticBsdf::pdf(self, wo, wi)
    }
    #[inline(always)]
    fn sample(&self, wo: Vec3A, u_lobe: f32, u: glam::Vec2) -> Option<BsdfSample> {
        PlasticBsdf::sample(self, wo, u_lobe, u)
    }
}
