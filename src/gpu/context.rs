//! The wgpu instance, adapter, device and queue, created once and shared by every plan
//! (wgpu's `repeated_compute` example), plus the adapter policy of DESIGN.md §3.
//!
//! - Only Vulkan, Metal and DX12 are enabled. PLATFORM.md: with the Vulkan ICD hidden, wgpu
//!   would otherwise fall back to Mesa's GL llvmpipe without a word, so a "no adapter" case
//!   would never be seen.
//! - Software adapters are `DeviceType::Cpu` or a known software rasteriser by name
//!   (llvmpipe / lavapipe / SwiftShader). [`AdapterPolicy::HardwareOnly`] (used by `auto`)
//!   skips them: lavapipe is about 3× slower than one CPU thread (PLATFORM.md).
//! - A device loss or an error outside an error scope is recorded by callbacks and turned
//!   into [`GpuError`] on the next call ([`GpuContext::check_healthy`]).

use std::sync::{Arc, Mutex};

use super::{BACKENDS_TRIED, GpuError};

/// Which adapters a context may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AdapterPolicy {
    /// Hardware adapters only (`--backend auto`).
    HardwareOnly,
    /// Any adapter, hardware preferred, software (lavapipe) accepted (`--backend gpu`).
    Any,
}

/// The adapter limits that bound a CWT batch (wgpu `Limits` fields of the same names).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AdapterLimits {
    pub max_storage_buffer_binding_size: u64,
    pub max_buffer_size: u64,
    pub max_compute_workgroups_per_dimension: u32,
    pub max_compute_invocations_per_workgroup: u32,
    pub max_compute_workgroup_size_x: u32,
    pub max_compute_workgroup_storage_size: u32,
    pub max_storage_buffers_per_shader_stage: u32,
}

/// One adapter as plain data (no wgpu types), for `driveby devices` and log lines.
#[derive(Debug, Clone, PartialEq)]
pub struct AdapterSummary {
    pub name: String,
    /// `Vulkan`, `Metal`, `Dx12`.
    pub backend: String,
    /// `DiscreteGpu`, `IntegratedGpu`, `VirtualGpu`, `Cpu`, `Other`.
    pub device_type: String,
    pub driver: String,
    pub driver_info: String,
    /// A software rasteriser (see the module docs).
    pub software: bool,
    pub limits: AdapterLimits,
    /// The optional features the CWT backend uses when offered: timestamp queries (its
    /// in-kernel time) and subgroup operations (its reductions).
    pub timestamp_query: bool,
    pub subgroups: bool,
}

impl AdapterSummary {
    /// `name (backend, device type[, software])`.
    pub fn describe(&self) -> String {
        format!(
            "{} ({}, {}{})",
            self.name,
            self.backend,
            self.device_type,
            if self.software { ", software" } else { "" }
        )
    }

    fn from_adapter(adapter: &wgpu::Adapter) -> Self {
        let info = adapter.get_info();
        let l = adapter.limits();
        let lower = info.name.to_lowercase();
        // Names of Mesa's and Google's software rasterisers, for drivers that report another
        // device type.
        let software = info.device_type == wgpu::DeviceType::Cpu
            || ["llvmpipe", "lavapipe", "swiftshader", "software"]
                .iter()
                .any(|s| lower.contains(s));
        Self {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: format!("{:?}", info.device_type),
            driver: info.driver.clone(),
            driver_info: info.driver_info.clone(),
            software,
            limits: AdapterLimits {
                max_storage_buffer_binding_size: l.max_storage_buffer_binding_size,
                max_buffer_size: l.max_buffer_size,
                max_compute_workgroups_per_dimension: l.max_compute_workgroups_per_dimension,
                max_compute_invocations_per_workgroup: l.max_compute_invocations_per_workgroup,
                max_compute_workgroup_size_x: l.max_compute_workgroup_size_x,
                max_compute_workgroup_storage_size: l.max_compute_workgroup_storage_size,
                max_storage_buffers_per_shader_stage: l.max_storage_buffers_per_shader_stage,
            },
            timestamp_query: adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY),
            subgroups: adapter.features().contains(wgpu::Features::SUBGROUP),
        }
    }

    /// Preference order: discrete, integrated, virtual, other hardware, then software.
    fn rank(&self) -> u8 {
        if self.software {
            return 4;
        }
        match self.device_type.as_str() {
            "DiscreteGpu" => 0,
            "IntegratedGpu" => 1,
            "VirtualGpu" => 2,
            _ => 3,
        }
    }
}

/// An instance restricted to Vulkan | Metal | DX12, honouring wgpu's environment flags
/// (`WGPU_BACKEND` can narrow the set further, never widen it to GL).
fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    desc.backends &= wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12;
    wgpu::Instance::new(desc)
}

fn adapters(instance: &wgpu::Instance) -> Vec<(AdapterSummary, wgpu::Adapter)> {
    let backends = wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12;
    let mut found: Vec<_> = pollster::block_on(instance.enumerate_adapters(backends))
        .into_iter()
        .map(|a| (AdapterSummary::from_adapter(&a), a))
        .collect();
    // Stable: equal ranks keep the driver's order.
    found.sort_by_key(|(s, _)| s.rank());
    found
}

/// Every adapter wgpu finds on Vulkan, Metal and DX12, best first (hardware before software).
pub fn list_adapters() -> Vec<AdapterSummary> {
    adapters(&instance()).into_iter().map(|(s, _)| s).collect()
}

/// A failure recorded by a device callback, reported on the next call.
type Failure = Arc<Mutex<Option<GpuError>>>;

