//! Phase 2 of reading a study file: [`RawStudy`] → the validated [`Study`] (ripgrep's
//! `LowArgs` → `HiArgs`). Every rule is checked and **every** failure is reported at once as
//! `path:line:col: dotted.field: rule, got value`; every default is filled in with the
//! paper's value (Bowe, Quirke, Cantero & OBrien 2015; DESIGN.md §4–§5).
//!
//! [`load`] is the only function here that touches the file system; it reads the file and
//! calls [`from_toml_str`], so tests never need a file.
//!
//! Order of checks: TOML syntax; the model sections (`[vehicle]`, `[track]`, `[bridge]`,
//! `[simulation]`) by the model-file tables of `study::model_spec`, every unknown field,
//! wrong type and broken rule at once; serde into [`RawStudy`] (its first unknown field or
//! wrong type, with the dotted field found from the error's span); then every rule below.
//! Everything found is reported together, sorted by line.
//!
//! Resolution rules (also in README "Study files"):
//! - grid axes (speeds, damage levels, noise levels) are sorted ascending and must be
//!   distinct; range forms `{ start, end, step }` include `end` (within 1e-9·step) and are
//!   rounded to 12 decimals so that 0.07 is 0.07, not 0.07000000000000001;
//! - `damage.elements` and each of `damage.locations` obey the damage-zone rule of
//!   `study::damage` (the one rule of model files and `--damage-elements` too); with
//!   `damage.length_m` (default: two elements, the paper's 0.545 m) each of
//!   `damage.positions_m` selects the elements that overlap [x − length/2, x + length/2]
//!   (`study::damage::elements_covering`); the interval must lie on the bridge;
//! - the speeds default to the model's `simulation.speed_mps` (120 km/h); a model speed
//!   beside `speeds_kmh` / `speeds_mps` is an error (it would be silently unused);
//! - `null_pairs` must give a finite conformal threshold (`detect::stats::min_null_samples`:
//!   19 at α = 0.05);
//! - `wavelet.method` defaults to `crn`, or to `direct` when `noise.reference = "pointwise"`
//!   (common random numbers need one noise scale per signal);
//! - `outputs.scalograms` defaults to those of 10 % and 20 % that are damage levels of the
//!   grid (the paper's Figures 5 and 6).

use std::ops::Range;
use std::path::Path;

use toml::Spanned;

use super::damage::{elements_covering, zone_elements};
use super::diag::{Diagnostics, Problem, StudyErrors};
use super::fields::Written;
use super::model_spec::read_study_sections;
use super::spec::{
    ListOr, RawBankTemplates, RawDamageGrid, RawDiscretisation, RawNoise, RawOutputs, RawPasses,
    RawRange, RawScaleTable, RawScan, RawStudy, RawWavelet, SpannedElements, SpannedList,
};
use super::types::{BankLevels, DamageLocation, Method, Outputs, PassSweep, ScanBank, Study};
use crate::backend::BackendChoice;
use crate::detect::stats::min_null_samples;
use crate::model::{ModelParams, kmh_to_mps};
use crate::noise::measurement::density_to_rms_mps2;
use crate::noise::{NoiseReference, NoiseWindow};
use crate::wavelet::{CwtError, Discretisation, PYWT_PRECISION, ScaleSpec};

/// The default study seed **(choice)**: any fixed number; the paper's year.
pub const DEFAULT_SEED: u64 = 2015;
/// Monte Carlo realisations per scenario by default **(choice)**: 1000 (issue 4, the
/// `bowe2015` study); POD's 95 % Clopper–Pearson interval is then at most ±3.1 %.
pub const DEFAULT_REALISATIONS: usize = 1000;
/// False-alarm rate α of the detection threshold (DESIGN.md §4): 0.05.
pub const DEFAULT_FALSE_ALARM_RATE: f64 = 0.05;
/// Localisation hit tolerance, m (DESIGN.md §4): 1.
pub const DEFAULT_LOCALISATION_TOLERANCE_M: f64 = 1.0;
/// The scan's template bank by default (issue 12): 30 locations, the linear bank
/// ([`BankLevels::Linear`]); a grid has 10 levels unless told.
pub const DEFAULT_SCAN_LOCATIONS: usize = 30;
pub const DEFAULT_SCAN_LEVELS: usize = 10;
/// The largest bank: 200 locations × 50 levels (each template is a simulated pass).
pub const MAX_SCAN_LOCATIONS: i64 = 200;
pub const MAX_SCAN_LEVELS: i64 = 50;
/// Damaged elements (Bowe et al. 2015, §4: elements 22 and 23, 1-based).
pub const DEFAULT_DAMAGE_ELEMENTS: [usize; 2] = [22, 23];
/// Noise levels (Bowe et al. 2015, §5: 0, 0.5, 1, 2, 3 and 5 %), as fractions.
pub const DEFAULT_NOISE_LEVELS: [f64; 6] = [0.0, 0.005, 0.01, 0.02, 0.03, 0.05];
/// Damage levels (Bowe et al. 2015, §4–5: 0 to 30 % depth loss): 0, 0.01, …, 0.30.
pub const DEFAULT_DAMAGE_RANGE: (f64, f64, f64) = (0.0, 0.30, 0.01);
/// CWT scales (Bowe et al. 2015, §3: integer scales 10 to 50).
pub const DEFAULT_SCALES: (f64, f64, f64) = (10.0, 50.0, 1.0);
/// PyWavelets' integration precision: 2^12 points, the default of `pywt.cwt` since
/// PyWavelets 1.9 (its `precision` keyword; 1.8 and older fixed 10, as MATLAB's classic
/// `cwt` does; docs/WAVELET.md).
pub const DEFAULT_PRECISION: u32 = 12;
/// The noise-free scalograms written by default (Bowe et al. 2015, Figures 5 and 6).
pub const DEFAULT_SCALOGRAM_LEVELS: [f64; 2] = [0.10, 0.20];

/// Most values a range form may expand to (a guard against a mistyped step).
const MAX_RANGE_VALUES: usize = 100_000;

/// The largest study or model file read, bytes **(choice)**: 1 MiB, about 280 times the
/// paper's study written out in full with its comments (`studies/bowe2015.toml`, 3.7 kB). A
/// larger file is not a study, and an endless one (`/dev/zero`) is not read until memory
/// runs out.
pub const MAX_INPUT_FILE_BYTES: u64 = 1 << 20;

/// The text of a study or model file (`what` names it in messages), reading at most
/// [`MAX_INPUT_FILE_BYTES`] + 1 bytes.
///
/// # Errors
/// The rule broken, as a message: the file cannot be read, is larger than the cap, or is
/// not UTF-8.
pub(crate) fn read_input_file(path: &Path, what: &str) -> Result<String, String> {
    use std::io::Read;
    let cannot = |e: std::io::Error| format!("cannot read the {what}: {e}");
    let file = std::fs::File::open(path).map_err(cannot)?;
    let mut bytes = Vec::new();
    file.take(MAX_INPUT_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > MAX_INPUT_FILE_BYTES {
        return Err(format!(
            "the {what} is larger than 1 MiB ({MAX_INPUT_FILE_BYTES} bytes), the most driveby \
             reads (a study or model file is a few kB of TOML): is it the right file?"
        ));
    }
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "cannot read the {what}: not UTF-8 text (byte {})",
            e.utf8_error().valid_up_to()
        )
    })
}

/// Reads and validates the study file at `path`.
///
/// # Errors
/// The file cannot be read or is larger than [`MAX_INPUT_FILE_BYTES`], or any problem
/// [`from_toml_str`] reports.
pub fn load(path: &Path) -> Result<Study, StudyErrors> {
    let src = read_input_file(path, "study file").map_err(|rule| StudyErrors {
        problems: vec![Problem {
            path: path.to_path_buf(),
            line: 0,
            col: 0,
            field: String::new(),
            rule,
            got: String::new(),
        }],
    })?;
    from_toml_str(&src, path)
}

/// Parses and validates a study from its text; `path` is used in messages, as the default
/// name (its stem) and as [`Study::source_path`].
///
/// # Errors
/// A TOML syntax error; every unknown field or wrong type of the model sections; the first
/// unknown field or wrong type elsewhere (toml's own message with the dotted field in
/// front); otherwise every broken rule at once.
pub fn from_toml_str(src: &str, path: &Path) -> Result<Study, StudyErrors> {
    let root = toml::de::DeTable::parse(src).map_err(|e| parse_error(src, path, &e))?;
    // The model sections by the model-file schema's tables: every problem at once. (A
    // study's `[damage]` is its own grid section, not the model file's.)
    let mut model_diag = Diagnostics::new(path, src);
    let (model, written) = read_study_sections(root.get_ref(), &mut model_diag);
    // The study's own keys by serde, which stops at its first unknown field or wrong type.
    let raw: RawStudy = match toml::from_str(src) {
        Ok(raw) => raw,
        Err(e) => {
            let mut problems = model_diag.into_problems();
            problems.extend(parse_error(src, path, &e).problems);
            problems.sort_by_key(|p| (p.line, p.col));
            return Err(StudyErrors { problems });
        }
    };
    Study::validate(raw, src, path, model, &written, model_diag)
}

/// A phase-1 (serde) error as one problem: toml's message, its line and column, and the
/// dotted field it lies in (found from the span in a second, schema-free parse).
fn parse_error(src: &str, path: &Path, err: &toml::de::Error) -> StudyErrors {
    let d = Diagnostics::new(path, src);
    let (line, col, field) = match err.span() {
        Some(span) => {
            let (line, col) = d.line_col(span.start);
            (line, col, field_at(src, span.start))
        }
        None => (0, 0, None),
    };
    let msg = super::diag::toml_message(src, err);
    let mut rule = match field {
        Some(f) => format!("{f}: {msg}"),
        None => msg.clone(),
    };
    if let Some(hint) = did_you_mean(&msg) {
        rule = format!("{rule} (did you mean `{hint}`?)");
    }
    StudyErrors {
        problems: vec![Problem {
            path: path.to_path_buf(),
            line,
            col,
            field: String::new(),
            rule,
            got: String::new(),
        }],
    }
}

