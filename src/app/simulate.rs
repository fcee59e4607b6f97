//! `driveby simulate`: one pass of the vehicle over the track and bridge (or, with
//! `--moving-force N`, a constant force crossing the bare beam) written as a Parquet or CSV
//! table of time histories.
//!
//! The model is the paper's default, overridden by `--model FILE`, then by `--speed-kmh`,
//! `--dt` and `--damage-level/--damage-elements` (the CLI damage replaces the file's).
//! Every argument is checked before anything runs; all problems are reported at once, and
//! nothing is written on any error.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use driveby::model::profile::RailProfile;
use driveby::model::temperature::ThermalLaw;
use driveby::model::{Damage, ModelParams, kmh_to_mps};
use driveby::noise::irregularity::{WavelengthBand, realise};
use driveby::noise::stream::{Purpose, slot_stream};
use driveby::output::{Column, Table, meta};
use driveby::solver::{PassRecord, SolverError};
use driveby::study::damage::zone_elements;
use driveby::study::model_spec::{load_model_file, model_to_toml};
use driveby::study::variability::spectrum;

use super::InputError;
use crate::cli::{DamageArgs, PassVariationArgs, SimulateArgs};

/// The columns of a vehicle pass, in file order.
const PASS_COLUMNS: [&str; 10] = [
    "time_s",
    "front_bogie_x_m",
    "front_bogie_acc_mps2",
    "rear_bogie_acc_mps2",
    "body_acc_mps2",
    "wheel1_acc_mps2",
    "midspan_disp_m",
    "midspan_acc_mps2",
    "wheel1_contact_force_n",
    "wheel1_profile_m",
];

/// The columns of a moving-force run (no vehicle): `front_bogie_x_m` is the force's position.
const MOVING_FORCE_COLUMNS: [&str; 4] = [
    "time_s",
    "front_bogie_x_m",
    "midspan_disp_m",
    "midspan_acc_mps2",
];

