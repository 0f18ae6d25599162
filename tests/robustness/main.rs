//! Numerical robustness: ray/geometry edge cases, accumulation, deep paths, dynamic range,
//! hostile input through the API, sampler edges, scale, shading normals and property tests.
//! One test crate per folder (each is linked once); shared helpers in tests/common.

#[path = "../common/mod.rs"]
mod common;

mod compressed_meshes;
mod proptest_intersection;
mod proptest_parser;
mod ray_robustness;
mod robust_accumulation;
mod robust_deep_paths;
mod robust_dynamic_range;
mod robust_hostile_input;
mod robust_sampler_edges;
mod robust_scale;
mod robust_shading_normals;
mod subdivision;
