//! Material construction at a hit: `FromHit` turns the scene's stored `Material` into the BSDF
//! value of one kind (texture lookups, the side-dependent relative IOR). Reads the scene and the
//! hit; writes nothing.

use crate::bvh::Hit;
use crate::materials::{
    Bsdf, DielectricBsdf, DiffuseBsdf, Material, MetallicRoughness, MirrorBsdf, PlasticBsdf,
    RoughConductor, RoughDielectricBsdf, SmoothConductor, ThinDielectricBsdf,
};
use crate::scene::Scene;

/// Builds a kind's BSDF at a hit. `front`: the ray arrived on the side the geometric normal faces.
pub trait FromHit: Bsdf {
    fn from_hit(scene: &Scene, m: &Material, hit: &Hit, front: bool) -> Self;
}

impl FromHit for DiffuseBsdf {
    #[inline(always)]
    fn from_hit(scene: &Scene, m: &Material, hit: &Hit, _front: bool) -> Self {
        match *m {
            Material::Diffuse {
                texture: Some(t), ..
            } => DiffuseBsdf {
                albedo: scene.textures[t as usize].lookup(scene.uv(hit)),
            },
            Material::Diffuse { albedo, .. } => DiffuseBsdf { albedo },
            _ => unreachable!("diffuse kernel given {m:?}"),
        }
    }
}

impl FromHit for MetallicRoughness {
    #[inline(always)]
    fn from_hit(_: &Scene, m: &Material, _: &Hit, _: bool) -> Self {
        match *m {
            Material::MetallicRoughness(mr) => mr,
            _ => unreachable!("metallic_roughness kernel given {m:?}"),
        }
    }
}

impl FromHit for MirrorBsdf {
    #[inline(always)]
    fn from_hit(_: &Scene, m: &Material, _: &Hit, _: bool) -> Self {
        match *m {
            Material::Mirror { tint } => MirrorBsdf { tint },
            _ => unreachable!("mirror kernel given {m:?}"),
        }
    }
}

impl FromHit for DielectricBsdf {
    #[inline(always)]
    fn from_hit(_: &Scene, m: &Material, _: &Hit, front: bool) -> Self {
        match *m {
            Material::Dielectric { ior } => DielectricBsdf {
                eta: if front { ior } else { 1.0 / ior },
            },
            _ => unreachable!("dielectric kernel given {m:?}"),
        }
    }
}

impl FromHit for RoughDielectricBsdf {
    #[inline(always)]
    fn from_hit(_: &Scene, m: &Material, _: &Hit, front: bool) -> Self {
        match *m {
            Material::RoughDielectric { ior, microfacet } => RoughDielectricBsdf {
                eta: if front { ior } else { 1.0 / ior },
                microfacet,
            },
            _ => unreachable!("rough dielectric kernel given {m:?}"),
        }
    }
}

impl FromHit for ThinDielectricBsdf {
    #[inline(always)]
    fn from_hit(_: &Scene, m: &Material, _: &Hit, _: bool) -> Self {
        match *m {
            Material::ThinDielectric { ior } => ThinDielectricBsdf { eta: ior },
            _ => unreachable!("thin dielectric kernel given {m:?}"),
        }
    }
}

impl FromHit for SmoothConductor {
    #[inline(always)]
    fn from_hit(_: &Scene, m: &Material, _: &Hit, _: bool) -> Self {
        match *m {
            Material::Conductor {
                reflectance, tint, ..
            } => SmoothConductor { reflectance, tint },
            _ => unreachable!("smooth conductor kernel given {m:?}"),
        }
    }
}

impl FromHit for RoughConductor {
    #[inline(always)]
    fn from_hit(_: &Scene, m: &Material, _: &Hit, _: bool) -> Self {
        match *m {
            Material::Conductor {
                reflectance,
                tint,
                microfacet: Some(microfacet),
            } => RoughConductor {
                reflectance,
                tint,
                microfacet,
            },
            _ => unreachable!("rough conductor kernel given {m:?}"),
        }
    }
}

impl FromHit for PlasticBsdf {
    #[inline(always)]
    fn from_hit(_: &Scene, m: &Material, _: &Hit, _: bool) -> Self {
        match *m {
            Material::Plastic(p) => p,
            _ => unreachable!("plastic kernel given {m:?}"),
        }
    }
}
