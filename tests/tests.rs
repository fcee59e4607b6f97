//! The integration tests: one binary, one module per area.

mod bounds;
mod cli_cwt;
mod cli_detect;
mod cli_devices;
mod cli_export;
mod cli_plot;
mod cli_simulate;
mod combine;
mod common;
#[cfg(feature = "gpu")]
mod gpu;
mod pass_sweep;
mod physics;
mod recording;
mod safety;
mod shard;
mod stats;
mod study_errors;
mod study_run;
mod ttb2d;
mod wavelet_cpu;
