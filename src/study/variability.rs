//! Robustness studies: the `[variability]` section (pass-to-pass and site-to-site variation)
//! and `[analysis]`, from TOML to the validated [`Variability`].
//!
//! ```toml
//! [variability]
//! name = "all"                     # the configuration's name in every output
//! baseline_passes = 10             # K healthy passes averaged into each realisation's baseline
//! factorial = false                # true: none / each factor alone / all, as configurations
//! speed_kmh = { mean = 120, std = 5 }            # per pass (a number, {mean, std},
//! payload_kg = { uniform = [0, 11873] }          #   {uniform = [a, b]} or {values = [...]})
//! primary_stiffness_factor = 1.0                 # scale factors on the suspension, per pass
//! secondary_stiffness_factor = 1.0
//! primary_damping_factor = 1.0
//! secondary_damping_factor = 1.0
//! temperature_c = { uniform = [-5, 30] }         # per pass: the bridge's E(T)
//! thermal_coefficient_per_c = -0.003             # E(T) = E·(1 + θ·(T − T_ref))
//! thermal_reference_c = 20
//!
//! [variability.track_profile]      # the site's rail profile, drawn once per realisation
//! spectrum = "fra:4"               # "fra:1".."fra:6" | "german-low" | "german-high" |
//!                                  # "psd:FILE.csv", or { values = ["fra:4", "fra:6"] }
//! wavelength_band_m = [1, 100]
//! scale = 1.0                      # amplitude factor on the spectrum's profile
//!
//! [variability.track_evolution]    # added between the baseline and the tested passes
//! spectrum = "fra:6"
//!
//! [variability.train]
//! cars = 3                         # identical cars (the model's [train] cars)
//! signal = "front_bogie"           # or "every_bogie": the mean of every bogie's sensor
//!
//! [analysis]
//! domain = "position"              # "time" | "position" (default: position when speeds vary
//!                                  # or with every_bogie, time otherwise)
//! ```
//!
//! Rules (all checked at once, `file:line:col: field: rule, got value`): a normal factor needs
//! `std ≥ 0` and is truncated to `mean ± 4·std` and to its physical range by redrawing
//! (`noise::factors`): speeds > 0 km/h, payloads ≥ 0 kg, suspension factors > 0, temperatures
//! where E(T) stays ≥ 10 % of E; a uniform needs `a ≤ b` inside that range; values must be
//! non-empty and inside it. A PSD table is a CSV of `wavenumber_rad_per_m,psd_m2_per_rad_per_m`
//! (or `wavenumber_cycles_per_m,psd_m3`, converted), read relative to the study file, and must
//! cover the wavelength band. The grid of a variability study has one nominal speed: its spread
//! is `speed_kmh` here, and the study's `speeds_kmh` may not be given as well.

use std::path::Path;

use serde::de::value::MapAccessDeserializer;
use serde::de::{MapAccess, Visitor};
use serde::{Deserialize, Deserializer};
use toml::Spanned;

use super::diag::Diagnostics;
use super::fields::Named;
use super::spec::Choice;
use crate::model::kmh_to_mps;
use crate::model::temperature::ThermalLaw;
use crate::noise::factors::Distribution;
use crate::noise::irregularity::{TrackSpectrum, WavelengthBand};

/// Which bogies carry an accelerometer whose signal is analysed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sensors {
    /// The front bogie of the first car (the paper's signal).
    #[default]
    FrontBogie,
    /// Every bogie of the train: their signals, aligned in position, are averaged.
    EveryBogie,
}

impl Named for Sensors {
    fn all() -> &'static [Self] {
        &[Sensors::FrontBogie, Sensors::EveryBogie]
    }
    fn name(&self) -> &'static str {
        match self {
            Self::FrontBogie => "front_bogie",
            Self::EveryBogie => "every_bogie",
        }
    }
}

/// The axis the signals are compared on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Domain {
    /// Sample by sample in time (every pass at the same speed).
    #[default]
    Time,
    /// Resampled onto a common grid of the front bogie's position (passes at different
    /// speeds, or several sensors), spacing v_nominal·dt.
    Position,
}

impl Named for Domain {
    fn all() -> &'static [Self] {
        &[Domain::Time, Domain::Position]
    }
    fn name(&self) -> &'static str {
        match self {
            Self::Time => "time",
            Self::Position => "position",
        }
    }
}

