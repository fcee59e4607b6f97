//! The integration tests: one binary, one module per area.

mod cli_cwt;
mod cli_simulate;
mod common;
mod physics;
mod stats;
mod study_errors;
mod wavelet_cpu;
