//! The integration tests: one binary, one module per area.

mod common;
mod wavelet_cpu;