/// A rail-profile spectrum and how it is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileSpec {
    /// The spectra a realisation draws one of (uniformly), with their names as written.
    pub spectra: Vec<(String, TrackSpectrum)>,
    pub band: WavelengthBand,
    /// Amplitude factor on the realised profile.
    pub scale: f64,
}

/// The validated `[variability]` and `[analysis]` sections (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Variability {
    pub name: String,
    pub baseline_passes: usize,
    pub factorial: bool,
    /// Per pass, m/s.
    pub speed_mps: Distribution,
    /// Added to the body mass, per pass, kg.
    pub payload_kg: Distribution,
    pub primary_stiffness_factor: Distribution,
    pub secondary_stiffness_factor: Distribution,
    pub primary_damping_factor: Distribution,
    pub secondary_damping_factor: Distribution,
    /// Per pass, °C; `None`: the bridge's modulus as given.
    pub temperature_c: Option<Distribution>,
    pub thermal: ThermalLaw,
    pub track_profile: Option<ProfileSpec>,
    pub track_evolution: Option<ProfileSpec>,
    /// The train's cars (also in the study's model).
    pub cars: usize,
    pub sensors: Sensors,
    pub domain: Domain,
}

/// The groups of factors a configuration lets vary (the rest held at their nominal value).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Varying {
    pub speed: bool,
    pub vehicle: bool,
    pub temperature: bool,
    pub track_profile: bool,
    pub track_evolution: bool,
}

impl Varying {
    /// Nothing varies.
    pub const NONE: Varying = Varying {
        speed: false,
        vehicle: false,
        temperature: false,
        track_profile: false,
        track_evolution: false,
    };

    /// Whether any factor varies.
    pub fn any(&self) -> bool {
        self.speed || self.vehicle || self.temperature || self.track_profile || self.track_evolution
    }
}

/// One configuration of a variability study: its name and what varies.
#[derive(Debug, Clone, PartialEq)]
pub struct Configuration {
    pub name: String,
    pub varying: Varying,
}

impl Variability {
    /// Which factor groups the section makes random (or, for the profiles, present).
    pub fn varying(&self) -> Varying {
        Varying {
            speed: !self.speed_mps.is_fixed(),
            vehicle: [
                &self.payload_kg,
                &self.primary_stiffness_factor,
                &self.secondary_stiffness_factor,
                &self.primary_damping_factor,
                &self.secondary_damping_factor,
            ]
            .iter()
            .any(|d| !d.is_fixed()),
            temperature: self.temperature_c.as_ref().is_some_and(|d| !d.is_fixed()),
            track_profile: self.track_profile.is_some(),
            track_evolution: self.track_evolution.is_some(),
        }
    }

    /// The configurations to run, in output order: the section as written, or with
    /// `factorial` "none", each varying group alone, and "all".
    pub fn configurations(&self) -> Vec<Configuration> {
        let all = self.varying();
        if !self.factorial {
            return vec![Configuration {
                name: self.name.clone(),
                varying: all,
            }];
        }
        let mut out = vec![Configuration {
            name: "none".into(),
            varying: Varying::NONE,
        }];
        let alone = |f: fn(&mut Varying)| {
            let mut v = Varying::NONE;
            f(&mut v);
            v
        };
        let groups: [(&str, bool, Varying); 5] = [
            ("speed", all.speed, alone(|v| v.speed = true)),
            ("vehicle", all.vehicle, alone(|v| v.vehicle = true)),
            (
                "temperature",
                all.temperature,
                alone(|v| v.temperature = true),
            ),
            (
                "track_profile",
                all.track_profile,
                alone(|v| v.track_profile = true),
            ),
            (
                "track_evolution",
                all.track_evolution,
                alone(|v| v.track_evolution = true),
            ),
        ];
        for (name, present, varying) in groups {
            if present {
                out.push(Configuration {
                    name: name.into(),
                    varying,
                });
            }
        }
        out.push(Configuration {
            name: "all".into(),
            varying: all,
        });
        out
    }
}

// ---------------------------------------------------------------------------------------------
// Phase 1: the raw schema.
// ---------------------------------------------------------------------------------------------

