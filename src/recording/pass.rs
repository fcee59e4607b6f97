//! A recording's columns → passes: which column is the acceleration and in which units,
//! where the position comes from, and the split of a file into passes by its `pass` column.
//!
//! - **Acceleration column**: the one asked for, else [`DEFAULT_ACCEL_COLUMN`] (what
//!   `driveby simulate` writes), else the file's only column named `*_mps2` or `*_g`.
//! - **Units** ([`AccelUnits`]): a name ending in `_mps2` is m/s², one ending in `_g` is in
//!   standard gravities; `--units` names them for any other column and must agree with a name
//!   that says. Everything downstream is m/s² (g = [`STANDARD_GRAVITY_MPS2`]).
//! - **Position** ([`Track`]): a column of positions along the track (m, increasing in the
//!   direction of travel), or a constant speed, in which case x = v·t: the time column's zero
//!   is the moment the sensor is at x = 0.
//! - **Passes**: a file without a [`PASS_COLUMN`] is one pass, named by its path; a file with
//!   one holds a pass per distinct label, named `path#label`, its rows in file order (rows of
//!   one pass need not be contiguous).

/// Standard acceleration of gravity, m/s² (3rd CGPM, 1901; exact by definition).
pub const STANDARD_GRAVITY_MPS2: f64 = 9.806_65;

/// The acceleration column used when none is named: the front bogie's, as `driveby simulate`
/// writes it (the paper's signal).
pub const DEFAULT_ACCEL_COLUMN: &str = "front_bogie_acc_mps2";

/// The column that splits one file into several passes.
pub const PASS_COLUMN: &str = "pass";

/// The units of a recorded acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AccelUnits {
    /// m/s².
    Mps2,
    /// Standard gravities (× [`STANDARD_GRAVITY_MPS2`]).
    G,
}

impl AccelUnits {
    /// `mps2` or `g`, as on the command line and in column-name suffixes.
    pub fn name(self) -> &'static str {
        match self {
            Self::Mps2 => "mps2",
            Self::G => "g",
        }
    }

    /// `m/s²` or `g`, for messages.
    pub fn symbol(self) -> &'static str {
        match self {
            Self::Mps2 => "m/s²",
            Self::G => "g",
        }
    }

    /// The factor to m/s².
    pub fn to_mps2(self) -> f64 {
        match self {
            Self::Mps2 => 1.0,
            Self::G => STANDARD_GRAVITY_MPS2,
        }
    }

    /// What a column's name says about its units: `…_mps2` → m/s², `…_g` → g, else `None`.
    pub fn from_column_name(name: &str) -> Option<Self> {
        if name.ends_with("_mps2") {
            Some(Self::Mps2)
        } else if name.ends_with("_g") {
            Some(Self::G)
        } else {
            None
        }
    }
}

/// The units of acceleration column `column`: those its name says, or `given` (`--units`).
///
/// # Errors
/// A name that says one unit while `given` says the other, or neither saying anything; the
/// message names the column and what to do.
pub fn resolve_units(column: &str, given: Option<AccelUnits>) -> Result<AccelUnits, String> {
    match (AccelUnits::from_column_name(column), given) {
        (Some(named), Some(g)) if named != g => Err(format!(
            "column `{column}` is in {} by its name, but --units {} was given",
            named.symbol(),
            g.name()
        )),
        (Some(named), _) => Ok(named),
        (None, Some(g)) => Ok(g),
        (None, None) => Err(format!(
            "the units of column `{column}` are unknown: its name ends in neither `_mps2` nor \
             `_g`; give --units mps2 or --units g"
        )),
    }
}