pub fn run(args: SimulateArgs) -> anyhow::Result<ExitCode> {
    let (mut model, file_damage) = load_model(args.model.as_deref())?;
    let mut problems = Vec::new();
    if let Some(v) = args.speed_kmh {
        match positive(v) {
            // 1 km/h = 1/3.6 m/s (exact by definition).
            Ok(()) => model.simulation.speed_mps = kmh_to_mps(v),
            Err(rule) => problems.push(format!("--speed-kmh: {rule}, got {v}")),
        }
    }
    if let Some(dt) = args.dt {
        match positive(dt) {
            Ok(()) => model.simulation.dt_s = dt,
            Err(rule) => problems.push(format!("--dt: {rule}, got {dt}")),
        }
    }
    if let Some(f) = args.moving_force
        && let Err(rule) = positive(f)
    {
        problems.push(format!(
            "--moving-force: {rule} (the magnitude of a downward force, N), got {f}"
        ));
    }
    let mut damage = resolve_damage(
        &args.damage,
        file_damage,
        model.bridge.elements,
        &mut problems,
    );
    damage.dead_load_sag |= args.dead_load_sag;
    if args.dead_load_sag && args.moving_force.is_some() {
        problems.push(
            "--dead-load-sag: a moving force crosses the bare beam, which has no rail".into(),
        );
    }
    let profile = pass_variation(&args.variation, &mut model, &mut problems);
    if args.moving_force.is_some() {
        let v = &args.variation;
        for (flag, set) in [
            ("--track-profile", v.track_profile.is_some()),
            ("--payload-kg", v.payload_kg.is_some()),
            ("--cars", v.cars.is_some()),
        ] {
            if set {
                problems.push(format!(
                    "{flag}: a moving force crosses the bare beam, which has no vehicle or rail"
                ));
            }
        }
    }
    match args.out.extension().and_then(|e| e.to_str()) {
        Some("parquet" | "csv") => {}
        _ => problems.push(format!(
            "--out: must end in .parquet or .csv, got {}",
            args.out.display()
        )),
    }
    if let Some(m) = &args.model
        && super::same_file(m, &args.out)
    {
        problems.push(format!(
            "--out {}: is the model file (--model {}); give another path",
            args.out.display(),
            m.display()
        ));
    }
    // Refused before any work when it would run for hours or exhaust memory.
    if problems.is_empty() {
        problems.extend(driveby::study::limits::check_pass(
            &model,
            &args.limits.limits(),
        ));
    }
    if !problems.is_empty() {
        return Err(InputError(problems.join("\n")).into());
    }

    let record = match args.moving_force {
        Some(force_n) => driveby::solver::simulate_moving_force(&model, &damage, force_n),
        None => driveby::solver::simulate_pass_over(&model, &damage, &profile()),
    }
    .map_err(solver_error)?;
    for w in &record.warnings {
        eprintln!("warning: {w}");
    }

    let v = &args.variation;
    let variation = serde_json::json!({
        "track_profile": v.track_profile,
        "profile_seed": v.track_profile.as_ref().map(|_| v.profile_seed),
        "profile_band_m": v.track_profile.as_ref().map(|_| v.profile_band_m.clone().unwrap_or(vec![1.0, 100.0])),
        "temperature_c": v.temperature_c,
        "payload_kg": v.payload_kg,
        "cars": model.train.cars,
    });
    let table = pass_table(&record, &model, &damage, args.moving_force)
        .meta(meta::PASS_VARIATION, variation.to_string());
    // The solver stops on a non-finite state; this catches anything derived after it.
    if let Some((column, row, value)) = table.first_non_finite() {
        anyhow::bail!(
            "{column} is {value} at row {row} (t = {} s): nothing was written",
            record.time_s.get(row).copied().unwrap_or(f64::NAN)
        );
    }
    table
        .write(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    Ok(ExitCode::SUCCESS)
}

/// Applies `--temperature-c`, `--payload-kg` and `--cars` to `model` (growing the track
/// margins to what the train needs, as a study does) and checks `--track-profile`; returns the
/// profile to ride over, realised once the model is final (its extent is the track's).
/// Problems are appended to `problems`.
fn pass_variation(
    args: &PassVariationArgs,
    model: &mut ModelParams,
    problems: &mut Vec<String>,
) -> impl FnOnce() -> RailProfile + use<> {
    if let Some(t) = args.temperature_c {
        let law = ThermalLaw::default();
        if t.is_finite() && law.is_usable_at(t) {
            model.bridge.youngs_modulus_pa *= law.modulus_factor(t);
        } else {
            problems.push(format!(
                "--temperature-c: must be finite and leave E(T) ≥ 0.1·E (T < {:.0} °C), got {t}",
                law.reference_c + 0.9 / -law.coefficient_per_c
            ));
        }
    }
    if let Some(m) = args.payload_kg {
        if m.is_finite() && m >= 0.0 {
            model.vehicle.body_mass_kg += m;
        } else {
            problems.push(format!(
                "--payload-kg: must be a finite number ≥ 0, got {m}"
            ));
        }
    }
    if let Some(n) = args.cars {
        if n >= 1 {
            model.train.cars = n;
        } else {
            // The model file's `[train] cars` rule.
            problems.push(format!("--cars: must be an integer ≥ 1, got {n}"));
        }
    }
    let (before, after) = model.required_margins_m(model.simulation.speed_mps);
    let track = &mut model.track;
    track.margin_before_m = track.margin_before_m.max(before.ceil());
    track.margin_after_m = track.margin_after_m.max(after.ceil());

    let band = match args.profile_band_m.as_deref() {
        Some(&[min_m, max_m]) => WavelengthBand { min_m, max_m },
        _ => WavelengthBand::default(),
    };
    let spectrum = args.track_profile.as_ref().and_then(|name| {
        let checked = spectrum(name, Path::new(".")).and_then(|s| {
            s.check()
                .and(s.check_band(&band))
                .map(|()| s)
                .map_err(|e| e.to_string())
        });
        checked
            .map_err(|rule| problems.push(format!("--track-profile: {rule}, got {name}")))
            .ok()
    });
    let extent = (
        -model.track.margin_before_m - 1.0,
        model.span_m() + model.track.margin_after_m + 1.0,
    );
    let seed = args.profile_seed;
    move || match spectrum {
        // Realisation 0 of a study with this seed: the same stream (noise::stream).
        Some(s) => realise(
            &s,
            &band,
            extent.0,
            extent.1,
            1.0,
            &mut slot_stream(seed, Purpose::TrackProfile, 0, 0),
        ),
        None => RailProfile::level(),
    }
}

/// The paper's model, or a model file's (with its damage, if any).
pub(crate) fn load_model(path: Option<&Path>) -> anyhow::Result<(ModelParams, Option<Damage>)> {
    match path {
        Some(p) => Ok(load_model_file(p)?),
        None => Ok((ModelParams::default(), None)),
    }
}

/// `Ok` for a finite number > 0.
pub(crate) fn positive(v: f64) -> Result<(), &'static str> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err("must be a finite number > 0")
    }
}

