//! The crate-wide error: one variant per module boundary, each wrapping that module's own
//! error type so callers can match on where a failure came from.

/// Any failure of a driveby library call.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The time integration or a factorisation failed.
    #[error(transparent)]
    Solver(#[from] crate::solver::SolverError),
    /// The wavelet transform failed (bad plan, bad input, backend failure).
    #[error(transparent)]
    Cwt(#[from] crate::wavelet::CwtError),
    /// A study or model file is invalid.
    #[error(transparent)]
    Study(#[from] crate::study::StudyErrors),
    /// Writing an output file failed.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
}
