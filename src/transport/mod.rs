//! Light transport shared by both integrators, with no knowledge of how paths are stored: the
//! render plan, the camera ray of a (pixel, sample), material construction at a hit, the shading of
//! one path vertex and Russian roulette. The wavefront stages run these over SoA queues; the
//! megakernel runs them one path at a time, on the same random numbers, so both give the same image.

pub mod bsdf_at_hit;
pub mod camera_ray;
pub mod plan;
pub mod roulette;
pub mod vertex;

pub use bsdf_at_hit::FromHit;
pub use camera_ray::{camera_ray, camera_rays_lanes};
pub use plan::RenderPlan;
pub use roulette::{russian_roulette, RR_CAP_DEPTH, RR_MAX_SURVIVAL};
pub use vertex::{
    add, add_emission, add_escaped, sample_picked_light, shade_miss, shade_surface, shade_vertex,
    LightSample, PathState, VertexResult, SHADOW_TMAX,
};