/// The damage to simulate: the CLI's (checked, appended to `problems` when invalid), else the
/// model file's, else none. The CLI damage replaces the file's.
pub(crate) fn resolve_damage(
    args: &DamageArgs,
    file_damage: Option<Damage>,
    bridge_elements: usize,
    problems: &mut Vec<String>,
) -> Damage {
    let (Some(level), Some(elements)) = (args.damage_level, args.damage_elements.as_ref()) else {
        return file_damage.unwrap_or_default();
    };
    if !(level.is_finite() && (0.0..1.0).contains(&level)) {
        problems.push(format!("--damage-level: must be in [0, 1), got {level}"));
    }
    // The damage-zone rule of model and study files (study::damage).
    let written: Vec<i64> = elements.iter().map(|&e| e as i64).collect();
    match zone_elements(&written, bridge_elements) {
        Ok(zone) => Damage::single(level, &zone),
        Err(zone_problems) => {
            for p in zone_problems {
                problems.push(format!("--damage-elements: {}, got {}", p.rule(), p.got()));
            }
            Damage::none()
        }
    }
}

/// A solver failure: a model the solver rejects is invalid input (exit 1); a non-finite state
/// (naming the step and time) is a runtime failure (exit 2).
pub(crate) fn solver_error(e: SolverError) -> anyhow::Error {
    match e {
        SolverError::InvalidModel(_) => {
            InputError(format!("the model cannot be solved: {e}")).into()
        }
        other => anyhow::Error::new(other).context("the simulation failed"),
    }
}

/// The record as a table, with the model, dt, damage, speed and crate version as metadata.
fn pass_table(
    record: &PassRecord,
    model: &ModelParams,
    damage: &Damage,
    moving_force: Option<f64>,
) -> Table {
    let names: &[&str] = if moving_force.is_some() {
        &MOVING_FORCE_COLUMNS
    } else {
        &PASS_COLUMNS
    };
    let mut table = Table::new();
    for &name in names {
        let data = match name {
            "time_s" => &record.time_s,
            "front_bogie_x_m" => &record.front_bogie_x_m,
            "front_bogie_acc_mps2" => &record.front_bogie_acc_mps2,
            "rear_bogie_acc_mps2" => &record.rear_bogie_acc_mps2,
            "body_acc_mps2" => &record.body_acc_mps2,
            "wheel1_acc_mps2" => &record.wheel_acc_mps2[0],
            "midspan_disp_m" => &record.midspan_disp_m,
            "midspan_acc_mps2" => &record.midspan_acc_mps2,
            "wheel1_contact_force_n" => &record.contact_force_n[0],
            "wheel1_profile_m" => &record.wheel1_profile_m,
            other => unreachable!("column {other} has no data"),
        };
        table = table.with(name, Column::F64(data.clone()));
    }
    let zones: Vec<serde_json::Value> = damage
        .zones
        .iter()
        .map(|z| serde_json::json!({ "level": z.level, "elements": z.elements }))
        .collect();
    // Displacements are measured from the dead-load state (solver::pass), unless the
    // structure's own weight was applied.
    let reference = if model.simulation.structure_self_weight {
        "undeformed (structure_self_weight: the pass starts in the structure's self-weight sag)"
    } else {
        "dead_load_state"
    };
    table = table
        .meta(meta::VERSION, driveby::VERSION)
        .meta(
            meta::MODE,
            if moving_force.is_some() {
                "moving_force"
            } else {
                "pass"
            },
        )
        .meta(meta::MODEL, model_to_toml(model, Some(damage)))
        .meta(meta::DT_S, format!("{:?}", record.dt_s))
        .meta(meta::SPEED_MPS, format!("{:?}", model.simulation.speed_mps))
        .meta(
            meta::DAMAGE,
            serde_json::json!({ "zones": zones, "dead_load_sag": damage.dead_load_sag })
                .to_string(),
        )
        .meta(meta::DISPLACEMENT_REFERENCE, reference);
    if let Some(f) = moving_force {
        table = table.meta(meta::MOVING_FORCE_N, format!("{f:?}"));
    }
    table
}
