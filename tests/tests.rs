//! The integration tests: one binary, one module per area.

mod common;
mod study_errors;
mod wavelet_cpu;
