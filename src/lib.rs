//! wavepath: a wavefront, data-oriented CPU path tracer.
//!
//! Pipeline order (see README "Code structure"): `scene` loads and analyses the scene, `bvh` builds
//! the acceleration structure, `render` drives waves through the `wavefront` stages (generate,
//! intersect, shade, shadow, roulette + compaction), `film` accumulates, `output` writes images.

pub mod bvh;
pub mod film;
pub mod geometry;
pub mod lights;
pub mod materials;
pub mod math;
pub mod megakernel;
pub mod memory;
pub mod output;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod settings;
pub mod simd;
pub mod stats;
#[cfg(feature = "tools")]
pub mod tools;
pub mod transport;
pub mod wavefront;

pub use render::{render, Integrator, RenderOptions, RenderOutput};
pub use scene::{file::parse_scene, load_scene, Scene};
pub use settings::{Overrides, RenderSettings};
