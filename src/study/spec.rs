//! Phase 1 of reading a study file: the raw TOML schema ([`RawStudy`]), deserialised with
//! serde. Every table denies unknown fields, and every value that a rule of phase 2
//! ([`super::validate`]) checks is wrapped in [`toml::Spanned`], so a problem can name its
//! line and column. Nothing here is validated or defaulted: `None` means "not written".
//!
//! Counts (`realisations`, `count`, …) are read as `i64` rather than `usize` so that a
//! negative or zero count is reported by phase 2 with the study's own wording instead of a
//! bare serde "invalid value".
//!
//! String-valued keys naming an enum (`noise.reference`, `wavelet.backend`,
//! `wavelet.method`) are read through [`Choice`], from the enum's own names, so a new value
//! is only a new variant of the enum. The model sections are not read here but by the
//! model-file tables (`super::model_spec`).
//!
//! `RawStudy` never leaves `study/`: everything downstream takes the validated
//! [`super::Study`].

use std::fmt;
use std::marker::PhantomData;

use serde::de::value::{MapAccessDeserializer, SeqAccessDeserializer};
use serde::de::{MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};
use toml::Spanned;

use super::fields::Named;
use super::types::Method;
use crate::backend::BackendChoice;
use crate::noise::{NoiseReference, NoiseWindow};

/// A list of numbers, each with its span.
pub type SpannedList = Spanned<Vec<Spanned<f64>>>;

/// A list of 1-based elements, each with its span.
pub type SpannedElements = Spanned<Vec<Spanned<i64>>>;

/// The whole study file.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStudy {
    pub name: Option<Spanned<String>>,
    pub seed: Option<Spanned<u64>>,
    pub realisations: Option<Spanned<i64>>,
    pub null_pairs: Option<Spanned<i64>>,
    pub false_alarm_rate: Option<Spanned<f64>>,
    pub baseline_passes: Option<Spanned<i64>>,
    pub localisation_tolerance_m: Option<Spanned<f64>>,
    /// A list of speeds, or `{ start, end, step }`.
    pub speeds_kmh: Option<Spanned<ListOr<RawRange>>>,
    pub speeds_mps: Option<Spanned<ListOr<RawRange>>>,
    pub damage: Option<Spanned<RawDamageGrid>>,
    pub noise: Option<Spanned<RawNoise>>,
    pub wavelet: Option<Spanned<RawWavelet>>,
    pub outputs: Option<Spanned<RawOutputs>>,
    /// The scan detector's template bank (`[scan]`, issue 12).
    pub scan: Option<Spanned<RawScan>>,
    /// The pass-count sweep (`[passes]`, issue 12).
    pub passes: Option<Spanned<RawPasses>>,
    /// Robustness studies (`study::variability`).
    pub variability: Option<Spanned<super::variability::RawVariability>>,
    pub analysis: Option<Spanned<super::variability::RawAnalysis>>,
    /// Explicit raises of the resource limits (`study::limits`).
    pub limits: Option<Spanned<super::limits::RawLimits>>,
    // The model sections share the model-file schema and are read by its tables
    // (`study::model_spec::read_study_sections`), not here.
    pub vehicle: Option<serde::de::IgnoredAny>,
    pub track: Option<serde::de::IgnoredAny>,
    pub bridge: Option<serde::de::IgnoredAny>,
    pub simulation: Option<serde::de::IgnoredAny>,
    pub train: Option<serde::de::IgnoredAny>,
}

/// `[damage]`: the damage levels and locations of the grid.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDamageGrid {
    /// A list of depth losses, or `{ start, end, step }`.
    pub levels: Option<Spanned<ListOr<RawRange>>>,
    /// One location: these 1-based elements.
    pub elements: Option<SpannedElements>,
    /// Several locations, each a list of 1-based elements.
    pub locations: Option<Spanned<Vec<SpannedElements>>>,
    /// Several locations given by their centre, m from the left support.
    pub positions_m: Option<SpannedList>,
    /// The damaged length around each of `positions_m`, m.
    pub length_m: Option<Spanned<f64>>,
    /// The damage arose after the track was levelled: its extra dead-load sag becomes a rail
    /// profile of every damaged pass (`solver::dead_load`).
    pub dead_load_sag: Option<Spanned<bool>>,
}

/// `{ start, end, step }`: `start, start + step, …` up to and including `end`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRange {
    pub start: Spanned<f64>,
    pub end: Spanned<f64>,
    pub step: Spanned<f64>,
}

impl Expecting for RawRange {
    const WHAT: &'static str = "a list of numbers or a table { start, end, step }";
}

/// `[noise]`: the measurement-noise levels of the grid and their reference.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawNoise {
    /// Fractions of the reference (0.01 = 1 %).
    pub levels: Option<Spanned<ListOr<RawRange>>>,
    /// The same in per cent (1 = 1 %).
    pub levels_pct: Option<Spanned<ListOr<RawRange>>>,
    /// Accelerometer noise densities, µg/√Hz (implies `reference = "absolute"`).
    pub levels_ug_per_sqrt_hz: Option<Spanned<ListOr<RawRange>>>,
    pub reference: Option<Spanned<Choice<NoiseReference>>>,
    /// What the relative references' statistic is taken over: `record` or `bridge`.
    pub reference_window: Option<Spanned<Choice<NoiseWindow>>>,
}

