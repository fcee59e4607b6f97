//! What figures are drawn from: the dataset's tables ([`Tables`], by file stem), as `run`
//! has just written them or as `driveby plot` reads them back, and the rows the built-in
//! figures take from them ([`FigureData`]). Drawing from the tables, never from the run's
//! memory, makes `run` and `plot` one path: a figure shows what the tables say.

use std::path::Path;

use super::super::OutputError;
use super::super::table::{Column, Table};
use crate::detect::stats::{CrossingStatus, GridCrossing};
use crate::model::kmh_to_mps;
use crate::study::results::{DifferenceMap, ScenarioRow, SummaryRow};
use crate::wavelet::pseudo_frequency_hz;

/// Tables of a results folder by file stem (`detectability` for `detectability.parquet`).
#[derive(Debug, Default)]
pub struct Tables {
    tables: Vec<(String, Table)>,
}

impl Tables {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds (or replaces) the table `stem`.
    pub fn insert(&mut self, stem: &str, table: Table) {
        self.tables.retain(|(n, _)| n != stem);
        self.tables.push((stem.to_string(), table));
    }

    /// The table `stem`, when the folder has it.
    pub fn get(&self, stem: &str) -> Option<&Table> {
        self.tables.iter().find(|(n, _)| n == stem).map(|(_, t)| t)
    }

    /// Reads `DIR/{stem}.parquet` of each of `stems` that exists.
    ///
    /// # Errors
    /// A table that exists and cannot be read.
    pub fn read(dir: &Path, stems: &[&str]) -> Result<Self, OutputError> {
        let mut t = Self::new();
        for stem in stems {
            let p = dir.join(format!("{stem}.parquet"));
            if p.is_file() {
                t.insert(stem, Table::read_parquet(&p)?);
            }
        }
        Ok(t)
    }
}

/// Column access with the table named in every error.
pub(super) struct Cols<'a> {
    pub(super) name: &'a str,
    pub(super) t: &'a Table,
}

impl<'a> Cols<'a> {
    fn get(&self, col: &str) -> Result<&'a Column, String> {
        self.t
            .column(col)
            .ok_or_else(|| format!("{}.parquet has no column {col}", self.name))
    }

    fn wrong(&self, col: &str, what: &str) -> String {
        format!("{}.parquet: column {col} is not {what}", self.name)
    }

    /// Floats; NULL as NaN.
    pub(super) fn f64s(&self, col: &str) -> Result<Vec<f64>, String> {
        match self.get(col)? {
            Column::F64(v) => Ok(v.clone()),
            Column::OptF64(v) => Ok(v.iter().map(|x| x.unwrap_or(f64::NAN)).collect()),
            _ => Err(self.wrong(col, "a float column")),
        }
    }

    fn opt_f64s(&self, col: &str) -> Result<Vec<Option<f64>>, String> {
        match self.get(col)? {
            Column::F64(v) => Ok(v.iter().map(|&x| Some(x)).collect()),
            Column::OptF64(v) => Ok(v.clone()),
            _ => Err(self.wrong(col, "a float column")),
        }
    }

    /// Non-negative integers (indices, counts).
    pub(super) fn usizes(&self, col: &str) -> Result<Vec<usize>, String> {
        let v = match self.get(col)? {
            Column::I64(v) => v.iter().map(|&x| Some(x)).collect::<Vec<_>>(),
            Column::OptI64(v) => v.clone(),
            _ => return Err(self.wrong(col, "an integer column")),
        };
        v.into_iter()
            .map(|x| {
                x.and_then(|x| usize::try_from(x).ok())
                    .ok_or_else(|| self.wrong(col, "non-negative integers without NULL"))
            })
            .collect()
    }

    fn opt_usizes(&self, col: &str) -> Result<Vec<Option<usize>>, String> {
        match self.get(col)? {
            Column::I64(v) => Ok(v.iter().map(|&x| usize::try_from(x).ok()).collect()),
            Column::OptI64(v) => Ok(v
                .iter()
                .map(|x| x.and_then(|x| usize::try_from(x).ok()))
                .collect()),
            _ => Err(self.wrong(col, "an integer column")),
        }
    }

    pub(super) fn strs(&self, col: &str) -> Result<&'a [String], String> {
        match self.get(col)? {
            Column::Str(v) => Ok(v),
            _ => Err(self.wrong(col, "a text column")),
        }
    }

    fn lists(&self, col: &str) -> Result<Vec<Vec<usize>>, String> {
        match self.get(col)? {
            Column::ListI64(v) => Ok(v
                .iter()
                .map(|l| l.iter().map(|&e| e.max(0) as usize).collect())
                .collect()),
            _ => Err(self.wrong(col, "a list of integers")),
        }
    }
}

