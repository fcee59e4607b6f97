//! Damage indicators and detection statistics: null thresholds, POD with Clopper–Pearson
//! intervals, minimum detectable damage, localisation. Pure functions of arrays.
//!
//! - [`indicator`]: the fused peak of a linear combination of window-restricted CWT maps
//!   (DI = max |Y_a − Y_b|, paper Eq. 7, and its common-random-numbers form), and
//!   localisation (the bogie position at the argmax; the [`Localisation`] tally: hit rate,
//!   mean error).
//! - [`stats`]: the conformal (1 − α) null threshold, POD with its Clopper–Pearson interval
//!   ([`Pod::of_indicators`]), d90 and d90/95, and per-scenario summaries.
//!
//! How far a rule is from the best possible detector, and POD as inspectors compute it
//! (issue 12):
//!
//! - [`bound`]: the Neyman–Pearson bound on any detector of the difference signal — the
//!   matched filter Q(Q⁻¹(α) − d) when the noise variance does not depend on the damage, the
//!   exact generalised-chi-square power when it does (`std`/`rms`/`peak`/`pointwise`).
//! - [`scan`]: the GLR scan over a bank of damage templates (a detector that does not know
//!   the damage; location and size from the winning template).
//! - [`pod_model`]: MIL-HDBK-1823A hit/miss and signal-response (â vs a) POD models with a50,
//!   a90 and a90/95.
//! - [`roc`]: the empirical ROC curve and its area.
pub mod bound;
pub mod indicator;
pub mod pod_model;
pub mod roc;
mod root;
pub mod scan;
pub mod stats;

pub use indicator::{Localisation, damage_centre_m, is_hit, locate, peak_of_combination};
pub use stats::{
    CrossingStatus, GridCrossing, Pod, Summary, clopper_pearson, crossing_on_damage_grid, d90,
    d90_95, empirical_quantile, is_detected, summarize, threshold,
};