/// The study's spelling of an unknown field written the American way or as a near miss
/// (`realizations` → `realisations`): the expected name in serde's list closest to it by edit
/// distance, when within 2 edits or an s/z spelling apart.
fn did_you_mean(msg: &str) -> Option<String> {
    let unknown = msg.strip_prefix("unknown field `")?.split('`').next()?;
    let expected = msg.split_once("expected one of ")?.1;
    let names = expected.split(", ").map(|n| n.trim_matches('`'));
    let british = unknown.replace("iz", "is").replace("yz", "ys");
    names
        .map(|n| (edit_distance(&british, n), n))
        .filter(|&(d, _)| d <= 2)
        .min_by_key(|&(d, _)| d)
        .map(|(_, n)| n.to_string())
}

/// Levenshtein distance (bytes; field names are ASCII).
fn edit_distance(a: &str, b: &str) -> usize {
    let b = b.as_bytes();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.bytes().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// The dotted path (`wavelet.scales.start`, `speeds_kmh[2]`) of the innermost key or value
/// whose span contains byte `offset`, or `None` when the text does not parse.
fn field_at(src: &str, offset: usize) -> Option<String> {
    use toml::de::{DeTable, DeValue};
    /// The innermost name inside `value` (named `name`) that contains `offset`.
    fn inside(value: &DeValue<'_>, offset: usize, name: &str) -> Option<String> {
        match value {
            DeValue::Table(t) => walk(t, offset, name),
            DeValue::Array(a) => a.iter().enumerate().find_map(|(i, item)| {
                let item_name = format!("{name}[{i}]");
                inside(item.get_ref(), offset, &item_name)
                    .or_else(|| item.span().contains(&offset).then_some(item_name))
            }),
            _ => None,
        }
    }
    fn walk(table: &DeTable<'_>, offset: usize, prefix: &str) -> Option<String> {
        table.iter().find_map(|(key, value)| {
            let name = if prefix.is_empty() {
                key.get_ref().to_string()
            } else {
                format!("{prefix}.{}", key.get_ref())
            };
            inside(value.get_ref(), offset, &name).or_else(|| {
                (key.span().contains(&offset) || value.span().contains(&offset)).then_some(name)
            })
        })
    }
    let doc = DeTable::parse(src).ok()?;
    walk(doc.get_ref(), offset, "")
}

/// `[a, b, c]` for a message.
fn fmt_list(values: &[f64]) -> String {
    let parts: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
    format!("[{}]", parts.join(", "))
}

fn same(x: f64) -> f64 {
    x
}

fn pct_to_fraction(p: f64) -> f64 {
    tidy(p / 100.0)
}

/// Rounds a range-generated value to 12 decimals (see the module docs).
/// A relative noise level at or above this (50 % of the reference) is warned about: it reads
/// like per cent written as a fraction **(choice)**.
const PERCENT_LIKE_NOISE: f64 = 0.5;

/// `v` for a message: [`tidy`] below 10⁶, else `1e306`.
fn short(v: f64) -> String {
    if v.abs() < 1e6 {
        tidy(v).to_string()
    } else {
        format!("{v:e}")
    }
}

fn tidy(v: f64) -> f64 {
    (v * 1e12).round() / 1e12
}

struct Checker<'a> {
    d: Diagnostics<'a>,
    /// Findings that do not stop the study (`file:line:col: warning: field: …`).
    warnings: Vec<String>,
}

impl<'a> Checker<'a> {
    /// Records a warning at `s`: what the study does with what was written, and how to say
    /// it otherwise.
    fn warn<T>(&mut self, s: &Spanned<T>, field: &str, message: &str) {
        let (line, col) = self.d.line_col(s.span().start);
        self.warnings.push(format!(
            "{}:{line}:{col}: warning: {field}: {message}",
            self.d.path().display()
        ));
    }

    fn at<T>(&mut self, s: &Spanned<T>, field: &str, rule: &str, got: impl std::fmt::Display) {
        self.d.at(s.span(), field, rule, got);
    }

    fn written<T>(&self, s: &Spanned<T>) -> String {
        self.d.written(s.span())
    }

    /// A count ≥ `min`; `default` when absent.
    fn count(
        &mut self,
        v: &Option<Spanned<i64>>,
        field: &str,
        min: i64,
        default: usize,
    ) -> Option<usize> {
        match v {
            None => Some(default),
            Some(s) if *s.get_ref() >= min => Some(*s.get_ref() as usize),
            Some(s) => {
                self.at(s, field, &format!("must be at least {min}"), s.get_ref());
                None
            }
        }
    }

    /// A number that passes `ok`; `default` when absent.
    fn number(
        &mut self,
        v: &Option<Spanned<f64>>,
        field: &str,
        ok: impl Fn(f64) -> bool,
        rule: &str,
        default: f64,
    ) -> Option<f64> {
        match v {
            None => Some(default),
            Some(s) if s.get_ref().is_finite() && ok(*s.get_ref()) => Some(*s.get_ref()),
            Some(s) => {
                self.at(s, field, rule, s.get_ref());
                None
            }
        }
    }

    /// The values of a list-or-range grid axis, each converted by `unit`, each checked
    /// by `ok` (against the value as written), not empty, distinct, sorted ascending.
    fn axis(
        &mut self,
        v: &Spanned<ListOr<RawRange>>,
        field: &str,
        unit: &dyn Fn(f64) -> f64,
        ok: &dyn Fn(f64) -> bool,
        rule: &str,
    ) -> Option<Vec<f64>> {
        let values: Vec<(f64, Range<usize>)> = match v.get_ref() {
            ListOr::List(items) => items.iter().map(|s| (*s.get_ref(), s.span())).collect(),
            ListOr::Table(r) => self.range(r, field, ok, rule)?,
        };
        self.axis_values(values, v.span(), field, unit, ok, rule)
    }

    fn axis_values(
        &mut self,
        values: Vec<(f64, Range<usize>)>,
        whole: Range<usize>,
        field: &str,
        unit: &dyn Fn(f64) -> f64,
        ok: &dyn Fn(f64) -> bool,
        rule: &str,
    ) -> Option<Vec<f64>> {
        if values.is_empty() {
            self.d.at(
                whole,
                field,
                "must not be empty (the grid needs a value)",
                "[]",
            );
            return None;
        }
        let mut good = true;
        for (x, span) in &values {
            if !(x.is_finite() && ok(*x)) {
                self.d.at(span.clone(), field, rule, x);
                good = false;
            }
        }
        if !good {
            return None;
        }
        let mut sorted: Vec<(f64, Range<usize>)> = values;
        sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
        for w in sorted.windows(2) {
            if (w[1].0 - w[0].0).abs() <= 1e-12 * w[1].0.abs().max(1.0) {
                self.d
                    .at(w[1].1.clone(), field, "values must be distinct", w[1].0);
                return None;
            }
        }
        Some(sorted.into_iter().map(|(x, _)| unit(x)).collect())
    }

    /// `{ start, end, step }` expanded (values as written, end included within 1e-9·step),
    /// each carrying the span of `start`. `start` and `end` are checked by `ok`, so every
    /// value between them passes an interval rule too.
    fn range(
        &mut self,
        r: &RawRange,
        field: &str,
        ok: &dyn Fn(f64) -> bool,
        rule: &str,
    ) -> Option<Vec<(f64, Range<usize>)>> {
        let (start, end, step) = (*r.start.get_ref(), *r.end.get_ref(), *r.step.get_ref());
        let mut good = true;
        if !(start.is_finite() && ok(start)) {
            self.at(&r.start, &format!("{field}.start"), rule, start);
            good = false;
        }
        if !(end.is_finite() && ok(end)) {
            self.at(&r.end, &format!("{field}.end"), rule, end);
            good = false;
        }
        if !(step.is_finite() && step > 0.0) {
            self.at(&r.step, &format!("{field}.step"), "must be positive", step);
            good = false;
        }
        if good && end < start {
            self.at(
                &r.end,
                &format!("{field}.end"),
                &format!("must not be below start ({start})"),
                end,
            );
            good = false;
        }
        if !good {
            return None;
        }
        let n = ((end - start) / step + 1e-9).floor() as usize + 1;
        if n > MAX_RANGE_VALUES {
            self.at(
                &r.step,
                &format!("{field}.step"),
                &format!("gives {n} values (at most {MAX_RANGE_VALUES})"),
                step,
            );
            return None;
        }
        Some(
            (0..n)
                .map(|i| (tidy(start + i as f64 * step), r.start.span()))
                .collect(),
        )
    }
}