/// The rows the built-in figures draw, read from [`Tables`]; `tables` itself for figures that
/// read other tables.
pub struct FigureData<'a> {
    pub tables: &'a Tables,
    /// The variability configurations in the order of the rows (`["none"]` without).
    pub configurations: Vec<String>,
    /// `detectability`: one row per scenario (empty without the table).
    pub scenarios: Vec<ScenarioRow>,
    /// The speed of each scenario as written, km/h (for names and titles).
    pub scenario_kmh: Vec<f64>,
    /// `summary`: one row per (configuration, noise level, speed, location).
    pub summary: Vec<SummaryRow>,
    /// The speed of each summary row as written, km/h.
    pub summary_kmh: Vec<f64>,
    /// `scalograms`: the difference maps, in the table's order.
    pub maps: Vec<DifferenceMap>,
    /// The speed of each map as written, km/h.
    pub map_kmh: Vec<f64>,
    /// The study's false-alarm rate α (NaN without `detectability`).
    pub false_alarm_rate: f64,
}

impl<'a> FigureData<'a> {
    /// The rows of `tables`.
    ///
    /// # Errors
    /// A table that lacks a column the figures need or holds it with another type (naming
    /// the table and the column).
    pub fn new(tables: &'a Tables) -> Result<Self, String> {
        let mut d = FigureData {
            tables,
            configurations: Vec::new(),
            scenarios: Vec::new(),
            scenario_kmh: Vec::new(),
            summary: Vec::new(),
            summary_kmh: Vec::new(),
            maps: Vec::new(),
            map_kmh: Vec::new(),
            false_alarm_rate: f64::NAN,
        };
        if let Some(t) = tables.get("detectability") {
            d.read_scenarios(&Cols {
                name: "detectability",
                t,
            })?;
        }
        if let Some(t) = tables.get("summary") {
            d.read_summary(&Cols { name: "summary", t })?;
        }
        if let Some(t) = tables.get("scalograms") {
            d.read_maps(&Cols {
                name: "scalograms",
                t,
            })?;
        }
        if d.configurations.is_empty() {
            d.configurations.push("none".into());
        }
        Ok(d)
    }

    /// The index of configuration `name` (appended when new).
    fn configuration(&mut self, name: &str) -> usize {
        match self.configurations.iter().position(|c| c == name) {
            Some(i) => i,
            None => {
                self.configurations.push(name.to_string());
                self.configurations.len() - 1
            }
        }
    }

    fn read_scenarios(&mut self, c: &Cols) -> Result<(), String> {
        let n = c.t.rows();
        let names = c.strs("variability")?;
        let scenario = c.usizes("scenario")?;
        let speed_index = c.usizes("speed_index")?;
        let speed_mps = c.f64s("speed_mps")?;
        let kmh = c.f64s("speed_kmh")?;
        let location_index = c.usizes("location_index")?;
        let elements = c.lists("damage_elements")?;
        let x = c.f64s("damage_x_m")?;
        let level = c.f64s("damage_level")?;
        let noise_index = c.usizes("noise_index")?;
        let noise = c.f64s("noise_level")?;
        let realisations = c.usizes("realisations")?;
        let threshold = c.f64s("threshold")?;
        let detections = c.usizes("detections")?;
        let [
            pod,
            lo,
            hi,
            mean,
            std,
            p05,
            p50,
            p95,
            min,
            max,
            free,
            fx,
            fs,
            hit,
            err,
        ] = [
            "pod",
            "pod_ci_low",
            "pod_ci_high",
            "di_mean",
            "di_std",
            "di_p05",
            "di_p50",
            "di_p95",
            "di_min",
            "di_max",
            "di_noise_free",
            "noise_free_x_m",
            "noise_free_scale",
            "loc_hit_rate",
            "loc_error_mean_m",
        ]
        .map(|k| c.f64s(k));
        let (pod, lo, hi, mean, std, p05, p50, p95) =
            (pod?, lo?, hi?, mean?, std?, p05?, p50?, p95?);
        let (min, max, free, fx, fs, hit, err) = (min?, max?, free?, fx?, fs?, hit?, err?);
        self.false_alarm_rate = c
            .f64s("false_alarm_rate")?
            .first()
            .copied()
            .unwrap_or(f64::NAN);
        for i in 0..n {
            let configuration = self.configuration(&names[i]);
            self.scenarios.push(ScenarioRow {
                scenario: scenario[i],
                configuration,
                speed_index: speed_index[i],
                speed_mps: speed_mps[i],
                location_index: location_index[i],
                damage_elements: elements[i].clone(),
                damage_x_m: x[i],
                damage_level: level[i],
                noise_index: noise_index[i],
                noise_level: noise[i],
                realisations: realisations[i],
                threshold: threshold[i],
                detections: detections[i],
                pod: pod[i],
                pod_ci_low: lo[i],
                pod_ci_high: hi[i],
                di_mean: mean[i],
                di_std: std[i],
                di_p05: p05[i],
                di_p50: p50[i],
                di_p95: p95[i],
                di_min: min[i],
                di_max: max[i],
                di_noise_free: free[i],
                noise_free_x_m: fx[i],
                noise_free_scale: fs[i],
                loc_hit_rate: hit[i],
                loc_error_mean_m: err[i],
                // The detection-limit columns (issue 12) are not drawn from here.
                bounds: None,
            });
            self.scenario_kmh.push(kmh[i]);
        }
        Ok(())
    }

