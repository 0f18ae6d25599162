//! The measuring tools, kept apart from the renderer they measure (and built only with the `tools`
//! feature, on by default, which brings in clap, plotters and nv-flip): `bench` (throughput and
//! stage costs over repeated renders), `converge` (error against time as spp doubles, and setting
//! sweeps), `charts` (SVG charts of a bench report) and `metrics` (MSE, relMSE, FLIP, block means).

pub mod bench;
pub mod charts;
pub mod converge;
pub mod envmap;
pub mod metrics;
