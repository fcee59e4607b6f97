//! # driveby — drive-by structural health monitoring of railway bridges
//!
//! A train crosses a bridge; accelerometers on its front bogie record the ride; damage in the
//! bridge (a loss of stiffness in a few beam elements) changes that record. driveby answers
//! *how small a damage can this detect, at which noise level, how reliably, and where?*
//!
//! The pipeline, one module per step:
//!
//! 1. [`study`] — a TOML study file → a validated [`study::Study`] → a grid of scenarios →
//!    the Monte Carlo engine ([`study::run`], one file per phase); the model-file schema.
//! 2. [`model`] — the train–track–bridge (TTB) model: 10-DOF vehicle, rail on pad / sleeper /
//!    ballast / sub-ballast, the simply supported bridge beam and its damage, assembled in
//!    position-ordered banded form.
//! 3. [`solver`] — Newmark-β time stepping with the moving wheel coupling as a low-rank
//!    update, on the banded SPD factorisations of [`linalg`] (shared with `model`'s
//!    assembly); modal analysis. One call = one clean pass.
//! 4. [`noise`] — counter-based random streams and the measurement noise y + ε·a·n
//!    ([`noise::NoiseAmplitude`], the one place the formula is written).
//! 5. [`wavelet`] — the Mexican-hat CWT behind one seam, [`wavelet::CwtBackend`], with a CPU
//!    implementation here and a GPU one in [`gpu`] (the only module that touches wgpu;
//!    its WGSL kernels live in `shaders/`); [`backend`], above both, picks one
//!    (`auto | gpu | cpu`) and says why.
//! 6. [`detect`] — damage indicators, null thresholds, POD with Clopper–Pearson intervals,
//!    minimum detectable damage and localisation; pure functions of arrays.
//! 7. [`output`] — Parquet / CSV tables (atomic writes), PNG plots, the run manifest, the
//!    run journal that lets an interrupted `driveby run` resume. ([`signal_file`] is the
//!    other direction: reading the signal that `driveby cwt` transforms and the recordings
//!    that `driveby detect` scores.)
//! 8. [`recording`] — recorded passes (`driveby detect`): checked, resampled onto a common
//!    position grid, scored against a healthy baseline with a null distribution taken from
//!    that baseline (leave-one-out), so the false-alarm rate is calibrated on the user's data.
//!
//! `src/main.rs` and `src/cli.rs` are the command-line interface only (`src/cli.rs` also
//! holds the value parsers of its arguments); `src/app/` has one handler per subcommand.
//!
//! Units are SI throughout (m, s, kg, N, Pa, m/s²); vertical quantities are positive upward.

pub mod backend;
pub mod detect;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod linalg;
pub mod model;
pub mod noise;
pub mod output;
pub mod recording;
pub mod signal_file;
pub mod solver;
pub mod study;
pub mod wavelet;

/// The crate version, recorded in every output file's metadata.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