    fn read_summary(&mut self, c: &Cols) -> Result<(), String> {
        let n = c.t.rows();
        let names = c.strs("variability")?;
        let noise_index = c.usizes("noise_index")?;
        let noise = c.f64s("noise_level")?;
        let speed_index = c.usizes("speed_index")?;
        let kmh = c.f64s("speed_kmh")?;
        let location_index = c.usizes("location_index")?;
        let elements = c.lists("damage_elements")?;
        let x = c.f64s("damage_x_m")?;
        let threshold = c.f64s("threshold")?;
        let crossing = |name: &str| -> Result<Vec<GridCrossing>, String> {
            let value = c.opt_f64s(name)?;
            let status = c.strs(&format!("{name}_status"))?;
            let lower = c.opt_f64s(&format!("{name}_lower_level"))?;
            let upper = c.opt_f64s(&format!("{name}_upper_level"))?;
            (0..n)
                .map(|i| {
                    let status = [
                        CrossingStatus::Interpolated,
                        CrossingStatus::BelowGrid,
                        CrossingStatus::AboveGrid,
                    ]
                    .into_iter()
                    .find(|s| s.name() == status[i])
                    .ok_or_else(|| {
                        format!("summary.parquet: {name}_status {:?} is unknown", status[i])
                    })?;
                    Ok(GridCrossing {
                        status,
                        value: value[i],
                        lower_level: lower[i],
                        upper_level: upper[i],
                    })
                })
                .collect()
        };
        let d90 = crossing("d90")?;
        let d90_95 = crossing("d90_95")?;
        for i in 0..n {
            let configuration = self.configuration(&names[i]);
            self.summary.push(SummaryRow {
                configuration,
                noise_index: noise_index[i],
                noise_level: noise[i],
                speed_index: speed_index[i],
                speed_mps: kmh_to_mps(kmh[i]),
                location_index: location_index[i],
                damage_elements: elements[i].clone(),
                damage_x_m: x[i],
                threshold: threshold[i],
                d90: d90[i],
                d90_95: d90_95[i],
                d90_matched_filter: None,
                d90_neyman_pearson: None,
                d90_scan: None,
            });
            self.summary_kmh.push(kmh[i]);
        }
        Ok(())
    }

