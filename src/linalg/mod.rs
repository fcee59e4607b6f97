//! Banded linear algebra, used by [`crate::model`] (assembly into banded storage) and
//! the solver (factorisations and solves) alike, so neither imports the other for it.
//! Pure numerics: no files, no printing.
//!
//! - [`banded`]: symmetric banded storage ([`BandedSym`]), the fused `M·p + C·q` product
//!   ([`banded::BandPair`]) and an in-place LDLᵀ with forward/backward substitution.
//! - [`twochain`]: the same SPD solve as two interleaved substitution chains
//!   ([`TwoChain`], the Newmark hot path).
//! - [`lanes`]: `f64` or four independent lanes ([`F64x4`]) for the solves and products, so
//!   that passes sharing every matrix step together.
//!
//! # Instruction sets
//!
//! The pass loop (`solver::pass`, with the solve, the product, the wheel system and the
//! Newmark update inlined into it) and [`BandedSym::inverse_columns`] are compiled for the
//! baseline x86-64 (SSE2) and, behind a run-time check of the CPU
//! (`is_x86_feature_detected!`), for AVX2 and for AVX-512 (F + VL).
//! The builds do the same IEEE-754 operations in the same order — Rust never contracts
//! `a·b + c` into a fused multiply–add and never reassociates floating-point sums — so every
//! result is the same bit for bit on any x86-64 CPU (tested: `solver::pass`,
//! `simd_and_baseline_builds_agree_bit_for_bit`); AVX2 only holds four lanes in one register
//! instead of two, and AVX-512 gives the loops 32 vector registers instead of 16 (the likely
//! reason it is faster, also for four lanes, which keep 256-bit vectors: the solve's window
//! of the last 6 rows of both chains is 12 registers on its own; not profiled). Measured
//! (BENCHMARKS.md): four passes stepped together 0.60×, one pass 0.93× (AVX2 against SSE2);
//! one pass 0.91×, four lanes 0.85× (AVX-512 against AVX2, on a Zen 4 core). A whole-crate `target-cpu=native` build stepped four lanes 1.06×
//! slower, and eight lanes (an `F64x8`) under AVX-512 cost the same per pass as two groups
//! of four.
pub mod banded;
pub mod lanes;
pub mod twochain;

pub use banded::BandedSym;
pub use lanes::{F64x4, Lanes};
pub use twochain::TwoChain;

/// A failure of a banded factorisation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinalgError {
    /// A pivot of the LDLᵀ factorisation is not positive: the matrix is not SPD.
    #[error("matrix is not positive definite: pivot {pivot} is {value:e}")]
    NotPositiveDefinite { pivot: usize, value: f64 },
    /// The matrix is too small for the two-chain split (`n < 4·(kd + 1)`).
    #[error("two-chain split needs n >= 4(kd+1), got n = {n}, kd = {kd}")]
    TooSmallToSplit { n: usize, kd: usize },
}
