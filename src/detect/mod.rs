//! Damage indicators and detection statistics: null thresholds, POD with Clopper–Pearson
//! intervals, minimum detectable damage, localisation. Pure functions of arrays.