impl Study {
    /// Checks every rule of a parsed study and resolves every default (see the module
    /// docs). `src` and `path` are the text it was parsed from and its origin (for messages,
    /// the default name and the manifest).
    ///
    /// # Errors
    /// Every problem found, each located at its field.
    /// `model` and `written` are the study's model sections as read by
    /// `model_spec::read_study_sections`, with their problems in `model_problems`.
    pub(crate) fn validate(
        raw: RawStudy,
        src: &str,
        path: &Path,
        model: ModelParams,
        written: &Written,
        model_problems: Diagnostics<'_>,
    ) -> Result<Study, StudyErrors> {
        let mut c = Checker {
            d: Diagnostics::new(path, src),
            warnings: Vec::new(),
        };
        // The model first: element ranges, positions and scales depend on it.
        speeds_beside_model_speed(&raw, written, &mut c);

        let name = match &raw.name {
            Some(s) if valid_name(s.get_ref()) => Some(s.get_ref().clone()),
            Some(s) => {
                c.at(
                    s,
                    "name",
                    "must be non-empty and free of path separators and control characters \
                     (it names the results folder)",
                    format!("{:?}", s.get_ref()),
                );
                None
            }
            None => Some(
                path.file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .filter(|s| valid_name(s))
                    .unwrap_or_else(|| "study".to_string()),
            ),
        };
        let seed = raw.seed.as_ref().map_or(DEFAULT_SEED, |s| *s.get_ref());
        let realisations = c.count(&raw.realisations, "realisations", 1, DEFAULT_REALISATIONS);
        let null_pairs = c.count(
            &raw.null_pairs,
            "null_pairs",
            1,
            realisations.unwrap_or(DEFAULT_REALISATIONS),
        );
        let false_alarm_rate = c.number(
            &raw.false_alarm_rate,
            "false_alarm_rate",
            |a| a > 0.0 && a < 1.0,
            "must be in (0, 1)",
            DEFAULT_FALSE_ALARM_RATE,
        );
        if let (Some(n), Some(alpha)) = (null_pairs, false_alarm_rate) {
            // With fewer null DIs than this the conformal (1 − α) threshold is +∞ and nothing
            // is ever detected (detect::stats: k = ⌈(1 − α)(n + 1)⌉ > n).
            let needed = min_null_samples(alpha);
            if n < needed {
                // Located at what was written: null_pairs, else the rate, else realisations
                // (the defaults, 1000 pairs at α = 0.05, pass).
                let (field, span) = match (&raw.null_pairs, &raw.false_alarm_rate) {
                    (Some(s), _) => ("null_pairs", s.span()),
                    (None, Some(s)) => ("false_alarm_rate", s.span()),
                    (None, None) => (
                        "realisations",
                        raw.realisations.as_ref().map_or(0..0, |s| s.span()),
                    ),
                };
                c.d.at(
                    span,
                    field,
                    &format!(
                        "needs null_pairs ≥ {needed} for a finite (1 − α) threshold at \
                         false_alarm_rate = {alpha} (hint: raise null_pairs)"
                    ),
                    format!("null_pairs = {n}"),
                );
            }
        }
        let baseline_passes = c.count(&raw.baseline_passes, "baseline_passes", 1, 1);
        let localisation_tolerance_m = c.number(
            &raw.localisation_tolerance_m,
            "localisation_tolerance_m",
            |t| t > 0.0,
            "must be positive",
            DEFAULT_LOCALISATION_TOLERANCE_M,
        );

        let speeds_mps = speeds(&raw, &model, &mut c);
        let mut model = model;
        let study_dir = path.parent().unwrap_or(Path::new("."));
        let variability =
            if raw.variability.is_some() {
                // One nominal speed: its spread is variability.speed_kmh.
                if let Some(v) = raw.variability.as_ref()
                    && v.get_ref().speed_kmh.is_some()
                    && let Some(sp) = raw.speeds_kmh.as_ref().or(raw.speeds_mps.as_ref())
                {
                    c.at(
                    sp,
                    if raw.speeds_kmh.is_some() { "speeds_kmh" } else { "speeds_mps" },
                    "a variability study has one nominal speed, given by variability.speed_kmh; \
                     remove the grid's speeds",
                    c.written(sp),
                );
                }
                // (Reported once: the rule above already names the grid's speeds.)
                let speed_in_both = raw
                    .variability
                    .as_ref()
                    .is_some_and(|v| v.get_ref().speed_kmh.is_some());
                if let Some(sp) = &speeds_mps
                    && sp.len() > 1
                    && !speed_in_both
                {
                    let span = raw
                        .speeds_kmh
                        .as_ref()
                        .or(raw.speeds_mps.as_ref())
                        .map_or(0..0, |s| s.span());
                    c.d.at(
                        span,
                        "speeds_kmh",
                        "a variability study has one nominal speed (its spread is \
                     variability.speed_kmh)",
                        format!("{} speeds", sp.len()),
                    );
                }
                let nominal = speeds_mps
                    .as_ref()
                    .and_then(|s| s.first().copied())
                    .unwrap_or(model.simulation.speed_mps);
                let cars = (model.train.cars, written.span("train", "cars").is_some());
                let v = super::variability::validate(
                    raw.variability.as_ref(),
                    raw.analysis.as_ref(),
                    nominal,
                    cars,
                    study_dir,
                    &mut c.d,
                );
                if let Some(Some(v)) = &v {
                    model.train.cars = v.cars;
                }
                v
            } else {
                super::variability::validate(
                    None,
                    raw.analysis.as_ref(),
                    0.0,
                    (1, false),
                    study_dir,
                    &mut c.d,
                )
            };
        // Track margins long enough for the fastest pass and the whole train, unless the
        // study fixes them (README "Study files").
        let fastest = match (&variability, &speeds_mps) {
            (Some(Some(v)), _) => Some(v.speed_mps.support().1),
            (_, Some(sp)) => sp.iter().copied().reduce(f64::max),
            _ => None,
        };
        if let Some(v_max) = fastest {
            let (before, after) = model.required_margins_m(v_max);
            for (field, need, margin) in [
                ("margin_before_m", before, &mut model.track.margin_before_m),
                ("margin_after_m", after, &mut model.track.margin_after_m),
            ] {
                match written.span("track", field) {
                    None => *margin = margin.max(need.ceil()),
                    Some(span) if *margin < need => {
                        let got = c.d.written(span.clone());
                        c.d.at(
                            span,
                            &format!("track.{field}"),
                            &format!(
                                "is too short for the fastest pass ({:.1} km/h) and the train: \
                                 need at least {need:.3} m (or leave it out: it is then sized \
                                 automatically)",
                                crate::model::mps_to_kmh(v_max)
                            ),
                            got,
                        );
                    }
                    Some(_) => {}
                }
            }
        }
        let (damage_levels, damage_locations) = damage(raw.damage.as_ref(), &model, &mut c);
        let (noise_levels, noise_reference, noise_window) =
            noise(raw.noise.as_ref(), &model, &mut c);
        let dead_load_sag = raw
            .damage
            .as_ref()
            .and_then(|d| d.get_ref().dead_load_sag.as_ref())
            .is_some_and(|b| *b.get_ref());
        let wavelet = wavelet(raw.wavelet.as_ref(), &model, noise_reference, &mut c);
        let outputs = outputs(
            raw.outputs.as_ref(),
            damage_levels.as_deref(),
            noise_levels.as_deref(),
            &mut c,
        );
        let scan = scan(
            raw.scan.as_ref(),
            &model,
            damage_levels.as_deref(),
            damage_locations.as_deref(),
            &mut c,
        );
        let passes = passes(raw.passes.as_ref(), raw.variability.is_some(), &mut c);

        let study = (|| {
            let (scale_spec, scales, discretisation, backend, method) = wavelet?;
            Some(Study {
                name: name?,
                source_path: path.to_path_buf(),
                source_text: src.to_string(),
                model,
                speeds_mps: speeds_mps?,
                damage_levels: damage_levels?,
                damage_locations: damage_locations?,
                noise_levels: noise_levels?,
                noise_reference: noise_reference?,
                noise_window: noise_window?,
                dead_load_sag,
                realisations: realisations?,
                null_pairs: null_pairs?,
                false_alarm_rate: false_alarm_rate?,
                baseline_passes: baseline_passes?,
                localisation_tolerance_m: localisation_tolerance_m?,
                scale_spec,
                scales,
                discretisation,
                backend,
                method,
                seed,
                outputs: outputs?,
                scan: scan?,
                passes: passes?,
                variability: variability?,
                warnings: std::mem::take(&mut c.warnings),
            })
        })();
        // Refused before any work when it would run for hours or exhaust memory.
        if let Some(s) = &study {
            super::limits::check(s, &raw, written, &mut c.d);
        }
        // Report in the order of the file (problems without a location first).
        let mut problems = model_problems.into_problems();
        problems.extend(c.d.into_problems());
        problems.sort_by_key(|p| (p.line, p.col));
        match (study, problems.is_empty()) {
            (Some(s), true) => Ok(s),
            (_, false) => Err(StudyErrors { problems }),
            // Every `None` above records its problem; this is a bug in this module.
            (None, true) => Err(StudyErrors {
                problems: vec![Problem {
                    path: path.to_path_buf(),
                    line: 0,
                    col: 0,
                    field: String::new(),
                    rule: "internal error: a field was rejected without a message".into(),
                    got: String::new(),
                }],
            }),
        }
    }
}

/// The names of the alternative keys that were written, in the order given.
fn given_keys<'k>(keys: &[(&'k str, bool)]) -> Vec<&'k str> {
    keys.iter().filter(|(_, on)| *on).map(|(k, _)| *k).collect()
}

fn valid_name(s: &str) -> bool {
    !s.trim().is_empty()
        && s != "."
        && s != ".."
        && !s
            .chars()
            .any(|ch| ch == '/' || ch == '\\' || ch.is_control())
}

/// A study's speeds are its grid axis; a model speed beside them would be silently unused.
fn speeds_beside_model_speed(raw: &RawStudy, written: &Written, c: &mut Checker<'_>) {
    if raw.speeds_kmh.is_none() && raw.speeds_mps.is_none() {
        return;
    }
    for field in ["speed_kmh", "speed_mps"] {
        if let Some(span) = written.span("simulation", field) {
            let got = c.d.written(span.clone());
            c.d.at(
                span,
                &format!("simulation.{field}"),
                "the study's speeds_kmh / speeds_mps set the speeds; give one or the other",
                got,
            );
        }
    }
}

