//! Sampling: the keyed random-number streams, warps from the unit square to shapes and
//! directions, discrete alias tables, and the chi-square harness that tests them.

pub mod alias;
pub mod chi2;
pub mod filter;
pub mod padded;
pub mod rng;
pub mod warps;

pub use alias::AliasTable;
pub use rng::{path_key, path_key_for, sample_1d, samples, Dim, SamplerKind};