/// `[variability]` as written.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawVariability {
    pub name: Option<Spanned<String>>,
    pub baseline_passes: Option<Spanned<i64>>,
    pub factorial: Option<Spanned<bool>>,
    pub speed_kmh: Option<Spanned<RawFactor>>,
    pub payload_kg: Option<Spanned<RawFactor>>,
    pub primary_stiffness_factor: Option<Spanned<RawFactor>>,
    pub secondary_stiffness_factor: Option<Spanned<RawFactor>>,
    pub primary_damping_factor: Option<Spanned<RawFactor>>,
    pub secondary_damping_factor: Option<Spanned<RawFactor>>,
    pub temperature_c: Option<Spanned<RawFactor>>,
    pub thermal_coefficient_per_c: Option<Spanned<f64>>,
    pub thermal_reference_c: Option<Spanned<f64>>,
    pub track_profile: Option<Spanned<RawProfile>>,
    pub track_evolution: Option<Spanned<RawProfile>>,
    pub train: Option<Spanned<RawTrain>>,
}

/// `[analysis]` as written.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAnalysis {
    pub domain: Option<Spanned<Choice<Domain>>>,
}

/// `[variability.track_profile]` / `[variability.track_evolution]` as written.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawProfile {
    pub spectrum: Option<Spanned<RawSpectra>>,
    pub wavelength_band_m: Option<Spanned<Vec<Spanned<f64>>>>,
    pub scale: Option<Spanned<f64>>,
}

/// `[variability.train]` as written.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTrain {
    pub cars: Option<Spanned<i64>>,
    pub signal: Option<Spanned<Choice<Sensors>>>,
}