fn speeds(raw: &RawStudy, model: &ModelParams, c: &mut Checker<'_>) -> Option<Vec<f64>> {
    let positive = |v: f64| v > 0.0;
    match (&raw.speeds_kmh, &raw.speeds_mps) {
        (Some(_), Some(mps)) => {
            c.at(
                mps,
                "speeds_mps",
                "give speeds_kmh or speeds_mps, not both",
                c.written(mps),
            );
            None
        }
        (Some(kmh), None) => c.axis(
            kmh,
            "speeds_kmh",
            &kmh_to_mps,
            &positive,
            "must be positive",
        ),
        (None, Some(mps)) => c.axis(mps, "speeds_mps", &same, &positive, "must be positive"),
        (None, None) => Some(vec![model.simulation.speed_mps]),
    }
}

type DamageAxes = (Option<Vec<f64>>, Option<Vec<DamageLocation>>);

fn damage(
    raw: Option<&Spanned<RawDamageGrid>>,
    model: &ModelParams,
    c: &mut Checker<'_>,
) -> DamageAxes {
    let default = RawDamageGrid::default();
    let g = raw.map_or(&default, |s| s.get_ref());
    let in_unit = |a: f64| (0.0..1.0).contains(&a);
    let levels_rule = "must be in [0, 1) (a fraction of the section depth: 0.1 = 10 %)";
    let levels = match &g.levels {
        Some(v) => c.axis(v, "damage.levels", &same, &in_unit, levels_rule),
        None => {
            let (a, b, s) = DEFAULT_DAMAGE_RANGE;
            let n = ((b - a) / s + 1e-9).floor() as usize + 1;
            Some((0..n).map(|i| tidy(a + i as f64 * s)).collect())
        }
    };

    let n_el = model.bridge.elements;
    let given = given_keys(&[
        ("elements", g.elements.is_some()),
        ("locations", g.locations.is_some()),
        ("positions_m", g.positions_m.is_some()),
    ]);
    let locations = if given.len() > 1 {
        let span = raw.map_or(0..0, |s| s.span());
        c.d.at(
            span,
            "damage",
            "give one of elements, locations or positions_m",
            given.join(" and "),
        );
        None
    } else if let Some(els) = &g.elements {
        location(els, "damage.elements", n_el, c).map(|l| vec![l])
    } else if let Some(locs) = &g.locations {
        if locs.get_ref().is_empty() {
            c.at(
                locs,
                "damage.locations",
                "must not be empty (the grid needs a location)",
                "[]",
            );
            None
        } else {
            let all: Vec<Option<DamageLocation>> = locs
                .get_ref()
                .iter()
                .enumerate()
                .map(|(i, l)| location(l, &format!("damage.locations[{i}]"), n_el, c))
                .collect();
            let all: Option<Vec<DamageLocation>> = all.into_iter().collect();
            all.and_then(|all| {
                let spans: Vec<_> = locs.get_ref().iter().map(|l| l.span()).collect();
                distinct_locations(all, &spans, c, |i, earlier| {
                    (
                        format!("damage.locations[{i}]"),
                        format!("must differ from damage.locations[{earlier}] (the same elements)"),
                    )
                })
            })
        }
    } else if let Some(pos) = &g.positions_m {
        positions(pos, g.length_m.as_ref(), model, c)
    } else {
        let default = DEFAULT_DAMAGE_ELEMENTS.map(|e| e as i64);
        match zone_elements(&default, n_el) {
            Ok(elements) => Some(vec![DamageLocation { elements }]),
            Err(problems) => {
                for p in problems {
                    c.d.whole(
                        "damage.elements",
                        &format!(
                            "{}; the default is the paper's {DEFAULT_DAMAGE_ELEMENTS:?} (hint: \
                             set damage.elements for this bridge)",
                            p.rule()
                        ),
                        p.got(),
                    );
                }
                None
            }
        }
    };
    if let (Some(len), None) = (&g.length_m, &g.positions_m) {
        c.at(
            len,
            "damage.length_m",
            "only applies with damage.positions_m",
            len.get_ref(),
        );
    }
    (levels, locations)
}

/// One location: the damage-zone rule of `study::damage` (1-based elements in
/// 1..=`n_el`, not empty, none repeated; sorted).
fn location(
    els: &SpannedElements,
    field: &str,
    n_el: usize,
    c: &mut Checker<'_>,
) -> Option<DamageLocation> {
    let values: Vec<i64> = els.get_ref().iter().map(|e| *e.get_ref()).collect();
    match zone_elements(&values, n_el) {
        // One zone of consecutive elements: localisation scores the estimate against its
        // centre, which for separate zones would lie where there is no damage.
        Ok(elements) if elements.windows(2).any(|w| w[1] != w[0] + 1) => {
            let zones: Vec<String> = elements
                .chunk_by(|a, b| b == &(a + 1))
                .map(|z| match z {
                    [one] => one.to_string(),
                    [first, .., last] => format!("{first}-{last}"),
                    [] => String::new(),
                })
                .collect();
            let lists: Vec<String> = elements
                .chunk_by(|a, b| b == &(a + 1))
                .map(|z| format!("{z:?}"))
                .collect();
            c.at(
                els,
                field,
                &format!(
                    "a location is one zone of consecutive elements (localisation is scored \
                     against its centre); these are {} zones, {}: give each as its own \
                     location, damage.locations = [{}] (damage in several zones at once is \
                     not supported)",
                    zones.len(),
                    zones.join(" and "),
                    lists.join(", ")
                ),
                c.written(els),
            );
            None
        }
        Ok(elements) => Some(DamageLocation { elements }),
        Err(problems) => {
            for p in problems {
                let span = p.index().map_or(els.span(), |i| els.get_ref()[i].span());
                c.d.at(span, field, &p.rule(), p.got());
            }
            None
        }
    }
}

/// `positions_m` + `length_m` → the elements overlapping [x − len/2, x + len/2] (module
/// docs).
fn positions(
    pos: &SpannedList,
    length: Option<&Spanned<f64>>,
    model: &ModelParams,
    c: &mut Checker<'_>,
) -> Option<Vec<DamageLocation>> {
    let le = model.element_length_m();
    let span = model.span_m();
    // Default: two elements, the paper's damaged zone (elements 22–23 = 0.545 m).
    let len = match length {
        None => 2.0 * le,
        Some(l) if l.get_ref().is_finite() && *l.get_ref() > 0.0 => *l.get_ref(),
        Some(l) => {
            c.at(l, "damage.length_m", "must be positive", l.get_ref());
            return None;
        }
    };
    if pos.get_ref().is_empty() {
        c.at(
            pos,
            "damage.positions_m",
            "must not be empty (the grid needs a location)",
            "[]",
        );
        return None;
    }
    let mut out = Vec::new();
    let mut good = true;
    for p in pos.get_ref() {
        let x = *p.get_ref();
        match elements_covering(x, len, model) {
            Some(elements) => {
                // Whole elements: a zone that does not fall on element edges grows.
                let covered = elements.len() as f64 * le;
                if covered > len * (1.0 + 1e-9) + 1e-12 {
                    c.warn(
                        p,
                        "damage.positions_m",
                        &format!(
                            "{x} m ± {h} m selects elements {} ({n} × {le} m = {covered} m), \
                             more than damage.length_m = {len} m: the zone is rounded out to \
                             whole elements (give a length of whole elements centred on \
                             element edges, or damage.locations, to choose them)",
                            elements
                                .iter()
                                .map(|e| e.to_string())
                                .collect::<Vec<_>>()
                                .join(", "),
                            h = tidy(len / 2.0),
                            n = elements.len(),
                            le = tidy(le),
                            covered = tidy(covered),
                            len = tidy(len),
                        ),
                    );
                }
                out.push(DamageLocation { elements });
            }
            None => {
                c.at(
                    p,
                    "damage.positions_m",
                    &format!(
                        "the damaged interval [x − {h}, x + {h}] m must lie on the bridge \
                         [0, {span}] m",
                        h = tidy(len / 2.0),
                        span = tidy(span),
                    ),
                    x,
                );
                good = false;
            }
        }
    }
    if !good {
        return None;
    }
    let spans: Vec<_> = pos.get_ref().iter().map(|p| p.span()).collect();
    let xs: Vec<f64> = pos.get_ref().iter().map(|p| *p.get_ref()).collect();
    distinct_locations(out, &spans, c, |_, earlier| {
        (
            "damage.positions_m".to_string(),
            format!(
                "selects the same elements as damage.positions_m[{earlier}] = {} m (each \
                 location once)",
                xs[earlier]
            ),
        )
    })
}

/// `locations` when no two have the same elements (they would be the same scenarios twice);
/// otherwise each repeat is reported at its span, with the field and rule that `name`
/// gives for (its index, the index of the earlier one).
fn distinct_locations(
    locations: Vec<DamageLocation>,
    spans: &[Range<usize>],
    c: &mut Checker<'_>,
    name: impl Fn(usize, usize) -> (String, String),
) -> Option<Vec<DamageLocation>> {
    let mut good = true;
    for (i, l) in locations.iter().enumerate() {
        if let Some(earlier) = locations[..i].iter().position(|e| e.elements == l.elements) {
            let (field, rule) = name(i, earlier);
            let got = c.d.written(spans[i].clone());
            c.d.at(spans[i].clone(), &field, &rule, got);
            good = false;
        }
    }
    good.then_some(locations)
}

type NoiseAxes = (
    Option<Vec<f64>>,
    Option<NoiseReference>,
    Option<NoiseWindow>,
);

/// One way of writing the noise levels: its key, its value in `[noise]`, the conversion of
/// a written value to the level ε, and the rule (on the value as written).
struct LevelSpelling<'r> {
    key: &'static str,
    value: Option<&'r Spanned<ListOr<RawRange>>>,
    to_level: &'r dyn Fn(f64) -> f64,
    rule: &'static str,
}

