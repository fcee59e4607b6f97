//! [`GpuCwt`]: the Mexican-hat CWT on WGSL compute shaders (`shaders/cwt_mexican_hat.wgsl`),
//! an implementation of [`CwtBackend`] in f32.
//!
//! Per scale s the kernel evaluates the plan's FIR in correlation form
//! `W[b][s][n] = Σ_j taps_s[j] · x_b[n + j − centre_s]` (x = 0 outside the signal) for the
//! samples of a window. The taps come from [`CwtPlan::filters`], built on the CPU in f64 and
//! rounded once to f32, so the kernel does only `+` and `*` (STYLE.md §E).
//!
//! Lifetimes: the device and the three pipelines are made once per [`GpuCwt`]; a plan's
//! filter bank and its working buffers are made on its first use and reused (a small cache
//! keyed by the plan's scales, length and discretisation); buffers grow when a call needs
//! more. A batch is split into dispatches that fit the adapter's limits
//! (`max_storage_buffer_binding_size`, `max_buffer_size`, workgroups per dimension, and
//! [`GpuCwtOptions::max_dispatch_bytes`]); a transform whose map of one signal does not fit is
//! split over scales as well.
//!
//! `combination_peaks` (the fused combination reduction, [`crate::wavelet::combine`]) runs
//! `combine_partial` (per workgroup: one tile of one scale of one realisation, its M maps in
//! registers, every row of the table reduced against them: max |R + Σ w·W| and argmax) and
//! `peaks_final` (per realisation and row); only B × K candidates are read back, the
//! reference stack is uploaded once per table. `peaks` is the same kernel with one signal
//! per realisation. Only the reach of the window ([`CwtPlan::reach`]: the samples its
//! coefficients read) of each signal is converted and uploaded, as a plan of that length
//! whose window starts where the window does in the reach; peaks are reported in the whole
//! signal's samples. Every read-back waits for its own submission with a timeout
//! ([`GpuCwtOptions::poll_timeout`]) and the result slots are poisoned (NaN) before each
//! dispatch.
//!
//! **In flight.** A call of the fused reduction is cut into submissions of at most
//! [`SUBMIT_BATCH`] realisations (fewer where the adapter's binding or the dispatch cap
//! says so), and up to [`IN_FLIGHT`] of them are on the queue at once: submission i is
//! written into frame i mod [`IN_FLIGHT`] (its own signals or spectra, maps, partials,
//! peaks, staging and uniforms: `Frame`) while the earlier ones run, and before a frame is
//! written again its previous submission is waited for by its submission index and read
//! back. So the host's work on one submission (the f64 spectra, the f32 conversion, the
//! upload) overlaps the device's on the ones before it, and nothing waits on the whole
//! queue. The engine asks for [`PREFERRED_BATCH`] = [`IN_FLIGHT`] × [`SUBMIT_BATCH`]
//! realisations per call. Each realisation's peaks depend on its own signals only, so they
//! are the same bits however a call is cut (tested); after a failed submission the ones
//! still in flight are abandoned (their maps cancelled) and the error returned.
//!
//! **Two transforms.** The fused reduction's maps come from one of two kernels
//! ([`GpuCwtOptions::transform`], [`DeviceTransform`]): the direct FIR inside
//! `combine_partial` (above), or the FFT (`shaders/cwt_fft.wgsl`, host side in
//! [`super::fft`]): per realisation the host forms the spectrum of z = a + i·b of two
//! unit-noise signals in f64 (one forward FFT per pair), and per (scale, pair, realisation)
//! one workgroup multiplies it by the scale's filter spectrum and inverts it in workgroup
//! memory, writing the window's two map rows to a device buffer that `combine_stored`
//! then reduces exactly as `combine_partial` does; the maps are never read back. `Auto`
//! takes the FFT where its size fits the adapter's workgroup memory and the cost model of
//! [`super::fft`] says it needs a third of the direct kernel's operations or fewer (on
//! bowe2015: 1/6, so the FFT); the choice depends on the plan, the table's signals per
//! realisation and the adapter only — not on the batch or the dispatch cap — so the same
//! study gives the same peaks however it is batched. The two agree to f32 rounding (the
//! FFT's error is relative to the signal's norm, the FIR's to the coefficient's; tested
//! against the f64 oracle at 1e-5, ties included).
//!
//! **Subgroups.** Where the adapter has `Features::SUBGROUP` (requested whenever offered;
//! lavapipe has it), the workgroup reductions of `combine_partial` and `peaks_final` take
//! each subgroup's maximum and its first index with `subgroupMax` / `subgroupMin` and fold
//! one candidate per subgroup (`shaders/reduce_subgroups.wgsl`: three barriers per row
//! instead of the tree's seven at 64 threads); otherwise, or with
//! [`GpuCwtOptions::subgroups`] off, the tree in workgroup memory
//! (`shaders/reduce_shared.wgsl`). The same peaks bit for bit, ties included (tested).
//!
//! **In-kernel time.** Where the adapter has `TIMESTAMP_QUERY` (the context requests it
//! whenever offered; Mesa's lavapipe has it), every compute pass writes a timestamp at its
//! start and end; they are resolved into the read-back's staging buffer after the results
//! (one submission, no extra wait) and their difference, times the queue's timestamp
//! period, is added to [`GpuCwt::kernel_time`] ([`CwtBackend::device_time`]). A study
//! reports the sum over its run (`timings_s.gpu_kernels` in `manifest.json`, a `gpu kernels`
//! line of `driveby run`): the device's share of the CWT and statistics phases, against
//! which a benchmark's coefficient count gives the achieved throughput.

use std::ops::Range;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::GpuError;
use super::context::{AdapterPolicy, GpuContext};
use super::fft::{self, DeviceTransform, FftParams, FftTables};
use super::pipeline_cache::{CacheLocation, DiskCache};
use super::shaders;
use crate::wavelet::{
    Combinations, CwtBackend, CwtError, CwtPlan, Discretisation, Fir, Peak, Precision,
};

/// The bind group every entry point uses.
pub const GROUP: u32 = 0;

/// `(name in the WGSL, binding)` of every resource; checked against the shader by naga.
pub const BINDINGS: &[(&str, u32)] = &[
    ("params", binding::PARAMS),
    ("signals", binding::SIGNALS),
    ("taps", binding::TAPS),
    ("scale_info", binding::SCALE_INFO),
    ("coefficients", binding::COEFFICIENTS),
    ("reference", binding::REFERENCE),
    ("weights", binding::WEIGHTS),
    ("partials", binding::PARTIALS),
    ("peaks", binding::PEAKS),
    ("row_reference", binding::ROW_REFERENCE),
];

/// Binding numbers in group [`GROUP`] (see the WGSL's declarations).
pub mod binding {
    pub const PARAMS: u32 = 0;
    pub const SIGNALS: u32 = 1;
    pub const TAPS: u32 = 2;
    pub const SCALE_INFO: u32 = 3;
    pub const COEFFICIENTS: u32 = 4;
    pub const REFERENCE: u32 = 5;
    pub const WEIGHTS: u32 = 6;
    pub const PARTIALS: u32 = 7;
    pub const PEAKS: u32 = 8;
    pub const ROW_REFERENCE: u32 = 9;
}

/// The WGSL's `OUTPUTS_PER_THREAD` (checked by the naga test): samples per thread.
pub const OUTPUTS_PER_THREAD: u32 = 5;
/// The WGSL's `TAP_CHUNK` (checked by the naga test): taps per workgroup-memory chunk.
pub const TAP_CHUNK: u32 = 260;
/// The WGSL's `MAX_COMBINE_SIGNALS` (checked by the naga test): signals per realisation the
/// fused combination kernel holds in registers; more go through the default path.
pub const MAX_COMBINE_SIGNALS: u32 = 4;
/// The most realisations one submission of the fused reduction carries: 1024, so that one
/// submission of bowe2015's shape (41 scales × 360 samples × 2 signals, 155 rows) carries
/// ≈ 30 M coefficients.
pub const SUBMIT_BATCH: usize = 1024;
/// Submissions of the fused reduction one call keeps in flight (module docs, "In
/// flight"): each has its own working buffers (`Frame`).
pub const IN_FLIGHT: usize = 3;
/// Realisations per call of the fused reductions the GPU asks the study engine for
/// ([`CwtBackend::preferred_batch`]): [`IN_FLIGHT`] submissions of [`SUBMIT_BATCH`].
pub const PREFERRED_BATCH: usize = IN_FLIGHT * SUBMIT_BATCH;
/// The WGSL's `NO_INDEX`: the index of a candidate no kernel wrote.
const NO_INDEX: u32 = u32::MAX;

/// The uniform `Params` of the WGSL, field for field.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct Params {
    pub len: u32,
    pub window_start: u32,
    pub window_len: u32,
    pub scale_count: u32,
    pub scale_begin: u32,
    pub signal_count: u32,
    pub weight_count: u32,
    pub tiles: u32,
    pub combine_signals: u32,
    pub unused0: u32,
    pub unused1: u32,
    pub unused2: u32,
}

/// The WGSL's `ScaleInfo`: one scale's slice of the tap array.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct ScaleInfo {
    offset: u32,
    len: u32,
    centre: u32,
    unused: u32,
}

/// The WGSL's `Candidate`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct Candidate {
    value: f32,
    index: u32,
}