/// A factor: a number, or `{ mean, std }`, `{ uniform = [a, b] }`, `{ values = [...] }`.
#[derive(Debug)]
pub enum RawFactor {
    Number(f64),
    Table(RawFactorTable),
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFactorTable {
    pub mean: Option<Spanned<f64>>,
    pub std: Option<Spanned<f64>>,
    pub uniform: Option<Spanned<Vec<Spanned<f64>>>>,
    pub values: Option<Spanned<Vec<Spanned<f64>>>>,
}

impl<'de> Deserialize<'de> for RawFactor {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawFactor;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "a number or a table { mean, std }, { uniform = [a, b] } or { values = [...] }",
                )
            }
            fn visit_f64<E>(self, v: f64) -> Result<RawFactor, E> {
                Ok(RawFactor::Number(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<RawFactor, E> {
                Ok(RawFactor::Number(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<RawFactor, E> {
                Ok(RawFactor::Number(v as f64))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RawFactor, A::Error> {
                RawFactorTable::deserialize(MapAccessDeserializer::new(map)).map(RawFactor::Table)
            }
        }
        d.deserialize_any(V)
    }
}

/// A spectrum name, or `{ values = [names...] }`.
#[derive(Debug)]
pub enum RawSpectra {
    One(String),
    Values(Vec<Spanned<String>>),
}

impl<'de> Deserialize<'de> for RawSpectra {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Values {
            values: Vec<Spanned<String>>,
        }
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawSpectra;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a spectrum name (\"fra:4\", \"german-low\", \"german-high\", \"psd:FILE.csv\") or { values = [names] }")
            }
            fn visit_str<E>(self, v: &str) -> Result<RawSpectra, E> {
                Ok(RawSpectra::One(v.to_string()))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RawSpectra, A::Error> {
                Values::deserialize(MapAccessDeserializer::new(map))
                    .map(|v| RawSpectra::Values(v.values))
            }
        }
        d.deserialize_any(V)
    }
}

// ---------------------------------------------------------------------------------------------
// Phase 2: the rules.
// ---------------------------------------------------------------------------------------------

/// The physical range of a factor: (lo, hi, inclusive lo, rule).
struct Range {
    lo: f64,
    hi: f64,
    lo_open: bool,
    rule: &'static str,
}

impl Range {
    fn contains(&self, v: f64) -> bool {
        v.is_finite()
            && (if self.lo_open {
                v > self.lo
            } else {
                v >= self.lo
            })
            && v <= self.hi
    }
}

/// Reads a factor under `field`; `default` when absent.
fn factor(
    raw: Option<&Spanned<RawFactor>>,
    field: &str,
    range: &Range,
    default: Distribution,
    d: &mut Diagnostics<'_>,
) -> Option<Distribution> {
    let Some(s) = raw else {
        return Some(default);
    };
    let bad = |d: &mut Diagnostics<'_>, span: std::ops::Range<usize>, v: f64| {
        d.at(span, field, range.rule, v);
    };
    match s.get_ref() {
        RawFactor::Number(v) => {
            if range.contains(*v) {
                Some(Distribution::Fixed(*v))
            } else {
                bad(d, s.span(), *v);
                None
            }
        }
        RawFactor::Table(t) => {
            let forms = [
                t.mean.is_some() || t.std.is_some(),
                t.uniform.is_some(),
                t.values.is_some(),
            ];
            if forms.iter().filter(|f| **f).count() != 1 {
                let got = d.written(s.span());
                d.at(
                    s.span(),
                    field,
                    "give exactly one of { mean, std }, { uniform = [a, b] } or { values = [...] }",
                    got,
                );
                return None;
            }
            if let (Some(m), Some(sd)) = (&t.mean, &t.std) {
                let (mean, std) = (*m.get_ref(), *sd.get_ref());
                let mut ok = true;
                if !range.contains(mean) {
                    bad(d, m.span(), mean);
                    ok = false;
                }
                if !(std.is_finite() && std >= 0.0) {
                    d.at(
                        sd.span(),
                        &format!("{field}.std"),
                        "must be finite and ≥ 0",
                        std,
                    );
                    ok = false;
                }
                return ok.then_some(Distribution::Normal {
                    mean,
                    std,
                    lo: range.lo,
                    hi: range.hi,
                });
            }
            if t.mean.is_some() || t.std.is_some() {
                let got = d.written(s.span());
                d.at(
                    s.span(),
                    field,
                    "a normal factor needs both mean and std",
                    got,
                );
                return None;
            }
            if let Some(u) = &t.uniform {
                let v = u.get_ref();
                if v.len() != 2 {
                    let got = d.written(u.span());
                    d.at(u.span(), &format!("{field}.uniform"), "must be [a, b]", got);
                    return None;
                }
                let (a, b) = (*v[0].get_ref(), *v[1].get_ref());
                let mut ok = true;
                for x in &v[..] {
                    if !range.contains(*x.get_ref()) {
                        bad(d, x.span(), *x.get_ref());
                        ok = false;
                    }
                }
                if ok && a > b {
                    let got = d.written(u.span());
                    d.at(u.span(), &format!("{field}.uniform"), "needs a ≤ b", got);
                    ok = false;
                }
                return ok.then_some(Distribution::Uniform { lo: a, hi: b });
            }
            let vals = t.values.as_ref().expect("one form is given");
            if vals.get_ref().is_empty() {
                d.at(
                    vals.span(),
                    &format!("{field}.values"),
                    "must not be empty",
                    "[]",
                );
                return None;
            }
            let mut ok = true;
            for x in vals.get_ref() {
                if !range.contains(*x.get_ref()) {
                    bad(d, x.span(), *x.get_ref());
                    ok = false;
                }
            }
            ok.then(|| Distribution::Values(vals.get_ref().iter().map(|x| *x.get_ref()).collect()))
        }
    }
}

/// One spectrum by name (`fra:N`, `german-low`, `german-high`, `psd:FILE`), PSD files read
/// relative to `study_dir` (the study file's folder; the working directory on the CLI).
///
/// # Errors
/// The rule the name breaks, or the PSD file's problem (naming file and line).
pub fn spectrum(name: &str, study_dir: &Path) -> Result<TrackSpectrum, String> {
    if let Some(class) = name.strip_prefix("fra:") {
        return match class.parse::<u8>() {
            Ok(c @ 1..=6) => Ok(TrackSpectrum::Fra(c)),
            _ => Err("the FRA class must be 1 to 6 (\"fra:4\")".to_string()),
        };
    }
    match name {
        "german-low" => return Ok(TrackSpectrum::GermanLow),
        "german-high" => return Ok(TrackSpectrum::GermanHigh),
        _ => {}
    }
    if let Some(file) = name.strip_prefix("psd:") {
        let path = study_dir.join(file);
        return read_psd_table(&path).map(TrackSpectrum::Table);
    }
    Err(
        "must be \"fra:1\" to \"fra:6\", \"german-low\", \"german-high\" or \"psd:FILE.csv\""
            .to_string(),
    )
}

/// A PSD table: a CSV with the header `wavenumber_rad_per_m,psd_m2_per_rad_per_m` (or
/// `wavenumber_cycles_per_m,psd_m3`, converted to rad/m: Ω = 2πn, S_Ω = S_n/(2π)).
fn read_psd_table(path: &Path) -> Result<Vec<(f64, f64)>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read the PSD table {}: {e}", path.display()))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines
        .next()
        .ok_or_else(|| format!("{}: empty PSD table", path.display()))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let tau = std::f64::consts::TAU;
    let per_cycle = match cols.as_slice() {
        ["wavenumber_rad_per_m", "psd_m2_per_rad_per_m"] => false,
        ["wavenumber_cycles_per_m", "psd_m3"] => true,
        _ => {
            return Err(format!(
                "{}:1: the header must be `wavenumber_rad_per_m,psd_m2_per_rad_per_m` or \
                 `wavenumber_cycles_per_m,psd_m3`, got `{header}`",
                path.display()
            ));
        }
    };
    let mut out = Vec::new();
    for (i, line) in lines {
        let v: Vec<&str> = line.split(',').map(str::trim).collect();
        let parse = |s: &str| s.parse::<f64>().ok();
        match v.as_slice() {
            [a, b] if parse(a).is_some() && parse(b).is_some() => {
                let (w, s) = (parse(a).unwrap(), parse(b).unwrap());
                out.push(if per_cycle {
                    (tau * w, s / tau)
                } else {
                    (w, s)
                });
            }
            _ => {
                return Err(format!(
                    "{}:{}: a row must be two numbers, got `{line}`",
                    path.display(),
                    i + 1
                ));
            }
        }
    }
    let t = TrackSpectrum::Table(out.clone());
    t.check().map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(out)
}