/// Instance, adapter, device and queue (created once), with the adapter's description.
pub struct GpuContext {
    // Kept alive for the lifetime of the device.
    _instance: wgpu::Instance,
    _adapter: wgpu::Adapter,
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    summary: AdapterSummary,
    failure: Failure,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.summary)
            .finish_non_exhaustive()
    }
}

impl GpuContext {
    /// Opens a device on the best adapter the policy allows (adapters tried in the order of
    /// [`list_adapters`]; the first that opens wins).
    ///
    /// # Errors
    /// [`GpuError::NoAdapter`] saying what was found and why it was not used (no adapter;
    /// only software ones under [`AdapterPolicy::HardwareOnly`]; devices that failed to open).
    pub fn new(policy: AdapterPolicy) -> Result<Self, GpuError> {
        let instance = instance();
        let found = adapters(&instance);
        if found.is_empty() {
            return Err(GpuError::NoAdapter(format!(
                "no GPU adapter found (tried {BACKENDS_TRIED}); for a software Vulkan adapter \
                 install Mesa's lavapipe (Debian: apt-get install mesa-vulkan-drivers libvulkan1)"
            )));
        }
        let mut skipped = Vec::new();
        let mut failed = Vec::new();
        for (summary, adapter) in found {
            if policy == AdapterPolicy::HardwareOnly && summary.software {
                skipped.push(summary.describe());
                continue;
            }
            match Self::open(instance.clone(), adapter, summary.clone()) {
                Ok(ctx) => return Ok(ctx),
                Err(e) => failed.push(e.to_string()),
            }
        }
        let mut why = Vec::new();
        if !skipped.is_empty() {
            why.push(format!(
                "only software adapters found: {} (a software adapter is slower than the CPU)",
                skipped.join("; ")
            ));
        }
        if !failed.is_empty() {
            why.push(failed.join("; "));
        }
        Err(GpuError::NoAdapter(why.join("; ")))
    }

    fn open(
        instance: wgpu::Instance,
        adapter: wgpu::Adapter,
        summary: AdapterSummary,
    ) -> Result<Self, GpuError> {
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("driveby cwt device"),
            // Where the adapter has them: timestamp queries (the in-kernel time) and
            // subgroup operations (the reductions), both in `cwt`, and the pipeline cache
            // (`pipeline_cache`).
            required_features: adapter.features()
                & (wgpu::Features::TIMESTAMP_QUERY
                    | wgpu::Features::SUBGROUP
                    | wgpu::Features::PIPELINE_CACHE),
            // The adapter's own limits: the batch sizing in `cwt` reads them back.
            required_limits: adapter.limits(),
            memory_hints: wgpu::MemoryHints::Performance,
            ..Default::default()
        }))
        .map_err(|e| GpuError::RequestDevice {
            adapter: summary.describe(),
            reason: e.to_string(),
        })?;
        let failure: Failure = Arc::new(Mutex::new(None));
        let lost = Arc::clone(&failure);
        device.set_device_lost_callback(move |reason, message| {
            let mut slot = lost.lock().unwrap_or_else(|p| p.into_inner());
            slot.get_or_insert(GpuError::DeviceLost(format!("{reason:?}: {message}")));
        });
        let uncaptured = Arc::clone(&failure);
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let mut slot = uncaptured.lock().unwrap_or_else(|p| p.into_inner());
            slot.get_or_insert(GpuError::Dispatch {
                stage: "a GPU operation outside an error scope",
                kind: "uncaptured",
                message: e.to_string(),
            });
        }));
        Ok(Self {
            _instance: instance,
            _adapter: adapter,
            device,
            queue,
            summary,
            failure,
        })
    }

    /// The adapter in use.
    pub fn adapter(&self) -> &AdapterSummary {
        &self.summary
    }

    /// wgpu's description of the adapter (the pipeline cache's key is made from it).
    pub(super) fn adapter_info(&self) -> wgpu::AdapterInfo {
        self._adapter.get_info()
    }

    /// The device's limits (the adapter's, as requested).
    pub fn limits(&self) -> AdapterLimits {
        self.summary.limits
    }

    /// # Errors
    /// The device was lost, or an error escaped the error scopes, since the context was made.
    pub fn check_healthy(&self) -> Result<(), GpuError> {
        let slot = self.failure.lock().unwrap_or_else(|p| p.into_inner());
        match &*slot {
            Some(e) => Err(e.clone()),
            None => Ok(()),
        }
    }

    /// Runs `work` inside validation, out-of-memory and internal error scopes and reports
    /// the first error any of them caught.
    ///
    /// # Errors
    /// What the scopes caught, or a failure recorded by the device callbacks.
    pub(crate) fn scoped<T>(
        &self,
        stage: &'static str,
        work: impl FnOnce() -> T,
    ) -> Result<T, GpuError> {
        self.check_healthy()?;
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let internal = self.device.push_error_scope(wgpu::ErrorFilter::Internal);
        let value = work();
        // Scopes pop in reverse order of their push.
        let caught = [
            ("internal", pollster::block_on(internal.pop())),
            ("out-of-memory", pollster::block_on(oom.pop())),
            ("validation", pollster::block_on(validation.pop())),
        ];
        if let Some((kind, Some(e))) = caught.into_iter().find(|(_, e)| e.is_some()) {
            return Err(GpuError::Dispatch {
                stage,
                kind,
                message: e.to_string(),
            });
        }
        self.check_healthy()?;
        Ok(value)
    }
}