/// Tuning and test knobs of [`GpuCwt`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GpuCwtOptions {
    /// Threads per workgroup (a power of two; clamped to the adapter's limits).
    pub workgroup_size: u32,
    /// Largest buffer one dispatch binds, bytes (also capped by the adapter's limits).
    /// Smaller values split batches into more dispatches.
    pub max_dispatch_bytes: u64,
    /// Fill the device's coefficient buffer with NaN before every transform dispatch, so a
    /// kernel that never ran shows up as NaN rather than zeros (tests; costs an upload).
    pub poison_outputs: bool,
    /// The longest a read-back waits for its submission before it fails with
    /// [`GpuError::Map`] (a hung or lost device is an error, never a wait forever).
    pub poll_timeout: std::time::Duration,
    /// Reduce a workgroup's candidates with subgroup operations where the device has them
    /// (`shaders/reduce_subgroups.wgsl`); `false` always uses the tree in workgroup memory
    /// (`shaders/reduce_shared.wgsl`). The same peaks either way (tested).
    pub subgroups: bool,
    /// Which transform forms the fused reduction's maps (module docs, "Two transforms").
    pub transform: DeviceTransform,
    /// Submissions of the fused reduction on the queue at once, 1 to [`IN_FLIGHT`] (module
    /// docs, "In flight"; 1: each waited for before the next is written, the benchmark's
    /// baseline). The same peaks either way.
    pub in_flight: usize,
}

impl Default for GpuCwtOptions {
    fn default() -> Self {
        Self {
            // 64 threads × 5 samples = 320-sample tiles: two warps / one wavefront, small
            // enough that short windows still fill the grid.
            workgroup_size: 64,
            // 256 MiB: large enough to keep a GPU busy per dispatch, small enough to leave
            // room on a shared device (the same size as the PLATFORM.md example batch).
            max_dispatch_bytes: 256 << 20,
            poison_outputs: false,
            // Far above any one submission here (lavapipe's largest test batch takes
            // seconds), short enough that a hung device ends a run.
            poll_timeout: std::time::Duration::from_secs(120),
            subgroups: true,
            transform: DeviceTransform::Auto,
            in_flight: IN_FLIGHT,
        }
    }
}

/// What identifies a plan's filter bank: the filters follow from these.
#[derive(Debug, Clone, PartialEq)]
struct PlanKey {
    len: usize,
    discretisation: Discretisation,
    scales: Vec<u64>,
}

impl PlanKey {
    fn of(plan: &CwtPlan) -> Self {
        Self {
            len: plan.len(),
            discretisation: plan.discretisation(),
            scales: plan.scales().iter().map(|s| s.to_bits()).collect(),
        }
    }
}

/// A batch cut to the reach of its window: what is uploaded (module docs).
struct Reach<'a> {
    /// Each signal's reach (the batch itself when the reach is the whole signal).
    signals: std::borrow::Cow<'a, [f64]>,
    /// The plan's key at the reach's length.
    key: PlanKey,
    /// The reach's first sample in the whole signal.
    offset: usize,
    /// The window in the reach's samples.
    window: Range<usize>,
}

/// `signals` (a batch of `plan`'s) cut to the reach of `window` ([`CwtPlan::reach`]).
fn cut_to_reach<'a>(plan: &CwtPlan, signals: &'a [f64], window: &Range<usize>) -> Reach<'a> {
    let reach = plan.reach(window);
    let mut key = PlanKey::of(plan);
    key.len = reach.len();
    let cut = if reach.len() == plan.len() {
        signals.into()
    } else {
        signals
            .chunks_exact(plan.len())
            .flat_map(|x| &x[reach.clone()])
            .copied()
            .collect()
    };
    Reach {
        signals: cut,
        key,
        offset: reach.start,
        window: window.start - reach.start..window.end - reach.start,
    }
}

/// A buffer that is reused and grown on demand.
struct Slot {
    label: &'static str,
    usage: wgpu::BufferUsages,
    buffer: Option<wgpu::Buffer>,
}

impl Slot {
    fn new(label: &'static str, usage: wgpu::BufferUsages) -> Self {
        Self {
            label,
            usage,
            buffer: None,
        }
    }

    /// A buffer of at least `size` bytes (rounded up to 4; at least 16).
    fn ensure(&mut self, device: &wgpu::Device, size: u64) -> &wgpu::Buffer {
        let size = size.max(16).next_multiple_of(4);
        if self.buffer.as_ref().is_none_or(|b| b.size() < size) {
            self.buffer = Some(device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(self.label),
                size,
                usage: self.usage,
                mapped_at_creation: false,
            }));
        }
        self.buffer.as_ref().expect("just created")
    }
}

/// A plan's filter bank on the device, the buffers every submission of a call reads, and
/// the working buffers of each submission in flight.
struct Prepared {
    key: PlanKey,
    taps: wgpu::Buffer,
    scale_info: wgpu::Buffer,
    weights: Slot,
    /// The fused combination reduction's reference stack (f32) and row table.
    stack: Slot,
    row_reference: Slot,
    /// The stack now in `stack`: the table's shared allocation (kept, so the pointer
    /// cannot be reused by another), uploaded once for every batch of its group.
    resident: Option<std::sync::Arc<[f64]>>,
    /// The FFT transform's tables on the device, made on its first use.
    fft: Option<PreparedFft>,
    /// One set of working buffers per submission in flight ([`IN_FLIGHT`]; the plain
    /// transform uses the first): a frame is written again only after its last submission
    /// was read back.
    frames: Vec<Frame>,
}

/// The working buffers of one submission (module docs, "In flight"); they grow on demand,
/// so a call of one submission makes only the first frame's.
struct Frame {
    params: wgpu::Buffer,
    fft_params: wgpu::Buffer,
    signals: Slot,
    /// The plain transform's coefficients, or the FFT transform's window maps.
    coefficients: Slot,
    partials: Slot,
    peaks: Slot,
    staging: Slot,
    /// The realisations' spectra (the FFT transform's input).
    spectra: Slot,
}

impl Frame {
    fn new(device: &wgpu::Device) -> Self {
        let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let uniform = |label, size| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        Self {
            params: uniform("cwt params", size_of::<Params>() as u64),
            fft_params: uniform("cwt fft params", size_of::<FftParams>() as u64),
            signals: Slot::new("cwt signals", storage),
            coefficients: Slot::new("cwt coefficients", storage | wgpu::BufferUsages::COPY_SRC),
            partials: Slot::new("cwt partial peaks", storage),
            peaks: Slot::new("cwt peaks", storage | wgpu::BufferUsages::COPY_SRC),
            staging: Slot::new(
                "cwt readback",
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            spectra: Slot::new("cwt fft spectra", storage),
        }
    }
}

/// A submission whose results are not read back yet ([`GpuCwt::submit`]).
struct Pending {
    stage: &'static str,
    index: wgpu::SubmissionIndex,
    staging: wgpu::Buffer,
    bytes: u64,
    mapped: std::sync::mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>,
}

/// A plan's FFT tables, on the host and on the device.
struct PreparedFft {
    tables: FftTables,
    wavelets: wgpu::Buffer,
    twiddles: wgpu::Buffer,
}

/// What every submission of one fused-reduction call reads ([`GpuCwt::submit_combination`]).
struct Shared<'a> {
    taps: &'a wgpu::Buffer,
    scale_info: &'a wgpu::Buffer,
    stack: &'a wgpu::Buffer,
    weights: &'a wgpu::Buffer,
    rows: &'a wgpu::Buffer,
    /// The FFT transform's pipeline and tables, where it forms the maps.
    fft: Option<(&'a FftPipeline, &'a PreparedFft)>,
}

/// The shape of one fused-reduction call: signal length (of the reach), signals per
/// realisation, window, and the workgroup counts and partial bytes per realisation.
struct Call {
    len: usize,
    m: usize,
    window: Range<usize>,
    scales: u32,
    tiles: u32,
    weight_count: u32,
    partial_bytes: u64,
}

/// Plans kept on the device at once (a study uses one or two).
const CACHED_PLANS: usize = 4;

struct Pipelines {
    transform: (wgpu::ComputePipeline, wgpu::BindGroupLayout),
    last: (wgpu::ComputePipeline, wgpu::BindGroupLayout),
    combine: (wgpu::ComputePipeline, wgpu::BindGroupLayout),
    stored: (wgpu::ComputePipeline, wgpu::BindGroupLayout),
}

/// The GPU CWT backend (f32).
pub struct GpuCwt {
    ctx: GpuContext,
    pipelines: Pipelines,
    workgroup_size: u32,
    options: GpuCwtOptions,
    plans: Mutex<Vec<Prepared>>,
    submissions: AtomicUsize,
    /// Timestamp queries around every compute pass, where the device has them.
    timing: Option<Timing>,
    /// The reductions use subgroup operations ([`GpuCwtOptions::subgroups`]).
    subgroups: bool,
    /// The FFT pipelines made so far, by log₂ of their size.
    fft_pipelines: Mutex<Vec<(u32, std::sync::Arc<FftPipeline>)>>,
    /// Dispatch chunks whose maps the FFT transform formed.
    fft_batches: AtomicUsize,
    /// The most submissions that were in flight at once.
    max_in_flight: AtomicUsize,
    /// The on-disk pipeline cache every pipeline is made through, where there is one.
    cache: Option<DiskCache>,
}

/// `fft_maps` of `shaders/cwt_fft.wgsl` at one size.
struct FftPipeline {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
}

