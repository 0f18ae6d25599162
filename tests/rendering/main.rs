//! Images with known answers: analytic scenes, convergence, the shipped scenes, determinism,
//! materials, lights, environments, the megakernel oracle and Mitsuba XML.
//! One test crate per folder (each is linked once); shared helpers in tests/common.

#[path = "../common/mod.rs"]
mod common;

mod analytic_scenes;
mod convergence;
mod cornell_box;
mod determinism;
mod environment;
mod filters;
mod instancing;
mod lights;
mod material_scenes;
mod materials;
mod megakernel_oracle;
mod mitsuba_xml;