/// `[wavelet]`: the transform and how the Monte Carlo indicators are computed.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawWavelet {
    pub scales: Option<Spanned<ListOr<RawScaleTable>>>,
    pub discretisation: Option<Spanned<RawDiscretisation>>,
    pub precision: Option<Spanned<i64>>,
    pub backend: Option<Spanned<Choice<BackendChoice>>>,
    pub method: Option<Spanned<Choice<Method>>>,
}

/// Every key of the three table forms of `wavelet.scales`; phase 2 checks that exactly one
/// form is complete.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScaleTable {
    pub start: Option<Spanned<f64>>,
    pub end: Option<Spanned<f64>>,
    pub step: Option<Spanned<f64>>,
    pub log_start: Option<Spanned<f64>>,
    pub log_end: Option<Spanned<f64>>,
    pub count: Option<Spanned<i64>>,
    pub band_hz: Option<SpannedList>,
}

impl Expecting for RawScaleTable {
    const WHAT: &'static str = "a list of scales or a table { start, end, step }, \
         { log_start, log_end, count } or { band_hz = [lo, hi], count }";
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RawDiscretisation {
    Sampled,
    Pywt,
}

/// `[outputs]`: the optional outputs.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawOutputs {
    pub realisations: Option<bool>,
    pub signals: Option<bool>,
    /// Damage levels whose noise-free scalograms (and difference maps) are written.
    pub scalograms: Option<SpannedList>,
    /// Noise levels (of the grid) of the noisy example maps; `[]` for none.
    pub noisy_maps: Option<SpannedList>,
    pub plots: Option<bool>,
}

/// `[scan]`: the GLR scan detector's template bank (`detect::scan`).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScan {
    /// `false`: no scan (and no template passes simulated).
    pub enabled: Option<Spanned<bool>>,
    /// Damage locations of the bank, spread evenly along the span.
    pub locations: Option<Spanned<i64>>,
    /// `"linear"` (one template per zone, its amplitude fitted: every level) or `"grid"`
    /// (`levels` templates per zone).
    pub templates: Option<Spanned<RawBankTemplates>>,
    /// Damage levels of the grid bank, evenly spaced up to `max_level`.
    pub levels: Option<Spanned<i64>>,
    /// The bank's largest damage level (default: the grid's largest).
    pub max_level: Option<Spanned<f64>>,
}

/// `[scan] templates`: the bank's levels (`super::BankLevels`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RawBankTemplates {
    Linear,
    Grid,
}

/// `[passes]`: the numbers of passes swept (`super::PassSweep`).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPasses {
    /// K_test, swept at the study's `baseline_passes`.
    pub tested: Option<SpannedElements>,
    /// K_baseline, swept at K_test = 1.
    pub baseline: Option<SpannedElements>,
}

/// What a [`ListOr`] table form says it expects when the value has the wrong type.
pub trait Expecting {
    const WHAT: &'static str;
}

/// A TOML value that is either an array of numbers or a table `T` (e.g. a range).
#[derive(Debug)]
pub enum ListOr<T> {
    List(Vec<Spanned<f64>>),
    Table(T),
}

impl<'de, T: Deserialize<'de> + Expecting> Deserialize<'de> for ListOr<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(PhantomData<T>);
        impl<'de, T: Deserialize<'de> + Expecting> Visitor<'de> for V<T> {
            type Value = ListOr<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(T::WHAT)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Self::Value, A::Error> {
                Vec::deserialize(SeqAccessDeserializer::new(seq)).map(ListOr::List)
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Self::Value, A::Error> {
                T::deserialize(MapAccessDeserializer::new(map)).map(ListOr::Table)
            }
        }
        d.deserialize_any(V(PhantomData))
    }
}

/// A string naming one value of a [`Named`] enum (`reference = "std"`); any other string is
/// toml's `unknown variant `x`, expected one of `a`, `b`` error. A new value is a new variant
/// of the enum, nothing here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Choice<T>(pub T);

impl<'de, T: Named> Deserialize<'de> for Choice<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        T::from_name(&name).map(Choice).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "unknown variant `{name}`, expected one of {}",
                T::names_list()
            ))
        })
    }
}

impl Named for NoiseReference {
    fn all() -> &'static [Self] {
        &NoiseReference::ALL
    }
    fn name(&self) -> &'static str {
        NoiseReference::name(self)
    }
}

impl Named for NoiseWindow {
    fn all() -> &'static [Self] {
        &NoiseWindow::ALL
    }
    fn name(&self) -> &'static str {
        NoiseWindow::name(self)
    }
}

impl Named for BackendChoice {
    fn all() -> &'static [Self] {
        &BackendChoice::ALL
    }
    fn name(&self) -> &'static str {
        BackendChoice::name(self)
    }
}

impl Named for Method {
    fn all() -> &'static [Self] {
        &Method::ALL
    }
    fn name(&self) -> &'static str {
        Method::name(self)
    }
}