/// The query set and resolve buffer of the in-kernel timing (module docs, "In-kernel
/// time"), two timestamps per frame, and the total so far. Used only under the plans'
/// lock, like every dispatch.
struct Timing {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    /// Nanoseconds per timestamp tick (`Queue::get_timestamp_period`).
    period_ns: f64,
    total_ns: AtomicU64,
}

/// Bytes of the two resolved timestamps appended to a read-back.
const STAMP_BYTES: u64 = 16;
/// Where frame i's timestamps are resolved: at i × this (wgpu's alignment for a resolve).
const RESOLVE_STRIDE: u64 = wgpu::QUERY_RESOLVE_BUFFER_ALIGNMENT;

impl std::fmt::Debug for GpuCwt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuCwt")
            .field("ctx", &self.ctx)
            .field("workgroup_size", &self.workgroup_size)
            .field("options", &self.options)
            .finish_non_exhaustive()
    }
}

fn layout_entry(binding: u32, ty: wgpu::BufferBindingType) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

const UNIFORM: wgpu::BufferBindingType = wgpu::BufferBindingType::Uniform;
const READ: wgpu::BufferBindingType = wgpu::BufferBindingType::Storage { read_only: true };
const WRITE: wgpu::BufferBindingType = wgpu::BufferBindingType::Storage { read_only: false };

impl GpuCwt {
    /// Opens a device under `policy` with default options.
    ///
    /// # Errors
    /// No adapter matches, or the device or the pipelines cannot be created.
    pub fn new(policy: AdapterPolicy) -> Result<Self, GpuError> {
        Self::with_options(GpuContext::new(policy)?, GpuCwtOptions::default())
    }

    /// Builds the pipelines on an open context, through the pipeline cache the environment
    /// names ([`CacheLocation::from_env`]).
    ///
    /// # Errors
    /// A workgroup size that is not a power of two, or pipeline creation failed.
    pub fn with_options(ctx: GpuContext, options: GpuCwtOptions) -> Result<Self, GpuError> {
        Self::with_cache(ctx, options, &CacheLocation::from_env())
    }