/// The acceleration column of a file with columns `available`: `requested`, else
/// [`DEFAULT_ACCEL_COLUMN`], else the only column named `*_mps2` or `*_g` that is not one of
/// `exclude` (the time, position and pass columns).
///
/// # Errors
/// A requested column the file lacks, or no (or more than one) candidate; the message lists
/// the columns.
pub fn accel_column(
    available: &[String],
    requested: Option<&str>,
    exclude: &[&str],
) -> Result<String, String> {
    let list = || available.join(", ");
    if let Some(name) = requested {
        return if available.iter().any(|c| c == name) {
            Ok(name.to_string())
        } else {
            Err(format!("no column `{name}` (available: {})", list()))
        };
    }
    if available.iter().any(|c| c == DEFAULT_ACCEL_COLUMN) {
        return Ok(DEFAULT_ACCEL_COLUMN.to_string());
    }
    let candidates: Vec<&String> = available
        .iter()
        .filter(|c| !exclude.contains(&c.as_str()) && AccelUnits::from_column_name(c).is_some())
        .collect();
    match candidates.as_slice() {
        [one] => Ok((*one).clone()),
        [] => Err(format!(
            "no acceleration column: no `{DEFAULT_ACCEL_COLUMN}` and no column named `*_mps2` \
             or `*_g` (available: {}); name it with --column",
            list()
        )),
        many => Err(format!(
            "several acceleration columns ({}); name one with --column",
            many.iter()
                .map(|c| format!("`{c}`"))
                .collect::<Vec<_>>()
                .join(", ")
        )),
    }
}

/// Where a recording's positions along the track come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Track {
    /// A column of positions, m, one per row.
    Column { name: String, values: Vec<f64> },
    /// A constant speed, m/s: x = v·t.
    Speed { speed_mps: f64 },
}

/// One file's columns, as read.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingColumns {
    /// The file, as the user named it (every message starts with it).
    pub file: String,
    pub time_column: String,
    /// Time, s, one per row.
    pub time_s: Vec<f64>,
    pub accel_column: String,
    /// Acceleration in `units`, one per row.
    pub accel: Vec<f64>,
    pub units: AccelUnits,
    pub track: Track,
    /// The [`PASS_COLUMN`]'s labels, one per row, when the file has one.
    pub pass_labels: Option<Vec<String>>,
}

/// One pass of one recording, accelerations in m/s².
#[derive(Debug, Clone, PartialEq)]
pub struct PassRecording {
    /// `file`, or `file#label` for a file of several passes: the name in every message.
    pub id: String,
    pub file: String,
    /// The pass's label in the file's [`PASS_COLUMN`].
    pub label: Option<String>,
    /// The file row (from 1, over the data) of each sample.
    pub rows: Vec<usize>,
    /// s.
    pub time_s: Vec<f64>,
    /// m/s².
    pub accel_mps2: Vec<f64>,
    /// m along the track.
    pub position_m: Vec<f64>,
    pub time_column: String,
    pub accel_column: String,
    /// The position column, or `None` when x = v·t.
    pub position_column: Option<String>,
    pub units: AccelUnits,
}

