//! The integration tests: one binary, one module per area.

mod cli_cwt;
mod common;
mod wavelet_cpu;