    /// [`Self::with_options`] with the pipeline cache at `cache` ([`super::pipeline_cache`]).
    ///
    /// # Errors
    /// As [`Self::with_options`].
    pub fn with_cache(
        ctx: GpuContext,
        options: GpuCwtOptions,
        cache: &CacheLocation,
    ) -> Result<Self, GpuError> {
        let limits = ctx.limits();
        let workgroup_size = options
            .workgroup_size
            .min(limits.max_compute_invocations_per_workgroup)
            .min(limits.max_compute_workgroup_size_x)
            .max(1);
        if !workgroup_size.is_power_of_two() {
            return Err(GpuError::TooLarge {
                what: "workgroup size (must be a power of two)",
                needed: u64::from(workgroup_size),
                limit: u64::from(workgroup_size.next_power_of_two() / 2),
            });
        }
        // Workgroup memory of the WGSL: segment (TILE + TAP_CHUNK − 1 f32), tap chunk,
        // best values and indices.
        let storage = 4 * (workgroup_size * OUTPUTS_PER_THREAD + TAP_CHUNK - 1)
            + 4 * TAP_CHUNK
            + 8 * workgroup_size;
        if storage > limits.max_compute_workgroup_storage_size {
            return Err(GpuError::TooLarge {
                what: "workgroup storage, bytes",
                needed: u64::from(storage),
                limit: u64::from(limits.max_compute_workgroup_storage_size),
            });
        }
        let subgroups =
            options.subgroups && ctx.device.features().contains(wgpu::Features::SUBGROUP);
        let cache = DiskCache::open(&ctx.device, &ctx.adapter_info(), cache);
        let pipelines = ctx.scoped("creating the CWT pipelines", || {
            Self::pipelines(
                &ctx.device,
                workgroup_size,
                subgroups,
                cache.as_ref().map(|c| &c.cache),
            )
        })?;
        if let Some(c) = &cache {
            c.save();
        }
        let timing = ctx
            .device
            .features()
            .contains(wgpu::Features::TIMESTAMP_QUERY)
            .then(|| Timing {
                set: ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some("cwt kernel timestamps"),
                    ty: wgpu::QueryType::Timestamp,
                    count: 2 * IN_FLIGHT as u32,
                }),
                resolve: ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("cwt kernel timestamps (resolved)"),
                    size: RESOLVE_STRIDE * IN_FLIGHT as u64,
                    usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                    mapped_at_creation: false,
                }),
                period_ns: f64::from(ctx.queue.get_timestamp_period()),
                total_ns: AtomicU64::new(0),
            });
        Ok(Self {
            ctx,
            pipelines,
            workgroup_size,
            options,
            plans: Mutex::new(Vec::new()),
            submissions: AtomicUsize::new(0),
            timing,
            subgroups,
            fft_pipelines: Mutex::new(Vec::new()),
            fft_batches: AtomicUsize::new(0),
            max_in_flight: AtomicUsize::new(0),
            cache,
        })
    }

    /// Whether the reductions use subgroup operations (the option, where the device has
    /// them).
    pub fn uses_subgroups(&self) -> bool {
        self.subgroups
    }

    /// The device's time inside this backend's compute passes so far (timestamp queries at
    /// the start and end of every pass), or `None` where the adapter has no
    /// `TIMESTAMP_QUERY` (module docs, "In-kernel time").
    pub fn kernel_time(&self) -> Option<std::time::Duration> {
        self.timing
            .as_ref()
            .map(|t| std::time::Duration::from_nanos(t.total_ns.load(Ordering::Relaxed)))
    }

    /// The timestamp writes of a pass in frame `frame`: index 2·frame at its start, the
    /// next at its end.
    fn timestamp_writes(&self, frame: usize) -> Option<wgpu::ComputePassTimestampWrites<'_>> {
        let first = 2 * frame as u32;
        self.timing
            .as_ref()
            .map(|t| wgpu::ComputePassTimestampWrites {
                query_set: &t.set,
                beginning_of_pass_write_index: Some(first),
                end_of_pass_write_index: Some(first + 1),
            })
    }

    /// Where a read-back of `bytes` puts the two timestamps: the next multiple of 8.
    fn stamp_offset(bytes: u64) -> u64 {
        bytes.next_multiple_of(8)
    }

    /// The staging bytes a read-back of `bytes` needs (with the timestamps, if any).
    fn staging_len(&self, bytes: u64) -> u64 {
        match self.timing {
            Some(_) => Self::stamp_offset(bytes) + STAMP_BYTES,
            None => bytes,
        }
    }

    /// The file of the pipeline cache in use, if any ([`super::pipeline_cache`]).
    pub fn pipeline_cache(&self) -> Option<&std::path::Path> {
        self.cache.as_ref().map(DiskCache::path)
    }

    fn pipelines(
        device: &wgpu::Device,
        workgroup_size: u32,
        subgroups: bool,
        cache: Option<&wgpu::PipelineCache>,
    ) -> Pipelines {
        use binding::*;
        let cwt = shaders::cwt_module(subgroups);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(&cwt.name),
            source: wgpu::ShaderSource::Wgsl(cwt.source.into()),
        });
        let constants = [("WORKGROUP_SIZE", f64::from(workgroup_size))];
        let make = |label: &'static str,
                    entry: &'static str,
                    entries: &[wgpu::BindGroupLayoutEntry]| {
            let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(label),
                entries,
            });
            let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(label),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
            let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(label),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &constants,
                    // Every workgroup variable is written before it is read.
                    zero_initialize_workgroup_memory: false,
                },
                cache,
            });
            (pipeline, layout)
        };
        let transform = make(
            "cwt transform",
            "transform",
            &[
                layout_entry(PARAMS, UNIFORM),
                layout_entry(SIGNALS, READ),
                layout_entry(TAPS, READ),
                layout_entry(SCALE_INFO, READ),
                layout_entry(COEFFICIENTS, WRITE),
            ],
        );
        let last = make(
            "cwt peaks_final",
            "peaks_final",
            &[
                layout_entry(PARAMS, UNIFORM),
                layout_entry(PARTIALS, WRITE),
                layout_entry(PEAKS, WRITE),
            ],
        );
        let combine = make(
            "cwt combine_partial",
            "combine_partial",
            &[
                layout_entry(PARAMS, UNIFORM),
                layout_entry(SIGNALS, READ),
                layout_entry(TAPS, READ),
                layout_entry(SCALE_INFO, READ),
                layout_entry(REFERENCE, READ),
                layout_entry(WEIGHTS, READ),
                layout_entry(PARTIALS, WRITE),
                layout_entry(ROW_REFERENCE, READ),
            ],
        );
        let stored = make(
            "cwt combine_stored",
            "combine_stored",
            &[
                layout_entry(PARAMS, UNIFORM),
                layout_entry(COEFFICIENTS, WRITE),
                layout_entry(REFERENCE, READ),
                layout_entry(WEIGHTS, READ),
                layout_entry(PARTIALS, WRITE),
                layout_entry(ROW_REFERENCE, READ),
            ],
        );
        Pipelines {
            transform,
            last,
            combine,
            stored,
        }
    }

    /// Threads per FFT workgroup: [`fft::FFT_THREADS`] within the adapter's limits.
    fn fft_threads(&self) -> u32 {
        let l = self.ctx.limits();
        fft::FFT_THREADS
            .min(l.max_compute_invocations_per_workgroup)
            .min(l.max_compute_workgroup_size_x)
            .max(1)
    }

    /// The `fft_maps` pipeline of size 2^`log2`, made on first use.
    fn fft_pipeline(&self, log2: u32) -> Result<std::sync::Arc<FftPipeline>, GpuError> {
        let mut made = self.fft_pipelines.lock().unwrap_or_else(|p| p.into_inner());
        if let Some((_, p)) = made.iter().find(|(l, _)| *l == log2) {
            return Ok(p.clone());
        }
        let device = &self.ctx.device;
        let threads = f64::from(self.fft_threads());
        let p = self.ctx.scoped("creating the FFT pipeline", || {
            use fft::binding::*;
            let m = shaders::fft_module(log2);
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(&m.name),
                source: wgpu::ShaderSource::Wgsl(m.source.into()),
            });
            let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("cwt fft_maps"),
                entries: &[
                    layout_entry(PARAMS, UNIFORM),
                    layout_entry(SPECTRA, READ),
                    layout_entry(WAVELETS, READ),
                    layout_entry(TWIDDLES, READ),
                    layout_entry(MAPS, WRITE),
                ],
            });
            let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("cwt fft_maps"),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
            let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("cwt fft_maps"),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some("fft_maps"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &[("FFT_THREADS", threads)],
                    // The buffer is written in full (the bit-reversed load) before any read.
                    zero_initialize_workgroup_memory: false,
                },
                cache: self.cache.as_ref().map(|c| &c.cache),
            });
            FftPipeline { pipeline, layout }
        })?;
        if let Some(c) = &self.cache {
            c.save();
        }
        let p = std::sync::Arc::new(p);
        made.push((log2, p.clone()));
        Ok(p)
    }

    /// The FFT transform's size for the fused reduction of `key` with `m` signals per
    /// realisation over `w` window samples, or `None` for the direct kernel (the option,
    /// the adapter's workgroup memory and the cost model: [`fft`] docs).
    fn fft_size(&self, key: &PlanKey, filters: &[Fir], m: usize, w: usize) -> Option<u32> {
        if self.options.transform == DeviceTransform::Direct {
            return None;
        }
        let storage = self.ctx.limits().max_compute_workgroup_storage_size;
        let log2 = fft::size_for(key.len, filters, storage)?;
        (self.options.transform == DeviceTransform::Fft || fft::prefers_fft(log2, filters, m, w))
            .then_some(log2)
    }

    /// The context (adapter description and limits).
    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// Command submissions so far (one per dispatch chunk): how a test sees a batch split.
    pub fn submissions(&self) -> usize {
        self.submissions.load(Ordering::Relaxed)
    }

    /// The most submissions that were in flight at once so far (module docs, "In
    /// flight"): how a test sees that a call did not wait for each chunk before the next.
    pub fn max_in_flight(&self) -> usize {
        self.max_in_flight.load(Ordering::Relaxed)
    }

    /// Dispatch chunks of the fused reduction whose maps the FFT transform formed so far
    /// (module docs, "Two transforms"): how a test sees which transform ran.
    pub fn fft_batches(&self) -> usize {
        self.fft_batches.load(Ordering::Relaxed)
    }

    /// Output samples per workgroup.
    pub fn tile(&self) -> u32 {
        self.workgroup_size * OUTPUTS_PER_THREAD
    }

    /// The largest buffer the adapter lets a shader bind, bytes.
    fn adapter_binding(&self) -> u64 {
        let l = self.ctx.limits();
        l.max_storage_buffer_binding_size.min(l.max_buffer_size) / 4 * 4
    }

    /// The largest per-batch buffer (signals, coefficients, partial peaks) one dispatch
    /// binds, bytes: the adapter's limit or [`GpuCwtOptions::max_dispatch_bytes`].
    fn dispatch_cap(&self) -> u64 {
        self.adapter_binding()
            .min(self.options.max_dispatch_bytes)
            .max(4)
    }

    fn prepare(&self, key: PlanKey, filters: &[Fir]) -> Result<Prepared, GpuError> {
        let mut taps = Vec::new();
        let mut info = Vec::with_capacity(filters.len());
        for fir in filters {
            let offset = u32::try_from(taps.len()).map_err(|_| GpuError::TooLarge {
                what: "filter-bank taps",
                needed: taps.len() as u64,
                limit: u64::from(u32::MAX),
            })?;
            info.push(ScaleInfo {
                offset,
                len: fir.taps.len() as u32,
                centre: fir.centre as u32,
                unused: 0,
            });
            // f64 → f32 rounding, once (STYLE.md §E).
            taps.extend(fir.taps.iter().map(|&t| t as f32));
        }
        let bytes = 4 * taps.len() as u64;
        if bytes > self.adapter_binding() {
            return Err(GpuError::TooLarge {
                what: "filter bank, bytes",
                needed: bytes,
                limit: self.adapter_binding(),
            });
        }
        taps.push(0.0); // never empty
        let device = &self.ctx.device;
        let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        self.ctx.scoped("uploading the filter bank", || Prepared {
            key,
            taps: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("cwt taps"),
                contents: bytemuck::cast_slice(&taps),
                usage: storage,
            }),
            scale_info: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("cwt scale info"),
                contents: bytemuck::cast_slice(&info),
                usage: storage,
            }),
            weights: Slot::new("cwt weights", storage),
            stack: Slot::new("cwt combination references", storage),
            row_reference: Slot::new("cwt combination rows", storage),
            resident: None,
            fft: None,
            frames: (0..IN_FLIGHT).map(|_| Frame::new(device)).collect(),
        })
    }

    /// The FFT tables of `filters` at size 2^`log2`, computed on the host in f64 and
    /// uploaded in f32.
    fn prepare_fft(&self, log2: u32, filters: &[Fir]) -> Result<PreparedFft, GpuError> {
        let tables = FftTables::new(log2, filters);
        let device = &self.ctx.device;
        let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let bytes = 4 * tables.wavelets.len() as u64;
        if bytes > self.adapter_binding() {
            return Err(GpuError::TooLarge {
                what: "the FFT filter spectra, bytes",
                needed: bytes,
                limit: self.adapter_binding(),
            });
        }
        self.ctx.scoped("uploading the FFT tables", || PreparedFft {
            wavelets: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("cwt fft filter spectra"),
                contents: bytemuck::cast_slice(&tables.wavelets),
                usage: storage,
            }),
            twiddles: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("cwt fft twiddles"),
                contents: bytemuck::cast_slice(&tables.twiddles),
                usage: storage,
            }),
            tables,
        })
    }

    /// Runs `f` on the prepared plan for `key` (made from `filters` on first use).
    fn with_plan<T>(
        &self,
        key: PlanKey,
        filters: &[Fir],
        f: impl FnOnce(&mut Prepared) -> Result<T, GpuError>,
    ) -> Result<T, GpuError> {
        let mut plans = self.plans.lock().unwrap_or_else(|p| p.into_inner());
        let at = match plans.iter().position(|p| p.key == key) {
            Some(i) => i,
            None => {
                if plans.len() == CACHED_PLANS {
                    plans.remove(0);
                }
                plans.push(self.prepare(key, filters)?);
                plans.len() - 1
            }
        };
        f(&mut plans[at])
    }

    fn dims(&self, what: &'static str, n: usize) -> Result<u32, GpuError> {
        let limit = self.ctx.limits().max_compute_workgroups_per_dimension;
        u32::try_from(n)
            .ok()
            .filter(|&v| v <= limit)
            .ok_or(GpuError::TooLarge {
                what,
                needed: n as u64,
                limit: u64::from(limit),
            })
    }

    /// `signals` rounded to f32 into `frame`'s signal buffer, which is returned.
    fn upload_signals(&self, frame: &mut Frame, signals: &[f64]) -> wgpu::Buffer {
        let data: Vec<f32> = signals.iter().map(|&v| v as f32).collect();
        let buffer = frame
            .signals
            .ensure(&self.ctx.device, 4 * data.len() as u64);
        self.ctx
            .queue
            .write_buffer(buffer, 0, bytemuck::cast_slice(&data));
        buffer.clone()
    }

    /// Submits `encoder` (the work of frame `frame`) and asks for `bytes` of `staging` to
    /// be mapped once it ran, without waiting: [`Self::finish`] reads it back. With timing,
    /// the frame's two timestamps are resolved and copied after the `bytes` (the staging
    /// buffer is [`Self::staging_len`] long).
    fn submit(
        &self,
        stage: &'static str,
        mut encoder: wgpu::CommandEncoder,
        frame: usize,
        staging: &wgpu::Buffer,
        bytes: u64,
    ) -> Result<Pending, GpuError> {
        if let Some(t) = &self.timing {
            let first = 2 * frame as u32;
            let at = RESOLVE_STRIDE * frame as u64;
            encoder.resolve_query_set(&t.set, first..first + 2, &t.resolve, at);
            encoder.copy_buffer_to_buffer(
                &t.resolve,
                at,
                staging,
                Self::stamp_offset(bytes),
                STAMP_BYTES,
            );
        }
        let index = self
            .ctx
            .scoped(stage, || self.ctx.queue.submit([encoder.finish()]))?;
        self.submissions.fetch_add(1, Ordering::Relaxed);
        let (tx, rx) = std::sync::mpsc::channel();
        staging
            .slice(..self.staging_len(bytes))
            .map_async(wgpu::MapMode::Read, move |r| {
                // The receiver lives until `finish` or `abandon`; after those no one asks.
                let _ = tx.send(r);
            });
        Ok(Pending {
            stage,
            index,
            staging: staging.clone(),
            bytes,
            mapped: rx,
        })
    }

    /// Waits for `pending`'s submission (with the timeout, never indefinitely), hands its
    /// `bytes` to `read` and adds its in-kernel time to [`Self::kernel_time`].
    fn finish(&self, pending: Pending, read: impl FnOnce(&[u8])) -> Result<(), GpuError> {
        let Pending {
            stage,
            index,
            staging,
            bytes,
            mapped,
        } = pending;
        let fail = |reason: String| GpuError::Map {
            what: stage,
            reason,
        };
        let waited = self
            .ctx
            .device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(index),
                timeout: Some(self.options.poll_timeout),
            })
            .map_err(|e| fail(e.to_string()))
            .and_then(|_| self.ctx.check_healthy());
        let result = waited.and_then(|()| match mapped.try_recv() {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(fail(e.to_string())),
            Err(_) => Err(fail(
                "the map callback did not run after the device was polled".into(),
            )),
        });
        if let Err(e) = result {
            // Unmapping cancels a map still pending, so the frame can be used again.
            staging.unmap();
            return Err(e);
        }
        {
            let slice = staging.slice(..self.staging_len(bytes));
            let view = match slice.get_mapped_range() {
                Ok(v) => v,
                Err(e) => {
                    staging.unmap();
                    return Err(fail(e.to_string()));
                }
            };
            read(&view[..bytes as usize]);
            if let Some(t) = &self.timing {
                let at = Self::stamp_offset(bytes) as usize;
                let stamp = |i: usize| {
                    let b: [u8; 8] = view[at + 8 * i..at + 8 * i + 8]
                        .try_into()
                        .expect("8 bytes");
                    u64::from_le_bytes(b)
                };
                let ticks = stamp(1).saturating_sub(stamp(0));
                let ns = (ticks as f64 * t.period_ns).round() as u64;
                t.total_ns.fetch_add(ns, Ordering::Relaxed);
            }
        }
        staging.unmap();
        Ok(())
    }

    /// Gives up on submissions whose results are no longer wanted (an earlier one failed):
    /// their maps are cancelled, so their frames can be used again.
    fn abandon(pending: impl IntoIterator<Item = Pending>) {
        for p in pending {
            p.staging.unmap();
        }
    }

    /// [`Self::submit`] and [`Self::finish`]: one submission, waited for at once.
    fn submit_and_read(
        &self,
        stage: &'static str,
        encoder: wgpu::CommandEncoder,
        staging: &wgpu::Buffer,
        bytes: u64,
        read: impl FnOnce(&[u8]),
    ) -> Result<(), GpuError> {
        let pending = self.submit(stage, encoder, 0, staging, bytes)?;
        self.finish(pending, read)
    }

    /// The transform kernel into f64 or f32 output (arguments checked by the trait).
    fn transform_kernel<O: From<f32>>(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        out: &mut [O],
    ) -> Result<(), CwtError> {
        // Coefficients are written per window sample: the reach's offset is not needed.
        let r = cut_to_reach(plan, signals, &window);
        Ok(self.transform_filters(r.key, plan.filters(), &r.signals, r.window, out)?)
    }

    /// The transform of a batch with an explicit filter bank (the trait method supplies the
    /// plan's). `signals` is B × len, `out` B × S × W.
    fn transform_filters<O: From<f32>>(
        &self,
        key: PlanKey,
        filters: &[Fir],
        signals: &[f64],
        window: Range<usize>,
        out: &mut [O],
    ) -> Result<(), GpuError> {
        let len = key.len;
        let b_total = signals.len() / len;
        let s_total = filters.len();
        let w = window.len();
        let max_binding = self.dispatch_cap();
        let row_bytes = 4 * w as u64;
        for (what, needed) in [
            ("one output row (window × 4 bytes)", row_bytes),
            ("one signal (samples × 4 bytes)", 4 * len as u64),
        ] {
            if needed > max_binding {
                return Err(GpuError::TooLarge {
                    what,
                    needed,
                    limit: max_binding,
                });
            }
        }
        let max_dim = self.ctx.limits().max_compute_workgroups_per_dimension as usize;
        let s_chunk = s_total
            .min((max_binding / row_bytes) as usize)
            .min(max_dim)
            .max(1);
        let b_chunk = b_total
            .min((max_binding / (row_bytes * s_chunk as u64)) as usize)
            .min((max_binding / (4 * len as u64)) as usize)
            .min(max_dim)
            .max(1);
        let tiles = self.dims(
            "workgroups over the window",
            w.div_ceil(self.tile() as usize),
        )?;
        self.with_plan(key, filters, |p| {
            // One submission at a time (its maps are read back): the first frame.
            let (taps, scale_info) = (&p.taps, &p.scale_info);
            let frame = &mut p.frames[0];
            for b0 in (0..b_total).step_by(b_chunk) {
                let b1 = (b0 + b_chunk).min(b_total);
                let signals_buf = self.upload_signals(frame, &signals[b0 * len..b1 * len]);
                for s0 in (0..s_total).step_by(s_chunk) {
                    let s1 = (s0 + s_chunk).min(s_total);
                    let (nb, ns) = (b1 - b0, s1 - s0);
                    let params = Params {
                        len: len as u32,
                        window_start: window.start as u32,
                        window_len: w as u32,
                        scale_count: ns as u32,
                        scale_begin: s0 as u32,
                        signal_count: nb as u32,
                        weight_count: 0,
                        tiles,
                        ..Params::zeroed()
                    };
                    let bytes = 4 * (nb * ns * w) as u64;
                    self.ctx
                        .queue
                        .write_buffer(&frame.params, 0, bytemuck::bytes_of(&params));
                    let coefficients = frame.coefficients.ensure(&self.ctx.device, bytes).clone();
                    if self.options.poison_outputs {
                        let nan = vec![f32::NAN; nb * ns * w];
                        self.ctx
                            .queue
                            .write_buffer(&coefficients, 0, bytemuck::cast_slice(&nan));
                    }
                    let staging = frame
                        .staging
                        .ensure(&self.ctx.device, self.staging_len(bytes))
                        .clone();
                    let encoder = self.ctx.scoped("encoding the CWT transform", || {
                        let bind = self.bind(
                            "cwt transform bind group",
                            &self.pipelines.transform.1,
                            &[
                                (binding::PARAMS, &frame.params),
                                (binding::SIGNALS, &signals_buf),
                                (binding::TAPS, taps),
                                (binding::SCALE_INFO, scale_info),
                                (binding::COEFFICIENTS, &coefficients),
                            ],
                        );
                        let mut encoder = self.encoder("cwt transform");
                        {
                            let mut pass =
                                encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                                    label: Some("cwt transform pass"),
                                    timestamp_writes: self.timestamp_writes(0),
                                });
                            pass.set_pipeline(&self.pipelines.transform.0);
                            pass.set_bind_group(GROUP, &bind, &[]);
                            pass.dispatch_workgroups(tiles, ns as u32, nb as u32);
                        }
                        encoder.copy_buffer_to_buffer(&coefficients, 0, &staging, 0, bytes);
                        encoder
                    })?;
                    self.submit_and_read("the CWT transform", encoder, &staging, bytes, |raw| {
                        let got: &[f32] = bytemuck::cast_slice(raw);
                        for b in 0..nb {
                            let dst = ((b0 + b) * s_total + s0) * w;
                            let src = b * ns * w;
                            for (o, &v) in out[dst..dst + ns * w]
                                .iter_mut()
                                .zip(&got[src..src + ns * w])
                            {
                                *o = O::from(v);
                            }
                        }
                    })?;
                }
            }
            Ok(())
        })
    }

    /// The fused peaks of a batch with an explicit filter bank, `out` B × K: the combination
    /// reduction with one signal per realisation, `reference` (or none) as its only map and
    /// one row per weight — the same arithmetic, |reference + w·W| in f32. Peaks are
    /// reported at `offset +` their sample in `signals` (the signals' first sample, when
    /// they are cut to a reach).
    #[allow(clippy::too_many_arguments)]
    fn peaks_filters(
        &self,
        key: PlanKey,
        filters: &[Fir],
        signals: &[f64],
        window: Range<usize>,
        offset: usize,
        reference: Option<&[f64]>,
        weights: &[f64],
        out: &mut [Peak],
    ) -> Result<(), GpuError> {
        let map_len = filters.len() * window.len();
        let stack: std::sync::Arc<[f64]> = reference.map_or_else(|| [].into(), Into::into);
        let rows: Vec<_> = weights
            .iter()
            .map(|&w| (reference.map(|_| 0), vec![w]))
            .collect();
        let table =
            Combinations::try_new(1, map_len, stack, &rows).map_err(|e| GpuError::Dispatch {
                stage: "the CWT peaks",
                kind: "argument",
                message: e.to_string(),
            })?;
        self.combination_filters(key, filters, signals, window, offset, &table, out)
    }

    /// The fused combination reduction on the device ([`crate::wavelet::combine`]): per
    /// dispatch chunk of realisations, `combine_partial` transforms each realisation's M
    /// signals tile by tile in registers and reduces every row of the table against them,
    /// `peaks_final` reduces the partials; only B × K candidates are read back. The
    /// reference stack is uploaded once per table (recognised by its shared allocation).
    #[allow(clippy::too_many_arguments)]
    fn combination_filters(
        &self,
        key: PlanKey,
        filters: &[Fir],
        signals: &[f64],
        window: Range<usize>,
        offset: usize,
        table: &Combinations,
        out: &mut [Peak],
    ) -> Result<(), GpuError> {
        let len = key.len;
        let m = table.signals();
        let b_total = signals.len() / (len * m);
        let s_total = filters.len();
        let k_total = table.rows();
        let w = window.len();
        let max_binding = self.dispatch_cap();
        let tiles = self.dims(
            "workgroups over the window",
            w.div_ceil(self.tile() as usize),
        )?;
        let scales = self.dims("scales (workgroups)", s_total)?;
        let weight_count = self.dims("combination rows (workgroups)", k_total)?;
        let stack_bytes = 4 * table.references().len() as u64;
        let partial_bytes = 8 * (k_total * s_total) as u64 * u64::from(tiles);
        let signal_bytes = 4 * (m * len) as u64;
        for (what, needed, limit) in [
            (
                "the reference stack (maps × scales × window × 4 bytes)",
                stack_bytes,
                self.adapter_binding(),
            ),
            (
                "one realisation's partial peaks",
                partial_bytes,
                max_binding,
            ),
            ("one realisation's signals", signal_bytes, max_binding),
        ] {
            if needed > limit {
                return Err(GpuError::TooLarge {
                    what,
                    needed,
                    limit,
                });
            }
        }
        let pairs = m.div_ceil(2);
        // The FFT transform where it is chosen and one realisation's maps and spectra fit
        // the adapter's binding (else the direct kernel). Neither the batch nor
        // `max_dispatch_bytes` enters the choice, so the peaks do not depend on them.
        let (map_bytes, spectra_bytes) = (4 * (m * s_total * w) as u64, |log2: u32| {
            8 * (pairs << log2) as u64
        });
        let fft_log2 = self.fft_size(&key, filters, m, w).filter(|&log2| {
            map_bytes <= self.adapter_binding() && spectra_bytes(log2) <= self.adapter_binding()
        });
        let max_dim = self.ctx.limits().max_compute_workgroups_per_dimension as usize;
        let mut b_chunk = b_total
            .min(SUBMIT_BATCH)
            .min((max_binding / partial_bytes) as usize)
            .min((max_binding / signal_bytes) as usize)
            .min(max_dim)
            .max(1);
        if let Some(log2) = fft_log2 {
            // At least one realisation per dispatch, within the adapter's binding.
            b_chunk = b_chunk
                .min((max_binding / map_bytes) as usize)
                .min((max_binding / spectra_bytes(log2)) as usize)
                .max(1);
        }
        let fft_pipeline = fft_log2.map(|log2| self.fft_pipeline(log2)).transpose()?;
        let flat_total = s_total * w;
        self.with_plan(key, filters, |p| {
            let device = &self.ctx.device;
            let queue = &self.ctx.queue;
            let resident = p
                .resident
                .as_ref()
                .is_some_and(|r| std::sync::Arc::ptr_eq(r, table.references()));
            let stack = p.stack.ensure(device, stack_bytes).clone();
            if !resident && !table.references().is_empty() {
                let stack32: Vec<f32> = table.references().iter().map(|&v| v as f32).collect();
                queue.write_buffer(&stack, 0, bytemuck::cast_slice(&stack32));
                p.resident = Some(table.references().clone());
            }
            let rows: Vec<u32> = (0..k_total)
                .map(|k| table.reference_of(k).map_or(NO_INDEX, |r| r as u32))
                .collect();
            let weights32: Vec<f32> = (0..k_total)
                .flat_map(|k| table.weights(k).iter().map(|&v| v as f32))
                .collect();
            let rows_buf = p.row_reference.ensure(device, 4 * k_total as u64).clone();
            queue.write_buffer(&rows_buf, 0, bytemuck::cast_slice(&rows));
            let weights_buf = p.weights.ensure(device, 4 * weights32.len() as u64).clone();
            queue.write_buffer(&weights_buf, 0, bytemuck::cast_slice(&weights32));
            if let Some(log2) = fft_log2
                && p.fft.as_ref().is_none_or(|f| f.tables.log2 != log2)
            {
                p.fft = Some(self.prepare_fft(log2, filters)?);
            }
            let shared = Shared {
                taps: &p.taps,
                scale_info: &p.scale_info,
                stack: &stack,
                weights: &weights_buf,
                rows: &rows_buf,
                fft: fft_pipeline.as_deref().zip(p.fft.as_ref()),
            };
            let call = Call {
                len,
                m,
                window: window.clone(),
                scales,
                tiles,
                weight_count,
                partial_bytes,
            };
            // Up to `in_flight` submissions in flight (module docs, "In flight"): chunk i
            // runs in frame i mod in_flight, whose previous submission (chunk i − in_flight,
            // the oldest in flight) is read back first.
            let mut pending: std::collections::VecDeque<(Pending, usize, usize)> =
                std::collections::VecDeque::with_capacity(IN_FLIGHT);
            let mut read_back = |(done, b0, nb): (Pending, usize, usize)| {
                let mut bad = None;
                self.finish(done, |raw| {
                    let got: &[Candidate] = bytemuck::cast_slice(raw);
                    for (i, c) in got[..nb * k_total].iter().enumerate() {
                        let flat = c.index as usize;
                        if !c.value.is_finite() || flat >= flat_total {
                            bad.get_or_insert(b0 * k_total + i);
                            continue;
                        }
                        out[b0 * k_total + i] = Peak {
                            value: f64::from(c.value),
                            scale_index: flat / w,
                            sample: offset + window.start + flat % w,
                        };
                    }
                })?;
                match bad {
                    Some(index) => Err(GpuError::Unwritten {
                        kernel: "combine",
                        index,
                    }),
                    None => Ok(()),
                }
            };
            let in_flight = self.options.in_flight.clamp(1, IN_FLIGHT);
            let mut run = || -> Result<(), GpuError> {
                for (i, b0) in (0..b_total).step_by(b_chunk).enumerate() {
                    let b1 = (b0 + b_chunk).min(b_total);
                    if pending.len() == in_flight {
                        let oldest = pending.pop_front().expect("in_flight ≥ 1");
                        read_back(oldest)?;
                    }
                    let f = i % in_flight;
                    let batch = &signals[b0 * m * len..b1 * m * len];
                    let submitted =
                        self.submit_combination(&shared, &call, &mut p.frames[f], f, batch)?;
                    pending.push_back((submitted, b0, b1 - b0));
                    self.max_in_flight
                        .fetch_max(pending.len(), Ordering::Relaxed);
                }
                while let Some(oldest) = pending.pop_front() {
                    read_back(oldest)?;
                }
                Ok(())
            };
            let result = run();
            if result.is_err() {
                Self::abandon(pending.drain(..).map(|(p, _, _)| p));
            }
            result
        })
    }

    /// Encodes and submits the fused reduction of `batch` (a dispatch chunk of B
    /// realisations × M signals) in frame `f` ([`Self::submit`]; not waited for): with the
    /// FFT transform its spectra, `fft_maps`, `combine_stored`; else its f32 signals and
    /// `combine_partial`; then `peaks_final`, whose B × K candidates are copied to the
    /// frame's staging buffer.
    fn submit_combination(
        &self,
        shared: &Shared<'_>,
        call: &Call,
        frame: &mut Frame,
        f: usize,
        batch: &[f64],
    ) -> Result<Pending, GpuError> {
        let device = &self.ctx.device;
        let queue = &self.ctx.queue;
        let Call {
            len,
            m,
            scales,
            tiles,
            weight_count,
            partial_bytes,
            ..
        } = *call;
        let (w, k_total) = (call.window.len(), weight_count as usize);
        let nb = batch.len() / (m * len);
        let s_total = scales as usize;
        // The direct kernel reads the signals, the FFT their spectra (and writes the maps
        // that combine_stored reads).
        let fft_io = match shared.fft {
            Some((pipeline, ff)) => {
                let z = ff.tables.spectra(batch, m, len);
                let spectra = frame.spectra.ensure(device, 4 * z.len() as u64).clone();
                queue.write_buffer(&spectra, 0, bytemuck::cast_slice(&z));
                let fft_params = FftParams {
                    size: ff.tables.size() as u32,
                    window_start: call.window.start as u32,
                    window_len: w as u32,
                    scale_count: scales,
                    signals: m as u32,
                    realisations: nb as u32,
                    ..FftParams::zeroed()
                };
                queue.write_buffer(&frame.fft_params, 0, bytemuck::bytes_of(&fft_params));
                let map_bytes = 4 * (nb * m * s_total * w) as u64;
                let maps = frame.coefficients.ensure(device, map_bytes).clone();
                if self.options.poison_outputs {
                    let nan = vec![f32::NAN; nb * m * s_total * w];
                    queue.write_buffer(&maps, 0, bytemuck::cast_slice(&nan));
                }
                let bind = self.bind(
                    "cwt fft_maps bind group",
                    &pipeline.layout,
                    &[
                        (fft::binding::PARAMS, &frame.fft_params),
                        (fft::binding::SPECTRA, &spectra),
                        (fft::binding::WAVELETS, &ff.wavelets),
                        (fft::binding::TWIDDLES, &ff.twiddles),
                        (fft::binding::MAPS, &maps),
                    ],
                );
                self.fft_batches.fetch_add(1, Ordering::Relaxed);
                Some((pipeline, bind, maps))
            }
            None => None,
        };
        let signals = fft_io.is_none().then(|| self.upload_signals(frame, batch));
        let params = Params {
            len: len as u32,
            window_start: call.window.start as u32,
            window_len: w as u32,
            scale_count: scales,
            scale_begin: 0,
            signal_count: (nb * m) as u32,
            weight_count,
            tiles,
            combine_signals: m as u32,
            ..Params::zeroed()
        };
        queue.write_buffer(&frame.params, 0, bytemuck::bytes_of(&params));
        let partials = frame
            .partials
            .ensure(device, partial_bytes * nb as u64)
            .clone();
        let bytes = 8 * (nb * k_total) as u64;
        let peaks = frame.peaks.ensure(device, bytes).clone();
        // Always poisoned (it is small): a kernel that did not run is an error.
        let unwritten = vec![
            Candidate {
                value: f32::NAN,
                index: NO_INDEX,
            };
            nb * k_total
        ];
        queue.write_buffer(&peaks, 0, bytemuck::cast_slice(&unwritten));
        let staging = frame
            .staging
            .ensure(device, self.staging_len(bytes))
            .clone();
        let encoder = self.ctx.scoped("encoding the combination reduction", || {
            let combine_bind = match (&fft_io, &signals) {
                (Some((_, _, maps)), _) => self.bind(
                    "cwt combine_stored bind group",
                    &self.pipelines.stored.1,
                    &[
                        (binding::PARAMS, &frame.params),
                        (binding::COEFFICIENTS, maps),
                        (binding::REFERENCE, shared.stack),
                        (binding::WEIGHTS, shared.weights),
                        (binding::PARTIALS, &partials),
                        (binding::ROW_REFERENCE, shared.rows),
                    ],
                ),
                (None, signals) => self.bind(
                    "cwt combine_partial bind group",
                    &self.pipelines.combine.1,
                    &[
                        (binding::PARAMS, &frame.params),
                        (binding::SIGNALS, signals.as_ref().expect("uploaded above")),
                        (binding::TAPS, shared.taps),
                        (binding::SCALE_INFO, shared.scale_info),
                        (binding::REFERENCE, shared.stack),
                        (binding::WEIGHTS, shared.weights),
                        (binding::PARTIALS, &partials),
                        (binding::ROW_REFERENCE, shared.rows),
                    ],
                ),
            };
            let final_bind = self.bind(
                "cwt peaks_final bind group",
                &self.pipelines.last.1,
                &[
                    (binding::PARAMS, &frame.params),
                    (binding::PARTIALS, &partials),
                    (binding::PEAKS, &peaks),
                ],
            );
            let mut encoder = self.encoder("cwt combination reduction");
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("cwt combination pass"),
                    timestamp_writes: self.timestamp_writes(f),
                });
                match &fft_io {
                    None => pass.set_pipeline(&self.pipelines.combine.0),
                    Some((fft, fft_bind, _)) => {
                        pass.set_pipeline(&fft.pipeline);
                        pass.set_bind_group(GROUP, fft_bind, &[]);
                        pass.dispatch_workgroups(scales, m.div_ceil(2) as u32, nb as u32);
                        pass.set_pipeline(&self.pipelines.stored.0);
                    }
                }
                pass.set_bind_group(GROUP, &combine_bind, &[]);
                pass.dispatch_workgroups(tiles, scales, nb as u32);
                pass.set_pipeline(&self.pipelines.last.0);
                pass.set_bind_group(GROUP, &final_bind, &[]);
                pass.dispatch_workgroups(weight_count, nb as u32, 1);
            }
            encoder.copy_buffer_to_buffer(&peaks, 0, &staging, 0, bytes);
            encoder
        })?;
        self.submit("the combination reduction", encoder, f, &staging, bytes)
    }

    fn bind(
        &self,
        label: &'static str,
        layout: &wgpu::BindGroupLayout,
        buffers: &[(u32, &wgpu::Buffer)],
    ) -> wgpu::BindGroup {
        let entries: Vec<_> = buffers
            .iter()
            .map(|&(binding, buffer)| wgpu::BindGroupEntry {
                binding,
                resource: buffer.as_entire_binding(),
            })
            .collect();
        self.ctx
            .device
            .create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout,
                entries: &entries,
            })
    }

    fn encoder(&self, label: &'static str) -> wgpu::CommandEncoder {
        self.ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) })
    }
}

