//! Every random input: counter-based streams keyed by (study seed, purpose, realisation) and
//! the measurement-noise models.
pub mod measurement;

pub use measurement::NoiseReference;