fn noise(raw: Option<&Spanned<RawNoise>>, model: &ModelParams, c: &mut Checker<'_>) -> NoiseAxes {
    let default = RawNoise::default();
    let n = raw.map_or(&default, |s| s.get_ref());
    let non_negative = |e: f64| e >= 0.0;
    // An accelerometer's noise density at this study's sampling rate 1/dt, as m/s² rms.
    let sampling_hz = 1.0 / model.simulation.dt_s;
    let density = |d: f64| density_to_rms_mps2(d, sampling_hz);
    // The spellings of the levels; at most one may be written. (Another unit is one row
    // here and its key in `spec::RawNoise`.)
    let spellings = [
        LevelSpelling {
            key: "noise.levels",
            value: n.levels.as_ref(),
            to_level: &same,
            rule: "must be non-negative (a fraction of the reference: 0.01 = 1 %; with \
                   reference = \"absolute\", m/s² rms)",
        },
        LevelSpelling {
            key: "noise.levels_pct",
            value: n.levels_pct.as_ref(),
            to_level: &pct_to_fraction,
            rule: "must be non-negative (per cent: 1 = 1 %)",
        },
        LevelSpelling {
            key: "noise.levels_ug_per_sqrt_hz",
            value: n.levels_ug_per_sqrt_hz.as_ref(),
            to_level: &density,
            rule: "must be non-negative (an accelerometer noise density, µg/√Hz)",
        },
    ];
    let written: Vec<&LevelSpelling> = spellings.iter().filter(|s| s.value.is_some()).collect();
    let levels = match written.as_slice() {
        [] => Some(DEFAULT_NOISE_LEVELS.to_vec()),
        [one] => c.axis(
            one.value.expect("written"),
            one.key,
            one.to_level,
            &non_negative,
            one.rule,
        ),
        [first, rest @ ..] => {
            for other in rest {
                let v = other.value.expect("written");
                c.at(
                    v,
                    other.key,
                    &format!("give {} or {}, not both", first.key, other.key),
                    c.written(v),
                );
            }
            None
        }
    };
    // A density is a physical noise: it implies (and needs) the absolute reference.
    let by_density = n.levels_ug_per_sqrt_hz.is_some();
    // Fractions that read like per cent (`levels = [0, 1, 2]`: 100 % and 200 % noise).
    let relative = n
        .reference
        .as_ref()
        .is_none_or(|r| r.get_ref().0 != NoiseReference::Absolute);
    if relative
        && let (Some(v), Some(l)) = (&n.levels, &levels)
        && let Some(&big) = l.iter().find(|&&e| e >= PERCENT_LIKE_NOISE)
    {
        c.warn(
            v,
            "noise.levels",
            &format!(
                "{} is {} % of the reference; levels are fractions (0.01 = 1 %): for per \
                 cent write noise.levels_pct = {}",
                short(big),
                short(100.0 * big),
                c.written(v)
            ),
        );
    }
    let reference = match &n.reference {
        Some(r) => {
            let given = r.get_ref().0;
            if by_density && given != NoiseReference::Absolute {
                c.at(
                    r,
                    "noise.reference",
                    "must be \"absolute\" with noise.levels_ug_per_sqrt_hz (a sensor's noise \
                     density is not relative to the signal)",
                    given.name(),
                );
            }
            if given == NoiseReference::Absolute
                && let Some(p) = &n.levels_pct
            {
                c.at(
                    p,
                    "noise.levels_pct",
                    "has no meaning with reference = \"absolute\" (give noise.levels in m/s² \
                     rms or noise.levels_ug_per_sqrt_hz)",
                    c.written(p),
                );
            }
            Some(given)
        }
        None if by_density => Some(NoiseReference::Absolute),
        None => Some(NoiseReference::default()),
    };
    let window = match (&n.reference_window, reference) {
        (Some(w), Some(r)) if !r.uses_window() => {
            c.at(
                w,
                "noise.reference_window",
                &format!(
                    "only applies to the relative references std, rms and peak, not \"{}\"",
                    r.name()
                ),
                w.get_ref().0.name(),
            );
            None
        }
        (w, _) => Some(
            w.as_ref()
                .map_or_else(NoiseWindow::default, |w| w.get_ref().0),
        ),
    };
    (levels, reference, window)
}

type WaveletSettings = (ScaleSpec, Vec<f64>, Discretisation, BackendChoice, Method);

fn wavelet(
    raw: Option<&Spanned<RawWavelet>>,
    model: &ModelParams,
    reference: Option<NoiseReference>,
    c: &mut Checker<'_>,
) -> Option<WaveletSettings> {
    let default = RawWavelet::default();
    let w = raw.map_or(&default, |s| s.get_ref());
    let dt = model.simulation.dt_s;

    let scales = match &w.scales {
        None => {
            let (start, end, step) = DEFAULT_SCALES;
            let spec = ScaleSpec::Range { start, end, step };
            spec.resolve(dt).ok().map(|s| (spec, s))
        }
        Some(v) => scale_spec(v, c).and_then(|spec| match spec.resolve(dt) {
            Ok(s) => Some((spec, s)),
            Err(e) => {
                let rule = match e {
                    CwtError::InvalidScaleSpec(m) => m,
                    other => other.to_string(),
                };
                let rule = format!("{rule} (at the model's dt = {dt} s)");
                c.at(v, "wavelet.scales", &rule, c.written(v));
                None
            }
        }),
    };

    let precision = match &w.precision {
        None => Some(DEFAULT_PRECISION),
        Some(p) if u32::try_from(*p.get_ref()).is_ok_and(|v| PYWT_PRECISION.contains(&v)) => {
            Some(*p.get_ref() as u32)
        }
        Some(p) => {
            c.at(
                p,
                "wavelet.precision",
                &format!(
                    "must be in {}..={} (2^precision points of the integrated wavelet)",
                    PYWT_PRECISION.start(),
                    PYWT_PRECISION.end()
                ),
                p.get_ref(),
            );
            None
        }
    };
    let discretisation = match w.discretisation.as_ref().map(|d| *d.get_ref()) {
        None | Some(RawDiscretisation::Sampled) => Some(Discretisation::Sampled),
        Some(RawDiscretisation::Pywt) => {
            precision.map(|precision| Discretisation::Pywt { precision })
        }
    };
    let backend = w
        .backend
        .as_ref()
        .map_or_else(BackendChoice::default, |b| b.get_ref().0);
    // Common random numbers need one noise amplitude per signal.
    let pointwise = reference.is_some_and(|r| !r.is_per_signal());
    let method = match &w.method {
        None if pointwise => Some(Method::Direct),
        None => Some(Method::CommonRandomNumbers),
        Some(m) => match m.get_ref().0 {
            Method::Direct => Some(Method::Direct),
            Method::CommonRandomNumbers if pointwise => {
                c.at(
                    m,
                    "wavelet.method",
                    "common random numbers need one noise scale per signal, so \
                     noise.reference = \"pointwise\" needs method = \"direct\"",
                    "\"crn\"",
                );
                None
            }
            Method::CommonRandomNumbers => Some(Method::CommonRandomNumbers),
        },
    };
    let (spec, scales) = scales?;
    Some((spec, scales, discretisation?, backend, method?))
}

/// Which form of `wavelet.scales` was written, with per-key checks.
fn scale_spec(v: &Spanned<ListOr<RawScaleTable>>, c: &mut Checker<'_>) -> Option<ScaleSpec> {
    let field = "wavelet.scales";
    let t = match v.get_ref() {
        ListOr::List(items) => {
            if items.is_empty() {
                c.at(v, field, "must not be empty", "[]");
                return None;
            }
            let mut good = true;
            for s in items {
                if !(s.get_ref().is_finite() && *s.get_ref() > 0.0) {
                    c.at(s, field, "scales must be positive (samples)", s.get_ref());
                    good = false;
                }
            }
            return good.then(|| ScaleSpec::List(items.iter().map(|s| *s.get_ref()).collect()));
        }
        ListOr::Table(t) => t,
    };
    let keys = given_keys(&[
        ("start", t.start.is_some()),
        ("end", t.end.is_some()),
        ("step", t.step.is_some()),
        ("log_start", t.log_start.is_some()),
        ("log_end", t.log_end.is_some()),
        ("count", t.count.is_some()),
        ("band_hz", t.band_hz.is_some()),
    ]);
    let forms = "give { start, end[, step = 1] }, { log_start, log_end, count } or \
                 { band_hz = [lo, hi], count }";
    let positive = |c: &mut Checker<'_>, s: &Spanned<f64>, name: &str| -> Option<f64> {
        let x = *s.get_ref();
        if x.is_finite() && x > 0.0 {
            Some(x)
        } else {
            c.at(s, &format!("{field}.{name}"), "must be positive", x);
            None
        }
    };
    let count = |c: &mut Checker<'_>, s: &Spanned<i64>| -> Option<usize> {
        if *s.get_ref() > MAX_RANGE_VALUES as i64 {
            // Refused before the scales are built (1e9 of them took 25 s and 7.8 GB).
            c.at(
                s,
                &format!("{field}.count"),
                &format!("at most {MAX_RANGE_VALUES} scales"),
                s.get_ref(),
            );
            None
        } else if *s.get_ref() >= 1 {
            Some(*s.get_ref() as usize)
        } else {
            c.at(
                s,
                &format!("{field}.count"),
                "must be at least 1",
                s.get_ref(),
            );
            None
        }
    };
    let bad_form = |c: &mut Checker<'_>| {
        c.at(v, field, forms, format!("keys {}", keys.join(", ")));
        None
    };
    match keys.as_slice() {
        ["start", "end"] | ["start", "end", "step"] => {
            let start = positive(c, t.start.as_ref()?, "start");
            let end = positive(c, t.end.as_ref()?, "end");
            let step = match &t.step {
                Some(s) => positive(c, s, "step"),
                None => Some(1.0),
            };
            let (start, end, step) = (start?, end?, step?);
            let n = (end - start) / step + 1.0;
            if n > MAX_RANGE_VALUES as f64 {
                let s = t.step.as_ref().or(t.end.as_ref())?;
                c.at(
                    s,
                    &format!("{field}.step"),
                    &format!("gives {n:.0} scales (at most {MAX_RANGE_VALUES})"),
                    c.written(s),
                );
                return None;
            }
            Some(ScaleSpec::Range { start, end, step })
        }
        ["log_start", "log_end", "count"] => {
            let start = positive(c, t.log_start.as_ref()?, "log_start");
            let end = positive(c, t.log_end.as_ref()?, "log_end");
            let n = count(c, t.count.as_ref()?);
            Some(ScaleSpec::LogSpaced {
                start: start?,
                end: end?,
                count: n?,
            })
        }
        ["count", "band_hz"] => {
            let band = t.band_hz.as_ref()?;
            let n = count(c, t.count.as_ref()?);
            let lo_hi = match band.get_ref().as_slice() {
                [lo, hi] => {
                    let lo_v = positive(c, lo, "band_hz");
                    let hi_v = positive(c, hi, "band_hz");
                    match (lo_v, hi_v) {
                        (Some(l), Some(h)) if h >= l => Some((l, h)),
                        (Some(_), Some(h)) => {
                            c.at(hi, &format!("{field}.band_hz"), "needs lo ≤ hi", h);
                            None
                        }
                        _ => None,
                    }
                }
                _ => {
                    c.at(
                        band,
                        &format!("{field}.band_hz"),
                        "must be two frequencies [lo, hi] in Hz",
                        c.written(band),
                    );
                    None
                }
            };
            let (low_hz, high_hz) = lo_hi?;
            Some(ScaleSpec::BandHz {
                low_hz,
                high_hz,
                count: n?,
            })
        }
        _ => bad_form(c),
    }
}

