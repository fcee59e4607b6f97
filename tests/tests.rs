//! The integration tests: one binary, one module per area.

mod cli_cwt;
mod common;
mod stats;
mod study_errors;
mod study_run;
mod wavelet_cpu;
