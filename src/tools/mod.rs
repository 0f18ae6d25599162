//! The measuring tools, kept apart from the renderer they measure (and built only with the `tools`
//! feature, on by default, which brings in clap, plotters and nv-flip): `bench` (throughput and
//! stage costs over repeated renders), `converge` (error against time as spp doubles, and setting
//! sweeps), `charts` (SVG charts of a bench report), `metrics` (MSE, relMSE, FLIP, block means) and `rays`
//! (ray dumps, and wavepath's traversal timed on them).

pub mod bench;
pub mod charts;
pub mod converge;
pub mod envmap;
pub mod metrics;
pub mod rays;