fn outputs(
    raw: Option<&Spanned<RawOutputs>>,
    damage_levels: Option<&[f64]>,
    noise_levels: Option<&[f64]>,
    c: &mut Checker<'_>,
) -> Option<Outputs> {
    let default = RawOutputs::default();
    let o = raw.map_or(&default, |s| s.get_ref());
    let base = Outputs::default();
    let near = |levels: &[f64], x: f64| levels.iter().position(|l| (l - x).abs() < 1e-9);
    // Each value of `list` as an index into `levels` (`what` names them), each once.
    let mut pick = |list: &SpannedList, levels: &[f64], field: &str, what: &str| {
        let mut chosen = Vec::new();
        let mut good = true;
        for s in list.get_ref() {
            let x = *s.get_ref();
            match near(levels, x) {
                Some(i) if chosen.contains(&i) => {
                    c.at(s, field, "values must be distinct", x);
                    good = false;
                }
                Some(i) => chosen.push(i),
                None => {
                    c.at(
                        s,
                        field,
                        &format!("must be one of the {what} {}", fmt_list(levels)),
                        x,
                    );
                    good = false;
                }
            }
        }
        chosen.sort_unstable();
        good.then_some(chosen)
    };
    let scalograms = match (&o.scalograms, damage_levels) {
        (None, Some(levels)) => Some(
            DEFAULT_SCALOGRAM_LEVELS
                .iter()
                .filter_map(|&d| near(levels, d))
                .collect(),
        ),
        // The damage levels are wrong; their problem is reported already.
        (_, None) => Some(Vec::new()),
        (Some(list), Some(levels)) => pick(list, levels, "outputs.scalograms", "damage levels"),
    };
    let noisy_maps = match (&o.noisy_maps, noise_levels) {
        (None, _) | (_, None) => Some(None),
        (Some(list), Some(levels)) => {
            // A noise-free map is always written; a noisy one needs noise.
            let noisy: Vec<f64> = levels.iter().copied().filter(|&e| e > 0.0).collect();
            pick(list, &noisy, "outputs.noisy_maps", "non-zero noise levels").map(|v| {
                Some(
                    v.into_iter()
                        .filter_map(|i| near(levels, noisy[i]))
                        .collect(),
                )
            })
        }
    };
    Some(Outputs {
        realisations: o.realisations.unwrap_or(base.realisations),
        signals: o.signals.unwrap_or(base.signals),
        scalograms: scalograms?,
        noisy_maps: noisy_maps?,
        plots: o.plots.unwrap_or(base.plots),
    })
}

/// `[scan]` (the scan detector's template bank, [`ScanBank`]): `Some(None)` when the scan is
/// off (`enabled = false`), `None` after a problem. The same rules in a variability study,
/// whose bank is simulated at the nominal configuration (`study::run::ensemble`).
fn scan(
    raw: Option<&Spanned<RawScan>>,
    model: &crate::model::ModelParams,
    damage_levels: Option<&[f64]>,
    damage_locations: Option<&[DamageLocation]>,
    c: &mut Checker<'_>,
) -> Option<Option<ScanBank>> {
    let default = RawScan::default();
    let r = raw.map_or(&default, |s| s.get_ref());
    let enabled = r.enabled.as_ref().is_none_or(|e| *e.get_ref());
    let count =
        |c: &mut Checker<'_>, v: &Option<Spanned<i64>>, field: &str, max: i64, d: usize| match v {
            Some(s) if *s.get_ref() > max => {
                c.at(
                    s,
                    field,
                    &format!("must be at most {max} (each template is a simulated pass)"),
                    s.get_ref(),
                );
                None
            }
            _ => c.count(v, field, 1, d),
        };
    // The grid when asked for, or implied by its own fields; else the linear bank.
    let grid = match &r.templates {
        Some(t) => *t.get_ref() == RawBankTemplates::Grid,
        None => r.levels.is_some() || r.max_level.is_some(),
    };
    const LINEAR_ONLY: &str = "only with templates = \"grid\": the linear bank simulates \
                               each zone once, at 1 % depth loss, and its fitted amplitude \
                               covers every level";
    if !grid {
        if let Some(v) = &r.levels {
            c.at(v, "scan.levels", LINEAR_ONLY, v.get_ref());
        }
        if let Some(v) = &r.max_level {
            c.at(v, "scan.max_level", LINEAR_ONLY, v.get_ref());
        }
    }
    let levels = count(
        c,
        &r.levels,
        "scan.levels",
        MAX_SCAN_LEVELS,
        DEFAULT_SCAN_LEVELS,
    );
    let mut locations = count(
        c,
        &r.locations,
        "scan.locations",
        MAX_SCAN_LOCATIONS,
        DEFAULT_SCAN_LOCATIONS,
    );
    // A zone as wide as the grid's first location fits this many ways on the span.
    let width = damage_locations
        .and_then(|l| l.first())
        .map_or(1, |l| l.elements.len().max(1));
    let fits = model.bridge.elements.saturating_sub(width) + 1;
    if let (Some(n), Some(s)) = (locations, &r.locations)
        && n > fits
    {
        c.at(
            s,
            "scan.locations",
            &format!(
                "must be at most {fits}: a zone of {width} elements (the grid's first location) \
                 fits {fits} ways on the {} elements of the span",
                model.bridge.elements
            ),
            n,
        );
        locations = None;
    }
    let grid_max = damage_levels.map(|l| l.iter().copied().fold(0.0, f64::max));
    let max_level = match (&r.max_level, grid_max) {
        (Some(_), _) => c.number(
            &r.max_level,
            "scan.max_level",
            |a| a > 0.0 && a < 1.0,
            "must be in (0, 1) (a depth loss)",
            0.0,
        ),
        (None, Some(m)) if m > 0.0 => Some(m),
        // A grid without damaged levels: the paper's largest level.
        (None, Some(_)) => Some(0.3),
        (None, None) => None,
    };
    if !enabled {
        return Some(None);
    }
    Some(Some(ScanBank {
        locations: locations?.min(fits),
        levels: if grid {
            BankLevels::Grid {
                count: levels?,
                max_level: max_level?,
            }
        } else {
            BankLevels::Linear
        },
    }))
}

