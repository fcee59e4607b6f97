//! *How* the model evolves: Newmark-β time stepping with the moving wheel contact, and modal
//! analysis, on the banded factorisations of [`crate::linalg`]. Pure numerics: no files, no
//! printing.
//!
//! - [`newmark`]: Newmark-β constants and the constant-matrix integrator.
//! - [`coupling`]: the moving wheel coupling as a bordered (Woodbury) update.
//! - [`pass`]: one vehicle pass ([`simulate_pass`]) and the moving-force run.
//! - [`dead_load`]: the static dead-load state and the sag a damage adds under a level rail.
//! - [`modes`]: natural frequencies of the beam and of the track + bridge.
pub mod coupling;
pub mod dead_load;
pub mod modes;
pub mod newmark;
pub mod pass;
pub mod record;

pub use dead_load::dead_load_sag;
pub use pass::{
    simulate_moving_force, simulate_pass, simulate_pass_head, simulate_pass_over,
    simulate_passes_over,
};
pub use record::{PassRecord, SolverWarning};

/// A failure of a solve.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolverError {
    /// A banded factorisation met a non-positive pivot.
    #[error("matrix is not positive definite: pivot {pivot} is {value:e}")]
    NotPositiveDefinite { pivot: usize, value: f64 },
    /// The state became NaN or infinite.
    #[error("non-finite state at step {step} (t = {time_s:.6} s)")]
    NonFinite { step: usize, time_s: f64 },
    /// Parameters the solver cannot use (validated callers never hit this).
    #[error("invalid model: {0}")]
    InvalidModel(String),
}

impl From<crate::linalg::LinalgError> for SolverError {
    fn from(e: crate::linalg::LinalgError) -> Self {
        use crate::linalg::LinalgError;
        match e {
            LinalgError::NotPositiveDefinite { pivot, value } => {
                Self::NotPositiveDefinite { pivot, value }
            }
            too_small @ LinalgError::TooSmallToSplit { .. } => {
                Self::InvalidModel(too_small.to_string())
            }
        }
    }
}
