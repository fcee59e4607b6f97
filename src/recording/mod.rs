//! Recorded passes → calibrated detections: the numerics of `driveby detect`, pure functions
//! of arrays (files are read by [`crate::signal_file`] and written by
//! [`crate::output`]; nothing here touches a file or prints).
//!
//! A user with an instrumented fleet has recordings — a bogie accelerometer sampled at some
//! rate, with a position along the track (GNSS or odometry) or a known speed — and wants them
//! scored against a healthy baseline exactly as a study scores simulated passes. The
//! pipeline, one file per step:
//!
//! 1. [`pass`]: a file's columns → one [`PassRecording`] per pass (a `pass` column splits a
//!    file), accelerations in m/s² (`*_g` columns × 9.80665).
//! 2. [`grid`]: the common [`PositionGrid`] — step Δx, the bridge `[x0, x1]` with a margin
//!    either side, and the window of grid samples on the bridge where indicators are taken.
//! 3. [`resample`]: the rules a recording must meet (time strictly increasing, position never
//!    decreasing, no gap over the limit, the bridge covered with its margin, sampling fast
//!    enough for the smallest scale), then the pass on the grid: a quadratic least-squares
//!    fit of position against time, a uniform time base, a zero-phase Blackman-windowed-sinc
//!    anti-alias low-pass when the recording is denser than the grid, and Catmull–Rom cubic
//!    interpolation at the times the fit puts the sensor at each grid position
//!    ([`GridPass`]).
//! 4. [`null`]: the null distribution from the baseline itself — each baseline pass against
//!    the mean of the others (leave-one-out), plus leave-two-out pairs when the fleet is
//!    large — scaled to the tested pass's baseline size.
//! 5. [`score`](mod@score): the baseline mean's transform, the null indicators, and per tested pass its
//!    DI = max |W(baseline mean) − W(pass)| over the scales and the window (paper Eq. 7),
//!    its conformal p-value, the decision at the requested false-alarm rate, the location
//!    (grid position at the argmax) and the scale.
//! 6. [`calibrate`]: what a baseline fleet says about itself for a study of the same fleet:
//!    the pass-to-pass scatter (noise level) and the spread of speeds.
//!
//! Errors name the pass (its file, and its `pass` label for a file of several), and where a
//! sample is at fault the column and the file row (counted from 1 over the data, as
//! [`crate::signal_file`] does).
pub mod calibrate;
pub mod grid;
pub mod null;
pub mod pass;
pub mod resample;
pub mod score;

pub use calibrate::{FleetEstimate, estimate_fleet};
pub use grid::PositionGrid;
pub use null::{NullIndicator, NullKind, NullRule, min_baseline_passes};
pub use pass::{AccelUnits, PassRecording, Track, split_passes};
pub use resample::{GridPass, PassDiagnostics, ResampleSettings, resample_pass};
pub use score::{Scores, TestScore, score};

/// A recording, or the set of them, breaks a rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecordingError {
    /// One sample: the pass, the column, the file row, the rule and the value.
    #[error("{pass}: column `{column}`, row {row}: {rule}, got {got}")]
    Sample {
        pass: String,
        column: String,
        row: usize,
        rule: String,
        got: String,
    },
    /// A pass as a whole (coverage, sampling rate, speed).
    #[error("{pass}: {rule}")]
    Pass { pass: String, rule: String },
    /// The set of passes (how many, their units, duplicates).
    #[error("{0}")]
    Fleet(String),
}
