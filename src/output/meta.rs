//! The key–value metadata keys of every file driveby writes, spelled once. Every key is
//! `driveby.<name>`, with `<name>` the study-file or Parquet-column word for the same thing
//! (`driveby.discretisation` holds `sampled` or `pywt` wherever it appears, `driveby.precision`
//! `f32` or `f64`).
//!
//! | key | written by | value |
//! |---|---|---|
//! | `driveby.version` | every file | the crate version |
//! | `driveby.study_name`, `driveby.study`, `driveby.study_sha256`, `driveby.seed` | a study's dataset | the study's name, text, SHA-256, seed (a text over 64 KiB is kept once, in `manifest.json`, and `driveby.study` says so: `see manifest.json: study.text (N bytes, SHA-256 …)`) |
//! | `driveby.backend`, `driveby.backend_description` | a study's dataset, `cwt` | `cpu`/`gpu`, what ran |
//! | `driveby.precision` | a study's dataset, `cwt` | `f32`/`f64`, the transform's arithmetic |
//! | `driveby.method`, `driveby.noise_reference` | a study's dataset | `crn`/`direct`, `std`/`rms`/`peak`/`pointwise`/`absolute` |
//! | `driveby.noise_reference_window` | a study's dataset | `record`/`bridge` (what std/rms/peak are taken over), `none` |
//! | `driveby.dead_load_sag` | a study's dataset | `true` when damaged passes ride over the damage's dead-load sag |
//! | `driveby.discretisation` | a study's dataset, `cwt` | `sampled`/`pywt` |
//! | `driveby.pywt_precision` | `cwt` | 2^P points of the `pywt` wavelet, or `none` |
//! | `driveby.dt_s`, `driveby.input`, `driveby.column` | `cwt` | the sampling period, the signal's file and column |
//! | `driveby.mode`, `driveby.model`, `driveby.dt_s`, `driveby.speed_mps`, `driveby.damage`, `driveby.moving_force_n` | `simulate` | the run (see README) |
//! | `driveby.scales`, `driveby.grid_step_m`, `driveby.bridge_start_m`, `driveby.bridge_end_m`, `driveby.margin_m`, `driveby.false_alarm_rate`, `driveby.null` | `detect` | the scales (grid samples, comma-separated), the position grid, the rate and the null rule (`loo`/`loo+pairs`) |
//! | `driveby.pass_variation` | `simulate` | JSON: the rail profile (spectrum, seed, band), temperature, payload and cars set by hand |
//! | `driveby.displacement_reference` | `simulate` | `dead_load_state` (the default: displacements from the dead-load state), or the undeformed structure with `structure_self_weight` |

pub const VERSION: &str = "driveby.version";
pub const STUDY_NAME: &str = "driveby.study_name";
pub const STUDY: &str = "driveby.study";
pub const STUDY_SHA256: &str = "driveby.study_sha256";
pub const SEED: &str = "driveby.seed";
pub const BACKEND: &str = "driveby.backend";
pub const BACKEND_DESCRIPTION: &str = "driveby.backend_description";
pub const PRECISION: &str = "driveby.precision";
pub const METHOD: &str = "driveby.method";
pub const NOISE_REFERENCE: &str = "driveby.noise_reference";
pub const NOISE_REFERENCE_WINDOW: &str = "driveby.noise_reference_window";
pub const DEAD_LOAD_SAG: &str = "driveby.dead_load_sag";
pub const DISCRETISATION: &str = "driveby.discretisation";
pub const PYWT_PRECISION: &str = "driveby.pywt_precision";
pub const DT_S: &str = "driveby.dt_s";
pub const INPUT: &str = "driveby.input";
pub const COLUMN: &str = "driveby.column";
pub const MODE: &str = "driveby.mode";
pub const MODEL: &str = "driveby.model";
pub const SPEED_MPS: &str = "driveby.speed_mps";
pub const DAMAGE: &str = "driveby.damage";
pub const MOVING_FORCE_N: &str = "driveby.moving_force_n";
pub const DISPLACEMENT_REFERENCE: &str = "driveby.displacement_reference";
/// `simulate`: the pass's variation set by hand (JSON: `track_profile`, `profile_seed`,
/// `profile_band_m`, `temperature_c`, `payload_kg`, `cars`; absent ones null).
pub const PASS_VARIATION: &str = "driveby.pass_variation";
pub const SCALES: &str = "driveby.scales";
pub const GRID_STEP_M: &str = "driveby.grid_step_m";
pub const BRIDGE_START_M: &str = "driveby.bridge_start_m";
pub const BRIDGE_END_M: &str = "driveby.bridge_end_m";
pub const MARGIN_M: &str = "driveby.margin_m";
pub const FALSE_ALARM_RATE: &str = "driveby.false_alarm_rate";
pub const NULL: &str = "driveby.null";
