//! The integration tests: one binary, one module per area.

mod common;
mod stats;
mod wavelet_cpu;