fn profile(
    raw: &Spanned<RawProfile>,
    field: &str,
    study_dir: &Path,
    d: &mut Diagnostics<'_>,
) -> Option<ProfileSpec> {
    let p = raw.get_ref();
    let band = match &p.wavelength_band_m {
        None => Some(WavelengthBand::default()),
        Some(b) => match b.get_ref().as_slice() {
            [lo, hi] => {
                let band = WavelengthBand {
                    min_m: *lo.get_ref(),
                    max_m: *hi.get_ref(),
                };
                match TrackSpectrum::GermanLow.check_band(&band) {
                    Ok(()) => Some(band),
                    Err(_) => {
                        let got = d.written(b.span());
                        d.at(
                            b.span(),
                            &format!("{field}.wavelength_band_m"),
                            "must be [min, max] with 0 < min < max, m",
                            got,
                        );
                        None
                    }
                }
            }
            _ => {
                let got = d.written(b.span());
                d.at(
                    b.span(),
                    &format!("{field}.wavelength_band_m"),
                    "must be [min, max], m",
                    got,
                );
                None
            }
        },
    };
    let scale = match &p.scale {
        None => Some(1.0),
        Some(s) if s.get_ref().is_finite() && *s.get_ref() >= 0.0 => Some(*s.get_ref()),
        Some(s) => {
            d.at(
                s.span(),
                &format!("{field}.scale"),
                "must be finite and ≥ 0",
                s.get_ref(),
            );
            None
        }
    };
    let names: Vec<(String, std::ops::Range<usize>)> = match &p.spectrum {
        None => {
            d.at(
                raw.span(),
                &format!("{field}.spectrum"),
                "is required (e.g. spectrum = \"fra:4\")",
                "nothing",
            );
            return None;
        }
        Some(s) => match s.get_ref() {
            RawSpectra::One(n) => vec![(n.clone(), s.span())],
            RawSpectra::Values(v) if v.is_empty() => {
                d.at(
                    s.span(),
                    &format!("{field}.spectrum"),
                    "must list at least one spectrum",
                    "[]",
                );
                return None;
            }
            RawSpectra::Values(v) => v.iter().map(|n| (n.get_ref().clone(), n.span())).collect(),
        },
    };
    let mut spectra = Vec::new();
    for (name, span) in names {
        match spectrum(&name, study_dir) {
            Ok(sp) => {
                if let Some(b) = &band
                    && let Err(e) = sp.check_band(b)
                {
                    d.at(span, &format!("{field}.spectrum"), &e.to_string(), &name);
                    continue;
                }
                spectra.push((name, sp));
            }
            Err(rule) => d.at(span, &format!("{field}.spectrum"), &rule, &name),
        }
    }
    let (band, scale) = (band?, scale?);
    (!spectra.is_empty()).then_some(ProfileSpec {
        spectra,
        band,
        scale,
    })
}

