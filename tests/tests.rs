//! The integration tests: one binary, one module per area.

mod cli_devices;
mod common;
#[cfg(feature = "gpu")]
mod gpu;
mod wavelet_cpu;
