//! The integration tests: one binary, one module per area.

mod common;
mod study_run;
mod wavelet_cpu;
