//! The GPU backend of the CWT: the only module that imports wgpu.
//!
//! - [`context`]: [`GpuContext`], the instance, adapter, device and queue, created once, with
//!   the adapter policy of DESIGN.md §3 (hardware only for `auto`, software accepted for
//!   `gpu`) and GL ruled out (PLATFORM.md: with the Vulkan driver hidden, wgpu would
//!   otherwise pick Mesa's GL llvmpipe silently). [`list_adapters`] for `driveby devices`.
//! - [`cwt`]: [`GpuCwt`], the `wavelet::CwtBackend` on WGSL compute shaders (f32 only).
//! - [`fft`]: the host's half of the FFT transform of the fused reduction (sizes, cost
//!   model, f64 spectra).
//! - [`pipeline_cache`]: compiled pipelines kept on disk between runs
//!   (`$DRIVEBY_PIPELINE_CACHE`, else the user's cache folder).
//! - [`shaders`]: every WGSL source, validated by naga in a plain `cargo test`.
//!
//! No wgpu type leaves this module: callers see [`AdapterSummary`], [`GpuError`] and the
//! `CwtBackend` trait.

pub mod context;
pub mod cwt;
pub mod fft;
pub mod pipeline_cache;
pub mod shaders;

pub use context::{AdapterLimits, AdapterPolicy, AdapterSummary, GpuContext, list_adapters};
pub use cwt::{GpuCwt, GpuCwtOptions, IN_FLIGHT, PREFERRED_BATCH, SUBMIT_BATCH};
pub use fft::DeviceTransform;
pub use pipeline_cache::CacheLocation;

use crate::wavelet::CwtError;

/// The backends wgpu may use here: Vulkan, Metal and DX12. GL is left out on purpose
/// (PLATFORM.md, "the GL-fallback trap").
pub const BACKENDS_TRIED: &str = "Vulkan, Metal, DX12; GL is not used";

/// A failure of the GPU backend.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GpuError {
    /// No adapter matched the policy. The message says what was found and what was tried.
    #[error("{0}")]
    NoAdapter(String),
    /// The adapter was found but a device could not be opened on it.
    #[error("could not open a device on {adapter}: {reason}")]
    RequestDevice { adapter: String, reason: String },
    /// wgpu reported a validation, out-of-memory or internal error around a dispatch.
    #[error("{stage} failed ({kind} error): {message}")]
    Dispatch {
        stage: &'static str,
        kind: &'static str,
        message: String,
    },
    /// Reading results back from the device failed.
    #[error("reading back {what} failed: {reason}")]
    Map { what: &'static str, reason: String },
    /// The device was lost (driver reset, removal, out of memory at the driver level).
    #[error("the GPU device was lost: {0}")]
    DeviceLost(String),
    /// The request does not fit the adapter's limits even when split.
    #[error("{what} needs {needed}, the adapter allows {limit}")]
    TooLarge {
        what: &'static str,
        needed: u64,
        limit: u64,
    },
    /// A kernel left a result slot unwritten (the sentinel was read back).
    #[error("the {kernel} kernel left result {index} unwritten")]
    Unwritten { kernel: &'static str, index: usize },
}

impl From<GpuError> for CwtError {
    fn from(e: GpuError) -> Self {
        match e {
            GpuError::NoAdapter(m) => CwtError::NoAdapter(m),
            other => CwtError::Gpu(other.to_string()),
        }
    }
}