/// Phase 2 of `[variability]` and `[analysis]`: `None` without a `[variability]` section
/// (then `[analysis]` must not be given either). `nominal_speed_mps` is the study's grid speed,
/// the default of `speed_kmh`; `model_cars` the model's `[train] cars` (and whether it was
/// written).
pub fn validate(
    raw: Option<&Spanned<RawVariability>>,
    analysis: Option<&Spanned<RawAnalysis>>,
    nominal_speed_mps: f64,
    model_cars: (usize, bool),
    study_dir: &Path,
    d: &mut Diagnostics<'_>,
) -> Option<Option<Variability>> {
    let Some(raw_s) = raw else {
        if let Some(a) = analysis {
            d.at(
                a.span(),
                "analysis",
                "only applies to a variability study (add a [variability] section)",
                "[analysis]",
            );
            return None;
        }
        return Some(None);
    };
    let v = raw_s.get_ref();
    let mut ok = true;
    let name = match &v.name {
        None => "variability".to_string(),
        Some(n) if !n.get_ref().trim().is_empty() => n.get_ref().clone(),
        Some(n) => {
            d.at(n.span(), "variability.name", "must not be empty", "\"\"");
            ok = false;
            String::new()
        }
    };
    let baseline_passes = match &v.baseline_passes {
        None => 10,
        Some(k) if *k.get_ref() >= 1 => *k.get_ref() as usize,
        Some(k) => {
            d.at(
                k.span(),
                "variability.baseline_passes",
                "must be at least 1",
                k.get_ref(),
            );
            ok = false;
            1
        }
    };
    let positive = Range {
        lo: 0.0,
        hi: f64::INFINITY,
        lo_open: true,
        rule: "must be > 0",
    };
    let non_negative = Range {
        lo: 0.0,
        hi: f64::INFINITY,
        lo_open: false,
        rule: "must be ≥ 0, kg",
    };
    let kmh = factor(
        v.speed_kmh.as_ref(),
        "variability.speed_kmh",
        &Range {
            rule: "must be > 0 km/h",
            ..positive
        },
        Distribution::Fixed(crate::model::mps_to_kmh(nominal_speed_mps)),
        d,
    );
    let speed_mps = kmh.map(|k| match k {
        Distribution::Fixed(v) => Distribution::Fixed(kmh_to_mps(v)),
        Distribution::Normal { mean, std, lo, hi } => Distribution::Normal {
            mean: kmh_to_mps(mean),
            std: kmh_to_mps(std),
            lo: kmh_to_mps(lo),
            hi: kmh_to_mps(hi),
        },
        Distribution::Uniform { lo, hi } => Distribution::Uniform {
            lo: kmh_to_mps(lo),
            hi: kmh_to_mps(hi),
        },
        Distribution::Values(v) => Distribution::Values(v.into_iter().map(kmh_to_mps).collect()),
    });
    let payload_kg = factor(
        v.payload_kg.as_ref(),
        "variability.payload_kg",
        &non_negative,
        Distribution::Fixed(0.0),
        d,
    );
    let factor_range = Range {
        rule: "must be > 0 (a scale factor)",
        ..positive
    };
    let one = || Distribution::Fixed(1.0);
    let psf = factor(
        v.primary_stiffness_factor.as_ref(),
        "variability.primary_stiffness_factor",
        &factor_range,
        one(),
        d,
    );
    let ssf = factor(
        v.secondary_stiffness_factor.as_ref(),
        "variability.secondary_stiffness_factor",
        &factor_range,
        one(),
        d,
    );
    let pdf = factor(
        v.primary_damping_factor.as_ref(),
        "variability.primary_damping_factor",
        &factor_range,
        one(),
        d,
    );
    let sdf = factor(
        v.secondary_damping_factor.as_ref(),
        "variability.secondary_damping_factor",
        &factor_range,
        one(),
        d,
    );
    let mut thermal = ThermalLaw::default();
    if let Some(c) = &v.thermal_coefficient_per_c {
        if c.get_ref().is_finite() {
            thermal.coefficient_per_c = *c.get_ref();
        } else {
            d.at(
                c.span(),
                "variability.thermal_coefficient_per_c",
                "must be finite",
                c.get_ref(),
            );
            ok = false;
        }
    }
    if let Some(t) = &v.thermal_reference_c {
        if t.get_ref().is_finite() {
            thermal.reference_c = *t.get_ref();
        } else {
            d.at(
                t.span(),
                "variability.thermal_reference_c",
                "must be finite",
                t.get_ref(),
            );
            ok = false;
        }
    }
    // Temperatures where the modulus stays usable (E(T) ≥ 10 % of E, the law's own range).
    let (t_lo, t_hi) = usable_temperatures(&thermal);
    let temperature_c = match &v.temperature_c {
        None => Some(None),
        Some(t) => factor(
            Some(t),
            "variability.temperature_c",
            &Range {
                lo: t_lo,
                hi: t_hi,
                lo_open: false,
                rule: "must keep E(T) ≥ 10 % of the bridge's modulus (the thermal law's range), °C",
            },
            Distribution::Fixed(thermal.reference_c),
            d,
        )
        .map(Some),
    };
    let track_profile = match &v.track_profile {
        None => Some(None),
        Some(p) => profile(p, "variability.track_profile", study_dir, d).map(Some),
    };
    let track_evolution = match &v.track_evolution {
        None => Some(None),
        Some(p) => profile(p, "variability.track_evolution", study_dir, d).map(Some),
    };
    let (mut cars, cars_written) = model_cars;
    let mut sensors = Sensors::default();
    if let Some(t) = &v.train {
        if let Some(c) = &t.get_ref().cars {
            if cars_written {
                d.at(
                    c.span(),
                    "variability.train.cars",
                    "give [train] cars or [variability.train] cars, not both",
                    c.get_ref(),
                );
                ok = false;
            } else if *c.get_ref() >= 1 {
                cars = *c.get_ref() as usize;
            } else {
                d.at(
                    c.span(),
                    "variability.train.cars",
                    "must be at least 1",
                    c.get_ref(),
                );
                ok = false;
            }
        }
        if let Some(s) = &t.get_ref().signal {
            sensors = s.get_ref().0;
        }
    }
    let speed_varies = speed_mps.as_ref().is_some_and(|s| !s.is_fixed());
    let domain = match analysis.and_then(|a| a.get_ref().domain.as_ref()) {
        Some(dm) => {
            let chosen = dm.get_ref().0;
            if chosen == Domain::Time && (speed_varies || sensors == Sensors::EveryBogie) {
                d.at(
                    dm.span(),
                    "analysis.domain",
                    "must be \"position\" when the speed varies or with signal = \"every_bogie\" \
                     (signals of different passes or sensors are compared at the same place)",
                    "time",
                );
                ok = false;
            }
            chosen
        }
        None if speed_varies || sensors == Sensors::EveryBogie => Domain::Position,
        None => Domain::Time,
    };
    let factorial = v.factorial.as_ref().is_some_and(|f| *f.get_ref());
    if !ok {
        return None;
    }
    Some(Some(Variability {
        name,
        baseline_passes,
        factorial,
        speed_mps: speed_mps?,
        payload_kg: payload_kg?,
        primary_stiffness_factor: psf?,
        secondary_stiffness_factor: ssf?,
        primary_damping_factor: pdf?,
        secondary_damping_factor: sdf?,
        temperature_c: temperature_c?,
        thermal,
        track_profile: track_profile?,
        track_evolution: track_evolution?,
        cars,
        sensors,
        domain,
    }))
}

/// The temperatures at which the law keeps E(T) ≥ 10 % of E: (lo, hi), °C.
fn usable_temperatures(law: &ThermalLaw) -> (f64, f64) {
    let c = law.coefficient_per_c;
    if c == 0.0 {
        return (f64::NEG_INFINITY, f64::INFINITY);
    }
    // 1 + c·(T − T_ref) ≥ 0.1 ⇔ c·(T − T_ref) ≥ −0.9.
    let edge = law.reference_c - 0.9 / c;
    if c < 0.0 {
        (f64::NEG_INFINITY, edge)
    } else {
        (edge, f64::INFINITY)
    }
}