/// `[passes]` (the pass-count sweep, [`PassSweep`]): `Some(None)` when absent, `None` after
/// a problem. Each list: whole numbers in 1 ..= [`PassSweep::MAX`], ascending, no repeats;
/// at least one value in all; not in a variability study.
fn passes(
    raw: Option<&Spanned<RawPasses>>,
    variability: bool,
    c: &mut Checker<'_>,
) -> Option<Option<PassSweep>> {
    let Some(raw) = raw else {
        return Some(None);
    };
    if variability {
        c.at(
            raw,
            "passes",
            "a variability study has no pass-count sweep (there every pass differs and the \
             fleet averaged into the baseline is [variability] baseline_passes); remove the \
             [passes] table",
            "[passes]",
        );
        return None;
    }
    let r = raw.get_ref();
    let mut list = |v: &Option<SpannedElements>, field: &str| -> Option<Vec<usize>> {
        let Some(v) = v else {
            return Some(Vec::new());
        };
        let mut out: Vec<usize> = Vec::with_capacity(v.get_ref().len());
        let mut ok = true;
        for k in v.get_ref() {
            let n = *k.get_ref();
            if !(1..=PassSweep::MAX as i64).contains(&n) {
                c.at(
                    k,
                    field,
                    &format!(
                        "must be whole numbers of passes in 1 ..= {} (each a Monte Carlo of \
                         its own)",
                        PassSweep::MAX
                    ),
                    n,
                );
                ok = false;
            } else if out.last().is_some_and(|&last| n as usize <= last) {
                c.at(
                    k,
                    field,
                    "must be ascending without repeats",
                    format!("{n} after {}", out.last().expect("checked")),
                );
                ok = false;
            } else {
                out.push(n as usize);
            }
        }
        ok.then_some(out)
    };
    let tested = list(&r.tested, "passes.tested");
    let baseline = list(&r.baseline, "passes.baseline");
    let (tested, baseline) = (tested?, baseline?);
    if tested.is_empty() && baseline.is_empty() {
        c.at(
            raw,
            "passes",
            "needs `tested` or `baseline`, a list of numbers of passes (e.g. tested = [1, 2, \
             4, 8, 16])",
            "[passes]",
        );
        return None;
    }
    Some(Some(PassSweep { tested, baseline }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn study(src: &str) -> Study {
        from_toml_str(src, Path::new("t.toml")).unwrap_or_else(|e| panic!("{e}\n--- in:\n{src}"))
    }

    fn problems(src: &str) -> Vec<String> {
        match from_toml_str(src, Path::new("t.toml")) {
            Ok(_) => panic!("expected problems in:\n{src}"),
            Err(e) => e.problems.iter().map(|p| p.to_string()).collect(),
        }
    }

    fn assert_close(actual: &[f64], expected: &[f64], tol: f64) {
        assert_eq!(actual.len(), expected.len(), "{actual:?} vs {expected:?}");
        for (i, (a, e)) in actual.iter().zip(expected).enumerate() {
            assert!(
                (a - e).abs() <= tol,
                "index {i}: actual {a}, expected {e}, tolerance {tol}"
            );
        }
    }

    #[test]
    fn empty_study_gives_the_papers_values() {
        let s = study("");
        assert_eq!(s.name, "t");
        assert_eq!(s.seed, 2015);
        assert_eq!((s.realisations, s.null_pairs), (1000, 1000));
        assert_eq!(s.false_alarm_rate, 0.05);
        assert_eq!(s.baseline_passes, 1);
        assert_eq!(s.localisation_tolerance_m, 1.0);
        assert_close(&s.speeds_mps, &[120.0 / 3.6], 1e-12);
        // 0, 1, …, 30 % written out by hand.
        let levels: Vec<f64> = (0..=30).map(|i| i as f64 / 100.0).collect();
        assert_close(&s.damage_levels, &levels, 1e-15);
        assert_eq!(s.damage_levels[10], 0.1);
        assert_eq!(s.damage_levels[7], 0.07);
        assert_eq!(
            s.damage_locations,
            vec![DamageLocation {
                elements: vec![22, 23]
            }]
        );
        assert_close(&s.noise_levels, &[0.0, 0.005, 0.01, 0.02, 0.03, 0.05], 0.0);
        assert_eq!(s.noise_reference, NoiseReference::Std);
        let scales: Vec<f64> = (10..=50).map(f64::from).collect();
        assert_close(&s.scales, &scales, 0.0);
        assert_eq!(s.discretisation, Discretisation::Sampled);
        assert_eq!(s.backend, BackendChoice::Auto);
        assert_eq!(s.method, Method::CommonRandomNumbers);
        assert_eq!(s.model, ModelParams::default());
        let o = &s.outputs;
        assert!(!o.realisations && o.signals && o.plots);
        // Indices of 0.1 and 0.2 in 0, 0.01, …, 0.30.
        assert_eq!(o.scalograms, [10, 20]);
    }

    #[test]
    fn shipped_studies_validate() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
        for (file, scenarios) in [
            ("bowe2015.toml", 31 * 6),
            ("quick.toml", 4 * 3),
            ("robustness.toml", 3 * 3 * 16 * 4),
        ] {
            let s = load(&dir.join(file)).unwrap_or_else(|e| panic!("{file}:\n{e}"));
            assert_eq!(s.scenarios().len(), scenarios, "{file}");
        }
    }

    #[test]
    fn bowe2015_study_is_the_default_written_out() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/bowe2015.toml");
        let mut written = load(&path).unwrap();
        let default = from_toml_str("", Path::new("bowe2015.toml")).unwrap();
        written.source_path = default.source_path.clone();
        written.source_text = default.source_text.clone();
        assert_eq!(written, default);
    }

    #[test]
    fn r13_an_american_or_mistyped_field_gets_a_did_you_mean() {
        let p = problems("realizations = 10\n");
        assert!(
            p[0].contains("unknown field `realizations`")
                && p[0].ends_with("(did you mean `realisations`?)"),
            "{p:?}"
        );
        let p = problems("[outputs]\nplot = true\n");
        assert!(p[0].contains("(did you mean `plots`?)"), "{p:?}");
        let p = problems("frobnicate = 1\n");
        assert!(!p[0].contains("did you mean"), "{p:?}");
    }

    #[test]
    fn r13_pywt_precision_defaults_to_current_pywavelets_12_and_stays_settable() {
        // PyWavelets 1.9: `pywt.cwt(..., precision=12)` by default.
        let s = study("[wavelet]\ndiscretisation = \"pywt\"\n");
        assert_eq!(s.discretisation, Discretisation::Pywt { precision: 12 });
        let s = study("[wavelet]\ndiscretisation = \"pywt\"\nprecision = 10\n");
        assert_eq!(s.discretisation, Discretisation::Pywt { precision: 10 });
    }

    #[test]
    fn range_forms_include_their_end() {
        let s = study("[damage]\nlevels = { start = 0.0, end = 0.30, step = 0.02 }\n");
        let expected: Vec<f64> = (0..=15).map(|i| i as f64 * 2.0 / 100.0).collect();
        assert_close(&s.damage_levels, &expected, 1e-15);
        assert_eq!(s.damage_levels[15], 0.3);

        let s = study("[noise]\nlevels_pct = { start = 0, end = 3, step = 0.5 }\n");
        assert_close(
            &s.noise_levels,
            &[0.0, 0.005, 0.01, 0.015, 0.02, 0.025, 0.03],
            1e-15,
        );
        let s = study("[noise]\nlevels_pct = [5, 0, 0.5]\n");
        assert_close(&s.noise_levels, &[0.0, 0.005, 0.05], 1e-15);
    }

    #[test]
    fn scale_forms_resolve_at_the_models_dt() {
        let s = study("[wavelet]\nscales = { start = 10, end = 20 }\n");
        assert_close(
            &s.scales,
            &(10..=20).map(f64::from).collect::<Vec<_>>(),
            0.0,
        );
        let s = study("[wavelet]\nscales = [12, 24.5]\n");
        assert_close(&s.scales, &[12.0, 24.5], 0.0);
        // Log-spaced 10..40 × 3: 10, 20, 40.
        let s = study("[wavelet]\nscales = { log_start = 10, log_end = 40, count = 3 }\n");
        assert_close(&s.scales, &[10.0, 20.0, 40.0], 1e-9);
        // F = 0.25 / (s·dt): 20 Hz ↔ 10 and 4 Hz ↔ 50 samples at dt = 1.25 ms.
        let s = study("[wavelet]\nscales = { band_hz = [4, 20], count = 2 }\n");
        assert_close(&s.scales, &[10.0, 50.0], 1e-9);
        assert_eq!(
            s.scale_spec,
            ScaleSpec::BandHz {
                low_hz: 4.0,
                high_hz: 20.0,
                count: 2
            }
        );
    }

    #[test]
    fn positions_select_the_elements_covering_the_interval() {
        // Elements are 0.2725 m: element e covers [(e − 1)·0.2725, e·0.2725].
        let cases: [(&str, Vec<Vec<usize>>); 5] = [
            // 5.995 ± 0.2725 = [5.7225, 6.2675]: exactly elements 22–23 (the paper's zone).
            ("positions_m = [5.995]", vec![vec![22, 23]]),
            (
                "positions_m = [5.995]\nlength_m = 0.545",
                vec![vec![22, 23]],
            ),
            // [6.05, 6.15] lies inside element 23.
            ("positions_m = [6.1]\nlength_m = 0.1", vec![vec![23]]),
            // [0, 0.2] is in element 1; [19.9325, 20.1325] in element 74 ([19.8925, 20.165]);
            // [19.7925, 19.9925] straddles 73 ([19.62, 19.8925]) and 74.
            (
                "positions_m = [0.1, 20.0325, 19.8925]\nlength_m = 0.2",
                vec![vec![1], vec![74], vec![73, 74]],
            ),
            // [9.0, 10.0]: 9.0 / 0.2725 = 33.03 → elements 34..=37 (37 ends at 10.0825).
            (
                "positions_m = [9.5]\nlength_m = 1.0",
                vec![vec![34, 35, 36, 37]],
            ),
        ];
        for (body, expected) in cases {
            let s = study(&format!("[damage]\n{body}\n"));
            let got: Vec<Vec<usize>> = s
                .damage_locations
                .iter()
                .map(|l| l.elements.clone())
                .collect();
            assert_eq!(got, expected, "{body}");
        }
    }

    #[test]
    fn locations_and_speeds() {
        let s = study("speeds_kmh = [160, 80]\n[damage]\nlocations = [[23, 22], [40]]\n");
        assert_close(&s.speeds_mps, &[80.0 / 3.6, 160.0 / 3.6], 1e-12);
        assert_eq!(s.damage_locations[0].elements, vec![22, 23]);
        assert_eq!(s.damage_locations[1].elements, vec![40]);
        let s = study("speeds_mps = [30]\n");
        assert_close(&s.speeds_mps, &[30.0], 0.0);
        // Without a grid axis the model's speed is the only speed.
        let s = study("[simulation]\nspeed_kmh = 90\n");
        assert_close(&s.speeds_mps, &[25.0], 1e-12);
        let p = problems("speeds_kmh = [80]\n[simulation]\nspeed_kmh = 90\n");
        assert_eq!(p.len(), 1, "{p:?}");
        assert!(
            p[0].starts_with("t.toml:3:13: simulation.speed_kmh: "),
            "{p:?}"
        );
    }

    #[test]
    fn pass_sweep_rules() {
        assert_eq!(study("").passes, None);
        let s = study("baseline_passes = 3\n[passes]\ntested = [1, 2, 4]\nbaseline = [1, 3]\n");
        let sweep = s.passes.clone().unwrap();
        assert_eq!(sweep.tested, [1, 2, 4]);
        assert_eq!(sweep.baseline, [1, 3]);
        // (3, 1) is in both sweeps, computed once.
        let pts: Vec<(usize, usize)> = sweep
            .points(3)
            .iter()
            .map(|p| (p.baseline, p.tested))
            .collect();
        assert_eq!(pts, [(1, 1), (3, 1), (3, 2), (3, 4)]);
        // `driveby validate` says what the sweep costs: 4 points, each as many indicators as
        // the study, and unit-noise signals per realisation (1 + 1) + (3 + 1) + (3 + 2) +
        // (3 + 4) = 18 beside the study's 3 + 1 = 4: (4 + 18)/4 = 5.5×.
        let text = s.summary();
        assert!(
            text.contains("K_test in [1, 2, 4] at a baseline of 3 passes"),
            "{text}"
        );
        assert!(text.contains("4 more Monte Carlo points"), "{text}");
        assert!(text.contains("(4.0× the study's own)"), "{text}");
        assert!(
            text.contains("5.5× the study's unit-noise signals (18 per"),
            "{text}"
        );
        for (src, expected) in [
            (
                "[passes]\ntested = [1, 0]\n",
                "t.toml:2:14: passes.tested: must be whole numbers of passes in 1 ..= 64",
            ),
            (
                "[passes]\nbaseline = [65]\n",
                "t.toml:2:13: passes.baseline: must be whole numbers of passes in 1 ..= 64",
            ),
            (
                "[passes]\ntested = [2, 2]\n",
                "t.toml:2:14: passes.tested: must be ascending without repeats, got 2 after 2",
            ),
            (
                "[passes]\ntested = [4, 1]\n",
                "t.toml:2:14: passes.tested: must be ascending without repeats, got 1 after 4",
            ),
            (
                "[passes]\ntested = []\n",
                "t.toml:1:1: passes: needs `tested`",
            ),
            ("[passes]\ncount = 3\n", "t.toml:2:1: passes"),
        ] {
            let p = problems(src);
            assert!(p.iter().any(|m| m.starts_with(expected)), "{src}: {p:?}");
        }
        let p = problems("[variability]\nbaseline_passes = 2\n[passes]\ntested = [1, 2]\n");
        assert!(
            p.iter()
                .any(|m| m.contains("passes: a variability study has no pass-count sweep")),
            "{p:?}"
        );
    }

    #[test]
    fn scan_bank_defaults_and_rules() {
        let s = study("[damage]\nlevels = [0.0, 0.1, 0.25]\n");
        assert_eq!(
            s.scan,
            Some(ScanBank {
                locations: DEFAULT_SCAN_LOCATIONS,
                levels: BankLevels::Linear,
            })
        );
        // The grid, asked for or implied by its fields; its levels up to the grid's largest.
        let grid = |count, max_level| BankLevels::Grid { count, max_level };
        let s = study("[damage]\nlevels = [0.0, 0.1, 0.25]\n[scan]\ntemplates = \"grid\"\n");
        assert_eq!(
            s.scan.map(|b| b.levels),
            Some(grid(DEFAULT_SCAN_LEVELS, 0.25))
        );
        let s = study("[scan]\nlocations = 5\nlevels = 2\nmax_level = 0.4\n");
        assert_eq!(
            s.scan.map(|b| (b.locations, b.levels)),
            Some((5, grid(2, 0.4)))
        );
        let s = study("[scan]\nmax_level = 0.2\n");
        assert_eq!(
            s.scan.map(|b| b.levels),
            Some(grid(DEFAULT_SCAN_LEVELS, 0.2))
        );
        assert_eq!(study("[scan]\nenabled = false\n").scan, None);
        for (src, needle) in [
            (
                "[scan]\nlocations = 0\n",
                "t.toml:2:13: scan.locations: must be at least 1",
            ),
            (
                "[scan]\nlevels = 51\n",
                "t.toml:2:10: scan.levels: must be at most 50",
            ),
            (
                "[scan]\nmax_level = 1.5\n",
                "t.toml:2:13: scan.max_level: must be in (0, 1)",
            ),
            // Zones of two elements fit 73 ways on the paper's 74 elements.
            (
                "[scan]\nlocations = 80\n",
                "t.toml:2:13: scan.locations: must be at most 73",
            ),
            ("[scan]\nsize = 3\n", "t.toml:2:1: scan"),
            (
                "[scan]\ntemplates = \"linear\"\nlevels = 3\n",
                "t.toml:3:10: scan.levels: only with templates = \"grid\"",
            ),
            (
                "[scan]\ntemplates = \"linear\"\nmax_level = 0.2\n",
                "t.toml:3:13: scan.max_level: only with templates = \"grid\"",
            ),
            (
                "[scan]\ntemplates = \"exact\"\n",
                "t.toml:2:13: scan.templates: unknown variant `exact`, expected `linear` or `grid`",
            ),
        ] {
            let p = problems(src);
            assert_eq!(p.len(), 1, "{src}: {p:?}");
            assert!(p[0].starts_with(needle), "{src}: {p:?}");
        }
        // A variability study scans too, with the same defaults and rules.
        let s = study("[variability]\nbaseline_passes = 2\n[scan]\nlevels = 2\n");
        assert_eq!(
            s.scan.map(|b| (b.locations, b.levels.count())),
            Some((DEFAULT_SCAN_LOCATIONS, 2))
        );
        let s = study("[variability]\nbaseline_passes = 2\n");
        assert_eq!(s.scan.map(|b| b.levels), Some(BankLevels::Linear));
        let p = problems("[variability]\nbaseline_passes = 2\n[scan]\nlevels = 0\n");
        assert!(
            p.iter()
                .any(|m| m.contains("scan.levels: must be at least 1")),
            "{p:?}"
        );
    }

    #[test]
    fn pointwise_noise_defaults_to_the_direct_method() {
        let s = study("[noise]\nreference = \"pointwise\"\n");
        assert_eq!(s.method, Method::Direct);
        let p = problems("[noise]\nreference = \"pointwise\"\n[wavelet]\nmethod = \"crn\"\n");
        assert_eq!(p.len(), 1, "{p:?}");
        assert!(p[0].starts_with("t.toml:4:10: wavelet.method: "), "{p:?}");
    }

    #[test]
    fn scalograms_default_to_the_grids_10_and_20_percent() {
        let s = study("[damage]\nlevels = [0, 0.05]\n");
        assert!(s.outputs.scalograms.is_empty());
        let s = study("[damage]\nlevels = [0, 0.1]\n");
        assert_eq!(s.outputs.scalograms, [1]);
        let p = problems("[damage]\nlevels = [0, 0.1]\n[outputs]\nscalograms = [0.2]\n");
        assert_eq!(
            p,
            vec![
                "t.toml:4:15: outputs.scalograms: must be one of the damage levels [0, 0.1], \
                 got 0.2"
            ]
        );
    }

    #[test]
    fn too_few_null_pairs_for_the_false_alarm_rate() {
        let p = problems("realisations = 10\n");
        assert_eq!(
            p,
            vec![
                "t.toml:1:16: realisations: needs null_pairs ≥ 19 for a finite (1 − α) \
                 threshold at false_alarm_rate = 0.05 (hint: raise null_pairs), got \
                 null_pairs = 10"
            ]
        );
        let p = problems("false_alarm_rate = 0.0001\n");
        assert!(
            p[0].starts_with("t.toml:1:20: false_alarm_rate: needs null_pairs ≥ 9999 "),
            "{p:?}"
        );
        // 19 is the smallest n with ⌈0.95 (n + 1)⌉ ≤ n.
        let s = study("realisations = 10\nnull_pairs = 19\n");
        assert_eq!((s.realisations, s.null_pairs), (10, 19));
        assert_eq!(problems("null_pairs = 18\n").len(), 1);
    }

    #[test]
    fn conflicting_forms_are_rejected() {
        let p = problems("speeds_kmh = [1]\nspeeds_mps = [1]\n");
        assert!(
            p[0].contains("speeds_mps: give speeds_kmh or speeds_mps, not both"),
            "{p:?}"
        );
        let p = problems("[damage]\nelements = [1]\nlocations = [[2]]\n");
        assert!(p[0].contains("damage: give one of elements, locations or positions_m"));
        let p = problems("[wavelet]\nscales = { start = 1, count = 3 }\n");
        assert!(
            p[0].starts_with("t.toml:2:10: wavelet.scales: give "),
            "{p:?}"
        );
        let p = problems("[noise]\nlevels = [0]\nlevels_pct = [0]\n");
        assert!(
            p[0].contains("noise.levels_pct: give noise.levels"),
            "{p:?}"
        );
        let p = problems("[damage]\nlevels = [0.1, 0.1]\n");
        assert_eq!(
            p,
            vec!["t.toml:2:16: damage.levels: values must be distinct, got 0.1"]
        );
    }

    #[test]
    fn physics_options_of_the_model_sections_reach_the_study() {
        let s = study(
            "[train]\ncars = 2\n[track]\nbearing_sleepers = \"ballast\"\n\
             margin_before_m = 60\n[simulation]\nstructure_self_weight = true\n\
             [damage]\ndead_load_sag = true\n",
        );
        assert_eq!(s.model.train.cars, 2);
        assert_eq!(
            s.model.track.bearing_sleepers,
            crate::model::BearingSleepers::Ballast
        );
        assert!(s.model.simulation.structure_self_weight);
        assert!(s.dead_load_sag);
        let s = study("");
        assert!(!s.dead_load_sag && !s.model.simulation.structure_self_weight);
    }

    #[test]
    fn phase_one_errors_name_the_field() {
        let p = problems("[damage]\nlocations = [[22, \"x\"]]\n");
        assert_eq!(p.len(), 1);
        assert!(
            p[0].starts_with("t.toml:2:19: damage.locations[0][1]: invalid type: string"),
            "{p:?}"
        );
    }
}