    /// The maps of `scalograms` (long form, scale-major within a map): a new map starts
    /// where (speed, location, damage level, noise level, realisation) changes.
    fn read_maps(&mut self, c: &Cols) -> Result<(), String> {
        let n = c.t.rows();
        let kmh = c.f64s("speed_kmh")?;
        let location = c.usizes("location_index")?;
        let level = c.f64s("damage_level")?;
        let noise = c.f64s("noise_level")?;
        let realisation = c.opt_usizes("realisation")?;
        let scale_index = c.usizes("scale_index")?;
        let scale = c.f64s("scale")?;
        let freq = c.f64s("pseudo_freq_hz")?;
        let sample = c.usizes("sample")?;
        let time = c.f64s("time_s")?;
        let x = c.f64s("bogie_x_m")?;
        let diff = c.f64s("coefficient_diff")?;
        let key = |i: usize| {
            (
                kmh[i].to_bits(),
                location[i],
                level[i].to_bits(),
                noise[i].to_bits(),
                realisation[i],
            )
        };
        let mut start = 0;
        while start < n {
            let mut end = start + 1;
            while end < n && key(end) == key(start) {
                end += 1;
            }
            let rows = start..end;
            // Columns: the rows of the first scale.
            let w = rows
                .clone()
                .take_while(|&i| scale_index[i] == scale_index[start])
                .count();
            if w == 0 || rows.len() % w != 0 {
                return Err(format!(
                    "scalograms.parquet: rows {start}..{end} are not a whole scales × samples map"
                ));
            }
            let scales: Vec<f64> = rows.clone().step_by(w).map(|i| scale[i]).collect();
            // F = F_c / (s·Δ): Δ = F_c / (s·F), F_c from the library's own definition.
            let dt_s = pseudo_frequency_hz(scale[start], 1.0) / freq[start];
            let values: Vec<f64> = rows.clone().map(|i| diff[i]).collect();
            let (mut peak, mut at) = (f64::NEG_INFINITY, 0);
            for (k, v) in values.iter().enumerate() {
                if v.abs() > peak {
                    (peak, at) = (v.abs(), k);
                }
            }
            let (speed_index, elements, x_c) = self
                .scenarios
                .iter()
                .zip(&self.scenario_kmh)
                .find(|(r, v)| **v == kmh[start] && r.location_index == location[start])
                .map_or((0, Vec::new(), f64::NAN), |(r, _)| {
                    (r.speed_index, r.damage_elements.clone(), r.damage_x_m)
                });
            self.maps.push(DifferenceMap {
                speed_index,
                speed_mps: kmh_to_mps(kmh[start]),
                location_index: location[start],
                damage_elements: elements,
                damage_x_m: x_c,
                damage_level: level[start],
                noise_level: noise[start],
                realisation: realisation[start],
                scales,
                dt_s,
                window: sample[start]..sample[start] + w,
                time_s: time[start..start + w].to_vec(),
                bogie_x_m: x[start..start + w].to_vec(),
                peak_value: if peak.is_finite() { peak } else { f64::NAN },
                values,
                peak_scale_index: at / w,
                peak_column: at % w,
            });
            self.map_kmh.push(kmh[start]);
            start = end;
        }
        Ok(())
    }
}

/// One (configuration, speed, location) group of scenario rows.
pub struct Group<'a> {
    pub configuration: usize,
    pub speed_index: usize,
    pub location_index: usize,
    /// The speed as written, km/h.
    pub kmh: f64,
    pub elements: &'a [usize],
    /// `speed: 120 km/h, elements 22-23` (the configuration only when there are several).
    pub label: String,
    pub rows: Vec<&'a ScenarioRow>,
}

impl Group<'_> {
    /// The configuration's name for a file name, when the study has several.
    pub fn configuration_name<'c>(&self, data: &'c FigureData) -> Option<&'c str> {
        match data.configurations.as_slice() {
            [_, _, ..] => data
                .configurations
                .get(self.configuration)
                .map(String::as_str),
            _ => None,
        }
    }

    /// The damage levels of the group, ascending, each once.
    pub fn levels(&self) -> Vec<f64> {
        sorted(self.rows.iter().map(|r| r.damage_level))
    }

    /// The noise levels of the group, ascending, each once.
    pub fn noise(&self) -> Vec<f64> {
        sorted(self.rows.iter().map(|r| r.noise_level))
    }
}

/// `v` sorted (NaN last) without repeats.
pub fn sorted(v: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = v.collect();
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| a.to_bits() == b.to_bits());
    v
}

impl FigureData<'_> {
    /// The scenario rows grouped by (configuration, speed, location), in first-appearance
    /// order.
    pub fn groups(&self) -> Vec<Group<'_>> {
        let mut out: Vec<Group> = Vec::new();
        for (r, &kmh) in self.scenarios.iter().zip(&self.scenario_kmh) {
            match out.iter_mut().find(|g| {
                g.configuration == r.configuration
                    && g.speed_index == r.speed_index
                    && g.location_index == r.location_index
            }) {
                Some(g) => g.rows.push(r),
                None => out.push(Group {
                    configuration: r.configuration,
                    speed_index: r.speed_index,
                    location_index: r.location_index,
                    kmh,
                    elements: &r.damage_elements,
                    label: format!(
                        "{}{} km/h, elements {}",
                        match self.configurations.as_slice() {
                            [_, _, ..] => format!(
                                "{}: ",
                                self.configurations
                                    .get(r.configuration)
                                    .map_or("?", String::as_str)
                            ),
                            _ => String::new(),
                        },
                        super::style::number(kmh, 4),
                        crate::output::results::damage_label(&r.damage_elements)
                    ),
                    rows: vec![r],
                }),
            }
        }
        out
    }
}
