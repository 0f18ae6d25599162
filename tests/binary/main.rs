//! The `wavepath` binary: its commands, the hostile-input suite, bench reports, interruption and
//! the examples in the docs.
//! One test crate per folder (each is linked once); shared helpers in tests/common.

#[path = "../common/mod.rs"]
mod common;

mod bench_report;
mod cli;
mod docs_examples;
mod hostile_cli;
mod interruption;
mod structure;