impl CwtBackend for GpuCwt {
    fn name(&self) -> &'static str {
        "gpu"
    }

    fn description(&self) -> String {
        format!("gpu: {}", self.ctx.adapter().describe())
    }

    fn precision(&self) -> Precision {
        Precision::F32
    }

    fn device_time(&self) -> Option<std::time::Duration> {
        self.kernel_time()
    }

    /// [`PREFERRED_BATCH`] realisations per call.
    fn preferred_batch(&self) -> usize {
        PREFERRED_BATCH
    }

    /// The kernels run on the device while the host waits in `poll`.
    fn offloads(&self) -> bool {
        true
    }

    /// WGSL computes in f32 only.
    fn supports(&self, precision: Precision) -> bool {
        precision == Precision::F32
    }

    fn transform_unchecked(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        out: &mut [f64],
    ) -> Result<(), CwtError> {
        self.transform_kernel(plan, signals, window, out)
    }

    /// The kernel's f32 coefficients as they are read back (no widening).
    fn transform_f32_unchecked(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        out: &mut [f32],
    ) -> Result<(), CwtError> {
        self.transform_kernel(plan, signals, window, out)
    }

    fn peaks_unchecked(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        reference: Option<&[f64]>,
        weights: &[f64],
        out: &mut [Peak],
    ) -> Result<(), CwtError> {
        let r = cut_to_reach(plan, signals, &window);
        Ok(self.peaks_filters(
            r.key,
            plan.filters(),
            &r.signals,
            r.window,
            r.offset,
            reference,
            weights,
            out,
        )?)
    }

    /// `combine_partial` + `peaks_final` (maps never leave the device); more than
    /// [`MAX_COMBINE_SIGNALS`] signals per realisation go through the default path.
    fn combination_peaks_unchecked(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        table: &Combinations,
        out: &mut [Peak],
    ) -> Result<(), CwtError> {
        if table.signals() > MAX_COMBINE_SIGNALS as usize {
            return crate::wavelet::combine::transform_then_reduce(
                self, plan, signals, window, table, out,
            );
        }
        let r = cut_to_reach(plan, signals, &window);
        Ok(self.combination_filters(
            r.key,
            plan.filters(),
            &r.signals,
            r.window,
            r.offset,
            table,
            out,
        )?)
    }
}

