//! Every random input: counter-based streams keyed by (study seed, purpose, realisation) and
//! the measurement-noise models.
//!
//! - [`stream`]: the ChaCha8 stream of one (seed, [`Purpose`], realisation, slot) and our own
//!   Box–Muller standard normals (values pinned by a golden test).
//! - [`normal`]: the Box–Muller arithmetic itself (our own `ln`, sine and cosine of a
//!   fraction of a turn), the same bits on every platform, vectorised over blocks of pairs.
//! - [`factors`]: the distributions of pass-to-pass factors (speed, payload, temperature, …)
//!   and their draws.
//! - [`irregularity`]: vertical rail irregularity spectra (FRA, German, tables) and their
//!   random realisations (spectral representation).
//! - [`measurement`]: y + ε·a·n, the [`NoiseAmplitude`] a of a clean signal for the noise
//!   references `std | rms | peak | pointwise` (one number per signal, or one per sample).
pub mod factors;
pub mod irregularity;
pub mod measurement;
pub mod normal;
pub mod stream;

pub use measurement::{NoiseAmplitude, NoiseReference, NoiseWindow};
pub use stream::{
    Purpose, fill_unit_noise, fill_unit_noise_over, mean_unit_noise, mean_unit_noise_over,
    slot_stream, standard_normals, unit_noise,
};