/// Splits a file's columns into passes (see the module docs), converting to m/s².
///
/// # Panics
/// If the columns differ in length (a programming error of the reader).
pub fn split_passes(rec: RecordingColumns) -> Vec<PassRecording> {
    let n = rec.time_s.len();
    assert_eq!(
        rec.accel.len(),
        n,
        "split_passes: acceleration vs time length"
    );
    let (position, position_column) = match rec.track {
        Track::Column { name, values } => {
            assert_eq!(values.len(), n, "split_passes: position vs time length");
            (values, Some(name))
        }
        Track::Speed { speed_mps } => (rec.time_s.iter().map(|t| speed_mps * t).collect(), None),
    };
    let factor = rec.units.to_mps2();
    // Rows of each pass, passes in order of first appearance.
    let groups: Vec<(Option<String>, Vec<usize>)> = match &rec.pass_labels {
        None => vec![(None, (0..n).collect())],
        Some(labels) => {
            assert_eq!(labels.len(), n, "split_passes: pass labels vs time length");
            let mut order: Vec<(Option<String>, Vec<usize>)> = Vec::new();
            let mut index = std::collections::HashMap::new();
            for (i, l) in labels.iter().enumerate() {
                let g = *index.entry(l.as_str()).or_insert_with(|| {
                    order.push((Some(l.clone()), Vec::new()));
                    order.len() - 1
                });
                order[g].1.push(i);
            }
            order
        }
    };
    groups
        .into_iter()
        .map(|(label, idx)| PassRecording {
            id: match &label {
                Some(l) => format!("{}#{l}", rec.file),
                None => rec.file.clone(),
            },
            file: rec.file.clone(),
            label,
            rows: idx.iter().map(|&i| i + 1).collect(),
            time_s: idx.iter().map(|&i| rec.time_s[i]).collect(),
            accel_mps2: idx.iter().map(|&i| rec.accel[i] * factor).collect(),
            position_m: idx.iter().map(|&i| position[i]).collect(),
            time_column: rec.time_column.clone(),
            accel_column: rec.accel_column.clone(),
            position_column: position_column.clone(),
            units: rec.units,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn units_come_from_the_name_or_the_flag_and_must_agree() {
        assert_eq!(resolve_units("acc_mps2", None), Ok(AccelUnits::Mps2));
        assert_eq!(
            resolve_units("acc_g", Some(AccelUnits::G)),
            Ok(AccelUnits::G)
        );
        assert_eq!(resolve_units("acc", Some(AccelUnits::G)), Ok(AccelUnits::G));
        let e = resolve_units("acc_g", Some(AccelUnits::Mps2)).unwrap_err();
        assert!(
            e.contains("in g by its name") && e.contains("--units mps2"),
            "{e}"
        );
        let e = resolve_units("acc", None).unwrap_err();
        assert!(e.contains("give --units"), "{e}");
        assert_eq!(AccelUnits::G.to_mps2(), 9.80665);
    }

    #[test]
    fn accel_column_default_then_the_only_unit_named_column() {
        let sim = names(&[
            "time_s",
            "front_bogie_x_m",
            "front_bogie_acc_mps2",
            "body_acc_mps2",
        ]);
        assert_eq!(
            accel_column(&sim, None, &[]).unwrap(),
            "front_bogie_acc_mps2"
        );
        let rec = names(&["time_s", "x_m", "acc_g"]);
        assert_eq!(
            accel_column(&rec, None, &["time_s", "x_m"]).unwrap(),
            "acc_g"
        );
        let e = accel_column(&names(&["t", "a_mps2", "b_g"]), None, &[]).unwrap_err();
        assert!(
            e.contains("`a_mps2`, `b_g`") && e.contains("--column"),
            "{e}"
        );
        let e = accel_column(&rec, Some("acc"), &[]).unwrap_err();
        assert!(
            e.contains("no column `acc`") && e.contains("time_s, x_m, acc_g"),
            "{e}"
        );
        let e = accel_column(&names(&["t", "x"]), None, &[]).unwrap_err();
        assert!(e.contains("no acceleration column"), "{e}");
    }

    #[test]
    fn a_pass_column_splits_a_file_in_order_of_first_appearance() {
        let rec = RecordingColumns {
            file: "f.csv".into(),
            time_column: "time_s".into(),
            time_s: vec![0.0, 0.0, 0.1, 0.1, 0.2],
            accel_column: "acc_g".into(),
            accel: vec![1.0, 2.0, 1.0, 2.0, 1.0],
            units: AccelUnits::G,
            track: Track::Speed { speed_mps: 10.0 },
            pass_labels: Some(vec![
                "b".into(),
                "a".into(),
                "b".into(),
                "a".into(),
                "b".into(),
            ]),
        };
        let passes = split_passes(rec);
        assert_eq!(passes.len(), 2);
        assert_eq!(passes[0].id, "f.csv#b");
        assert_eq!(passes[0].rows, vec![1, 3, 5]);
        assert_eq!(passes[0].position_m, vec![0.0, 1.0, 2.0]);
        assert_eq!(passes[0].accel_mps2, vec![9.80665; 3]);
        assert_eq!(passes[1].id, "f.csv#a");
        assert_eq!(passes[1].time_s, vec![0.0, 0.1]);
        assert_eq!(passes[1].position_column, None);
    }
}