#[cfg(test)]
mod tests {
    //! The kernels with a filter bank written here (a plainly sampled Mexican hat, not the
    //! crate's), against a direct f64 sum written here. The plan-level suite is tests/gpu.rs.
    use super::*;

    fn gpu_or_skip() -> Option<GpuCwt> {
        let ctx = match GpuContext::new(AdapterPolicy::Any) {
            Ok(c) => c,
            Err(e) if std::env::var("DRIVEBY_REQUIRE_GPU").as_deref() == Ok("1") => {
                panic!("DRIVEBY_REQUIRE_GPU=1 but no GPU adapter: {e}")
            }
            Err(e) => {
                eprintln!("skipping GPU test: {e}");
                return None;
            }
        };
        let options = GpuCwtOptions {
            poison_outputs: true,
            ..GpuCwtOptions::default()
        };
        Some(GpuCwt::with_options(ctx, options).expect("pipelines"))
    }

    /// ψ(t) = C (1 − t²) e^(−t²/2), C = 2/(√3 π^¼), sampled at k/a, |k| ≤ ⌈8a⌉, × a^(−1/2).
    fn hat(a: f64) -> Fir {
        let c = 2.0 / (3f64.sqrt() * std::f64::consts::PI.powf(0.25));
        let half = (8.0 * a).ceil() as i64;
        let taps = (-half..=half)
            .map(|k| {
                let t = k as f64 / a;
                c * (1.0 - t * t) * (-t * t / 2.0).exp() / a.sqrt()
            })
            .collect();
        Fir {
            taps,
            centre: half as usize,
        }
    }

    fn direct(fir: &Fir, x: &[f64], n: usize) -> f64 {
        let mut s = 0.0;
        for (j, t) in fir.taps.iter().enumerate() {
            let i = n as i64 + j as i64 - fir.centre as i64;
            if i >= 0 && (i as usize) < x.len() {
                s += t * x[i as usize];
            }
        }
        s
    }

    fn key(len: usize, scales: &[f64]) -> PlanKey {
        PlanKey {
            len,
            discretisation: Discretisation::Sampled,
            scales: scales.iter().map(|s| s.to_bits()).collect(),
        }
    }

    /// A seeded xorshift signal in [−1, 1).
    fn signal(len: usize, seed: u64) -> Vec<f64> {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 11) as f64 / (1u64 << 52) as f64 - 1.0
            })
            .collect()
    }

    #[test]
    fn hand_made_bank_matches_direct_sum() {
        let Some(gpu) = gpu_or_skip() else { return };
        let scales = [1.0, 3.5, 40.0];
        let filters: Vec<Fir> = scales.iter().map(|&a| hat(a)).collect();
        let (len, b) = (700, 3);
        let x: Vec<f64> = (0..b).flat_map(|i| signal(len, i as u64 + 1)).collect();
        let window = 13..650;
        let w = window.len();
        let mut out = vec![f64::NAN; b * scales.len() * w];
        gpu.transform_filters(key(len, &scales), &filters, &x, window.clone(), &mut out)
            .expect("transform");
        let (mut num, mut den) = (0.0, 0.0);
        for bi in 0..b {
            for (s, fir) in filters.iter().enumerate() {
                for (i, n) in window.clone().enumerate() {
                    let e = direct(fir, &x[bi * len..(bi + 1) * len], n);
                    let g = out[(bi * scales.len() + s) * w + i];
                    assert!(g.is_finite(), "signal {bi} scale {s} sample {n}: {g}");
                    num += (g - e).powi(2);
                    den += e * e;
                }
            }
        }
        let rel = (num / den).sqrt();
        assert!(rel < 1e-5, "relative Frobenius error {rel:e} > 1e-5");
    }

    /// The in-kernel time against the wall clock: where the adapter has timestamp queries,
    /// each transform adds a positive time to [`GpuCwt::kernel_time`] that is no longer than
    /// the call took (a wrong tick period, e.g. ns read as µs, breaks one side or the other);
    /// where it has none, `kernel_time` is `None` and stays so.
    #[test]
    fn kernel_time_is_positive_and_within_the_calls_wall_time() {
        let Some(gpu) = gpu_or_skip() else { return };
        let has = gpu
            .ctx
            .device
            .features()
            .contains(wgpu::Features::TIMESTAMP_QUERY);
        eprintln!(
            "{}: timestamp queries {has}",
            gpu.context().adapter().describe()
        );
        assert_eq!(gpu.kernel_time().is_some(), has);
        let scales = [2.0, 9.0, 30.0];
        let filters: Vec<Fir> = scales.iter().map(|&a| hat(a)).collect();
        let (len, b) = (4000, 16);
        let x: Vec<f64> = (0..b).flat_map(|i| signal(len, i as u64 + 7)).collect();
        let window = 300..3700;
        let mut out = vec![f64::NAN; b * scales.len() * window.len()];
        for call in 0..2 {
            let before = gpu.kernel_time();
            let t0 = std::time::Instant::now();
            gpu.transform_filters(key(len, &scales), &filters, &x, window.clone(), &mut out)
                .expect("transform");
            let wall = t0.elapsed();
            match (before, gpu.kernel_time()) {
                (Some(a), Some(b)) => {
                    let k = b - a;
                    eprintln!("call {call}: in-kernel {k:?}, wall {wall:?}");
                    assert!(k > std::time::Duration::ZERO, "call {call}: no kernel time");
                    assert!(k <= wall, "call {call}: in-kernel {k:?} > wall {wall:?}");
                }
                (None, None) => {}
                other => panic!("kernel time appeared or vanished: {other:?}"),
            }
        }
    }

    /// `peaks_filters` of the `b` signals `x` (`len` samples each) with the `hat` bank of
    /// `scales` against `reference`, one peak per signal and weight.
    #[allow(clippy::too_many_arguments)]
    fn peaks_of(
        gpu: &GpuCwt,
        scales: &[f64],
        len: usize,
        b: usize,
        x: &[f64],
        window: Range<usize>,
        reference: &[f64],
        weights: &[f64],
    ) -> Vec<Peak> {
        let filters: Vec<Fir> = scales.iter().map(|&a| hat(a)).collect();
        let mut out = vec![
            Peak {
                value: f64::NAN,
                scale_index: usize::MAX,
                sample: usize::MAX
            };
            b * weights.len()
        ];
        gpu.peaks_filters(
            key(len, scales),
            &filters,
            x,
            window,
            0,
            Some(reference),
            weights,
            &mut out,
        )
        .expect("peaks");
        out
    }

    #[test]
    fn hand_made_bank_peaks_match_direct_reduction() {
        let Some(gpu) = gpu_or_skip() else { return };
        let scales = [2.0, 7.0, 25.0];
        let filters: Vec<Fir> = scales.iter().map(|&a| hat(a)).collect();
        let (len, b) = (500, 2);
        let x: Vec<f64> = (0..b).flat_map(|i| signal(len, i as u64 + 11)).collect();
        let window = 40..460;
        let w = window.len();
        let reference: Vec<f64> = signal(scales.len() * w, 99)
            .iter()
            .map(|v| 0.3 * v)
            .collect();
        let weights = [0.0, 1.0, -2.5];
        let out = peaks_of(
            &gpu,
            &scales,
            len,
            b,
            &x,
            window.clone(),
            &reference,
            &weights,
        );
        for bi in 0..b {
            let xb = &x[bi * len..(bi + 1) * len];
            for (k, &wk) in weights.iter().enumerate() {
                let value_at = |s: usize, n: usize| {
                    (reference[s * w + n - window.start] + wk * direct(&filters[s], xb, n)).abs()
                };
                let mut best = (0.0, 0, 0);
                for s in 0..scales.len() {
                    for n in window.clone() {
                        if value_at(s, n) > best.0 {
                            best = (value_at(s, n), s, n);
                        }
                    }
                }
                let got = out[bi * weights.len() + k];
                let tol = 1e-5 * best.0;
                assert!(
                    (got.value - best.0).abs() <= tol,
                    "signal {bi} weight {k}: peak {} vs {} (tol {tol:e})",
                    got.value,
                    best.0
                );
                // The GPU's argmax must be a maximum of the exact map (near-ties accepted).
                let there = value_at(got.scale_index, got.sample);
                assert!(
                    (there - best.0).abs() <= 2.0 * tol,
                    "signal {bi} weight {k}: argmax ({}, {}) holds {there}, max {} at ({}, {})",
                    got.scale_index,
                    got.sample,
                    best.0,
                    best.1,
                    best.2
                );
            }
        }
    }

    /// The subgroup reduction against the tree in workgroup memory, on the same device kind:
    /// the same peaks bit for bit (values and argmax) for random signals with a reference,
    /// and ties — equal maxima in one tile, in different tiles and at different scales —
    /// resolved to the first in (scale, sample) order by both. Where the adapter has no
    /// subgroup operations both instances run the tree (the test says so).
    #[test]
    fn subgroup_and_shared_reductions_give_the_same_peaks() {
        let Some(sub) = gpu_or_skip() else { return };
        let ctx = GpuContext::new(AdapterPolicy::Any).expect("a second context");
        let options = GpuCwtOptions {
            poison_outputs: true,
            subgroups: false,
            ..GpuCwtOptions::default()
        };
        let tree = GpuCwt::with_options(ctx, options).expect("pipelines");
        assert!(!tree.uses_subgroups());
        eprintln!(
            "{}: subgroups {}",
            sub.context().adapter().describe(),
            sub.uses_subgroups()
        );
        let scales = [2.0, 7.0, 25.0];
        let (len, b) = (1500, 5);
        let window = 40..1400;
        let w = window.len();
        let run = |gpu: &GpuCwt, x: &[f64], reference: &[f64], weights: &[f64]| {
            peaks_of(gpu, &scales, len, b, x, window.clone(), reference, weights)
        };
        let same = |a: &[Peak], c: &[Peak], what: &str| {
            for (i, (p, q)) in a.iter().zip(c).enumerate() {
                assert!(
                    p.value.to_bits() == q.value.to_bits()
                        && (p.scale_index, p.sample) == (q.scale_index, q.sample),
                    "{what} {i}: subgroups {p:?} vs tree {q:?}"
                );
            }
        };
        let x: Vec<f64> = (0..b).flat_map(|i| signal(len, i as u64 + 31)).collect();
        let reference: Vec<f64> = signal(scales.len() * w, 5)
            .iter()
            .map(|v| 0.2 * v)
            .collect();
        let weights = [1.0, -0.7, 3.0];
        same(
            &run(&sub, &x, &reference, &weights),
            &run(&tree, &x, &reference, &weights),
            "random",
        );
        // Ties: |R| alone (weight 0) equal to 1 at five places, 0.5 elsewhere. The first in
        // (scale, sample) order is scale 0, window sample 700 (tile 2 of 320 samples).
        let mut tied = vec![0.5; scales.len() * w];
        for (s, n) in [(0, 700), (0, 701), (0, 1100), (1, 10), (2, 699)] {
            tied[s * w + n] = 1.0;
        }
        let (a, c) = (run(&sub, &x, &tied, &[0.0]), run(&tree, &x, &tied, &[0.0]));
        same(&a, &c, "tied");
        for p in &a {
            assert_eq!(
                (p.value, p.scale_index, p.sample),
                (1.0, 0, window.start + 700),
                "tie"
            );
        }
    }

    #[test]
    fn a_lost_device_is_an_error_not_zeros() {
        let Some(gpu) = gpu_or_skip() else { return };
        let filters = [hat(4.0)];
        let x = signal(256, 5);
        let mut out = vec![0.0; 256];
        gpu.transform_filters(key(256, &[4.0]), &filters, &x, 0..256, &mut out)
            .expect("healthy device");
        gpu.ctx.device.destroy();
        let mut out = vec![f64::NAN; 256];
        let err = gpu
            .transform_filters(key(256, &[4.0]), &filters, &x, 0..256, &mut out)
            .expect_err("a destroyed device must fail");
        assert!(
            matches!(
                err,
                GpuError::DeviceLost(_) | GpuError::Dispatch { .. } | GpuError::Map { .. }
            ),
            "{err:?}"
        );
        assert!(
            out.iter().all(|v| v.is_nan()),
            "nothing written after the failure"
        );
        eprintln!("after destroy(): {err}");
        let err = CwtError::from(err);
        assert!(matches!(err, CwtError::Gpu(_)), "{err:?}");
    }
}
