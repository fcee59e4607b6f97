//! The model file: the TOML schema shared by `--model FILE` (`driveby simulate`, `driveby
//! modes`) and a study's model sections, read into [`ModelParams`] (and a [`Damage`]).
//!
//! A model file has up to six sections, every one optional, every field optional (a missing
//! field keeps the paper's default from [`crate::model::params`]). Field names are the Rust
//! field names of [`ModelParams`]:
//!
//! ```toml
//! [vehicle]            # VehicleParams (paper Table 1)
//! body_mass_kg = 59364.2
//! [track]              # TrackParams (paper Table 2, per-rail values already doubled)
//! margin_before_m = 40.0
//! [bridge]             # BridgeParams (paper Table 3)
//! elements = 74
//! damping_ratio = 0.01
//! [simulation]         # SimulationParams
//! dt_s = 0.00125
//! speed_kmh = 120.0    # or speed_mps = 33.333; giving both is an error
//! [train]              # TrainParams
//! cars = 1
//! [damage]             # optional: one zone of depth loss
//! level = 0.1          # α in [0, 1): I becomes I·(1 − α)³
//! elements = [22, 23]  # 1-based, in 1..=bridge.elements
//! dead_load_sag = false # the damage's extra dead-load sag as a rail profile
//! ```
//!
//! **The schema is written once**: one declarative table per section (`VEHICLE`, `TRACK`,
//! `BRIDGE`, `SIMULATION`, `TRAIN`, `DAMAGE` below), each entry the field's name (= the Rust field,
//! written by the `number!`/`count!`/`flag!` macros from its path), its kind (TOML type and
//! rule) and its accessors. The tables drive reading, the unknown-key hints, the rules and
//! [`model_to_toml`] (`study::fields` is the engine). Adding a parameter is one entry.
//!
//! Every problem is collected at once (STYLE.md §D), each as
//! `path:line:col: section.field: rule, got value`: unknown sections and fields (with a "did
//! you mean"), wrong types, and the rules:
//! - masses, inertias, stiffnesses, lengths, moduli, `dt_s`, speed: finite and > 0;
//! - dampings, `approach_m`, `free_vibration_s`, `overhang_m`, `gravity_mps2`: finite, ≥ 0;
//! - `bridge.damping_ratio` ∈ [0, 1); `bridge.elements` an integer ≥ 2;
//! - `vehicle.bogie_spacing_m` > `vehicle.axle_spacing_m` (the wheels stay in order);
//! - Newmark: only **unconditionally stable** schemes are accepted, γ ≥ ½ and 2β ≥ γ
//!   (Hughes, *The Finite Element Method*, 2000, §9.1.1, Table 9.1.1). The track's rail
//!   elements have natural frequencies of tens of kHz, far above 1/dt, so a conditionally
//!   stable scheme (e.g. linear acceleration, β = 1/6) would diverge at any usable dt;
//! - `damage.level` ∈ [0, 1); `damage.elements` the damage-zone rule of [`super::damage`]
//!   (non-empty, each in 1..=`bridge.elements` — the resolved value, after this file's
//!   `[bridge]` —, none repeated); `level` and `elements` come together.
//!
//! A TOML syntax error is reported alone, with toml's own message.
//!
//! [`model_to_toml`] writes a model back as a model file (recorded in output metadata); reading
//! that text gives the same [`ModelParams`] and [`Damage`] back.

use std::path::Path;

use toml::de::DeTable;

use super::diag::{Diagnostics, StudyErrors};
use super::fields::{self, Field, Kind, Others, Rule, Section, Value, Written};
use crate::model::{BearingSleepers, Damage, DamageZone, ModelParams, kmh_to_mps};

/// What the sections of a model file fill: the model, and the parts of the `[damage]` zone.
#[derive(Debug, Clone, Default, PartialEq)]
struct Draft {
    model: ModelParams,
    damage_level: Option<f64>,
    damage_elements: Option<Vec<usize>>,
    damage_dead_load_sag: Option<bool>,
    /// `bridge.span_m`: the elements are derived from it (`bridge_rules`).
    span_m: Option<f64>,
}

/// A numeric field `section.name` of [`ModelParams`] with its [`Rule`].
macro_rules! number {
    ($section:ident . $name:ident, $rule:expr) => {
        Field {
            name: stringify!($name),
            kind: Kind::Number($rule),
            set: |t: &mut Draft, v| t.model.$section.$name = v.number(),
            get: Some(|t: &Draft| Some(Value::Number(t.model.$section.$name))),
        }
    };
}

/// A count field `section.name` (a `usize`) of at least `min`.
macro_rules! count {
    ($section:ident . $name:ident, $min:expr, $rule:expr) => {
        Field {
            name: stringify!($name),
            kind: Kind::Integer {
                min: $min,
                rule: $rule,
            },
            set: |t: &mut Draft, v| t.model.$section.$name = v.integer() as usize,
            get: Some(|t: &Draft| Some(Value::Integer(t.model.$section.$name as i64))),
        }
    };
}

/// A `true`/`false` field `section.name`.
macro_rules! flag {
    ($section:ident . $name:ident) => {
        Field {
            name: stringify!($name),
            kind: Kind::Flag,
            set: |t: &mut Draft, v| t.model.$section.$name = v.flag(),
            get: Some(|t: &Draft| Some(Value::Flag(t.model.$section.$name))),
        }
    };
}

/// A string-valued field `section.name` holding a [`fields::Named`] enum `Type` (e.g. a
/// choice of where the sleepers over the bearings sit).
macro_rules! choice {
    ($section:ident . $name:ident, $ty:ty) => {
        Field {
            name: stringify!($name),
            kind: Kind::Choice(|| {
                <$ty as fields::Named>::all()
                    .iter()
                    .map(fields::Named::name)
                    .collect()
            }),
            set: |t: &mut Draft, v| {
                t.model.$section.$name = <$ty as fields::Named>::all()[v.choice()]
            },
            get: Some(|t: &Draft| {
                <$ty as fields::Named>::all()
                    .iter()
                    .position(|x| *x == t.model.$section.$name)
                    .map(Value::Choice)
            }),
        }
    };
}

use Rule::{Fraction, NonNegative, Positive};

impl fields::Named for BearingSleepers {
    fn all() -> &'static [Self] {
        &[BearingSleepers::Bridge, BearingSleepers::Ballast]
    }
    fn name(&self) -> &'static str {
        match self {
            Self::Bridge => "bridge",
            Self::Ballast => "ballast",
        }
    }
}

/// `[vehicle]`: [`crate::model::VehicleParams`] (paper Table 1).
const VEHICLE: Section<Draft> = Section {
    name: "vehicle",
    fields: &[
        number!(vehicle.wheel_mass_kg, Positive),
        number!(vehicle.bogie_mass_kg, Positive),
        number!(vehicle.bogie_inertia_kgm2, Positive),
        number!(vehicle.body_mass_kg, Positive),
        number!(vehicle.body_inertia_kgm2, Positive),
        number!(vehicle.primary_stiffness_npm, Positive),
        number!(vehicle.primary_damping_nspm, NonNegative),
        number!(vehicle.secondary_stiffness_npm, Positive),
        number!(vehicle.secondary_damping_nspm, NonNegative),
        number!(vehicle.bogie_spacing_m, Positive),
        number!(vehicle.axle_spacing_m, Positive),
        number!(vehicle.overhang_m, NonNegative),
    ],
    check: vehicle_rules,
};

/// `[track]`: [`crate::model::TrackParams`] (paper Table 2).
const TRACK: Section<Draft> = Section {
    name: "track",
    fields: &[
        number!(track.rail_youngs_modulus_pa, Positive),
        number!(track.rail_second_moment_m4, Positive),
        number!(track.rail_mass_per_length_kgpm, Positive),
        number!(track.pad_stiffness_npm, Positive),
        number!(track.pad_damping_nspm, NonNegative),
        number!(track.sleeper_mass_kg, Positive),
        number!(track.sleeper_spacing_m, Positive),
        number!(track.ballast_stiffness_npm, Positive),
        number!(track.ballast_damping_nspm, NonNegative),
        number!(track.ballast_mass_kg, Positive),
        number!(track.subballast_stiffness_npm, Positive),
        number!(track.subballast_damping_nspm, NonNegative),
        number!(track.beam_pad_stiffness_npm, Positive),
        number!(track.beam_pad_damping_nspm, NonNegative),
        number!(track.margin_before_m, Positive),
        number!(track.margin_after_m, Positive),
        choice!(track.bearing_sleepers, BearingSleepers),
    ],
    check: no_rules,
};

/// `[bridge]`: [`crate::model::BridgeParams`] (paper Table 3).
const BRIDGE: Section<Draft> = Section {
    name: "bridge",
    fields: &[
        number!(bridge.youngs_modulus_pa, Positive),
        number!(bridge.second_moment_m4, Positive),
        number!(bridge.mass_per_length_kgpm, Positive),
        // Two elements at least: the midspan must be a node (the solver's rule).
        count!(bridge.elements, 2, "must be an integer ≥ 2"),
        Field {
            name: "span_m",
            kind: Kind::Number(Positive),
            // The span sets the elements (`bridge_rules`); written back as elements.
            set: |t, v| t.span_m = Some(v.number()),
            get: None,
        },
        number!(bridge.damping_ratio, Fraction),
    ],
    check: bridge_rules,
};

/// `bridge.span_m`: the bridge is `elements` elements of half a sleeper spacing
/// (`track.sleeper_spacing_m / 2`), so a span sets the elements when it is a whole number
/// of them (within 10⁻⁶), and is refused with the spans nearest to it otherwise; it may
/// not be given with `bridge.elements`.
fn bridge_rules(t: &mut Draft, written: &Written, diag: &mut Diagnostics) {
    let Some(span) = t.span_m else {
        return;
    };
    let at = written.span("bridge", "span_m").unwrap_or(0..0);
    let got = diag.written(at.clone());
    if written.span("bridge", "elements").is_some() {
        diag.at(
            at,
            "bridge.span_m",
            "give bridge.span_m or bridge.elements, not both (the span is elements × \
             track.sleeper_spacing_m / 2)",
            got,
        );
        return;
    }
    let le = t.model.element_length_m();
    let n = span / le;
    let whole = n.round();
    if (n - whole).abs() <= 1e-6 * n.max(1.0) && (2.0..=1e9).contains(&whole) {
        t.model.bridge.elements = whole as usize;
        return;
    }
    let tidy = |v: f64| (v * 1e9).round() / 1e9;
    let (below, above) = (n.floor().max(2.0), n.ceil().max(2.0));
    diag.at(
        at,
        "bridge.span_m",
        &format!(
            "must be a whole number (≥ 2) of elements of track.sleeper_spacing_m / 2 = {} m \
             ({} m is {} elements): use {} m or {} m, or change track.sleeper_spacing_m",
            tidy(le),
            tidy(span),
            (n * 1e3).round() / 1e3,
            tidy(below * le),
            tidy(above * le)
        ),
        got,
    );
}

/// `[simulation]`: [`crate::model::SimulationParams`]; the speed may be given in km/h.
const SIMULATION: Section<Draft> = Section {
    name: "simulation",
    fields: &[
        number!(simulation.dt_s, Positive),
        number!(simulation.speed_mps, Positive),
        Field {
            name: "speed_kmh",
            kind: Kind::Number(Positive),
            // 1 km/h = 1/3.6 m/s (exact by definition); written back as speed_mps.
            set: |t, v| t.model.simulation.speed_mps = kmh_to_mps(v.number()),
            get: None,
        },
        number!(simulation.approach_m, NonNegative),
        number!(simulation.free_vibration_s, NonNegative),
        // Newmark (1959); unconditional stability iff γ ≥ ½ and 2β ≥ γ (Hughes 2000, §9.1.1).
        number!(
            simulation.newmark_gamma,
            Rule::AtLeast(
                0.5,
                "must be ≥ 1/2 (unconditionally stable Newmark: γ ≥ 1/2, 2β ≥ γ)"
            )
        ),
        number!(simulation.newmark_beta, Rule::Finite),
        flag!(simulation.convective_terms),
        flag!(simulation.gravity),
        number!(simulation.gravity_mps2, NonNegative),
        flag!(simulation.structure_self_weight),
    ],
    check: simulation_rules,
};

/// `[train]`: [`crate::model::TrainParams`], a train of identical cars.
const TRAIN: Section<Draft> = Section {
    name: "train",
    fields: &[count!(train.cars, 1, "must be an integer ≥ 1")],
    check: no_rules,
};

/// `[damage]` of a model file: one zone of depth loss `level` over `elements` (1-based). (A
/// study's `[damage]` is its grid, `study::spec`.)
const DAMAGE: Section<Draft> = Section {
    name: "damage",
    fields: &[
        Field {
            name: "level",
            kind: Kind::Number(Fraction),
            set: |t, v| t.damage_level = Some(v.number()),
            get: Some(|t| t.damage_level.map(Value::Number)),
        },
        Field {
            name: "elements",
            kind: Kind::Elements(|t| t.model.bridge.elements),
            set: |t, v| t.damage_elements = Some(v.elements()),
            get: Some(|t| t.damage_elements.clone().map(Value::Elements)),
        },
        // The damage arose after the track was levelled: its extra dead-load sag is a rail
        // profile (solver::dead_load).
        Field {
            name: "dead_load_sag",
            kind: Kind::Flag,
            set: |t, v| t.damage_dead_load_sag = Some(v.flag()),
            get: Some(|t| t.damage_dead_load_sag.map(Value::Flag)),
        },
    ],
    check: damage_rules,
};

/// Every section of a model file, in reading order (`[damage]` checks its elements against
/// the resolved `bridge.elements`).
const MODEL_FILE: [Section<Draft>; 6] = [VEHICLE, TRACK, BRIDGE, SIMULATION, TRAIN, DAMAGE];

/// The model sections of a study file (its `[damage]` is the grid's own).
const STUDY_SECTIONS: [Section<Draft>; 5] = [VEHICLE, TRACK, BRIDGE, SIMULATION, TRAIN];

fn no_rules(_: &mut Draft, _: &Written, _: &mut Diagnostics) {}

/// The wheel order x₁ > x₂ > x₃ > x₄ needs the bogies further apart than their axles.
fn vehicle_rules(t: &mut Draft, written: &Written, diag: &mut Diagnostics) {
    let v = &t.model.vehicle;
    if v.bogie_spacing_m <= v.axle_spacing_m {
        let span = written
            .span("vehicle", "bogie_spacing_m")
            .or_else(|| written.span("vehicle", "axle_spacing_m"))
            .unwrap_or(0..0);
        diag.at(
            span,
            "vehicle.bogie_spacing_m",
            "must exceed vehicle.axle_spacing_m (the wheels must stay in order)",
            format!("{} ≤ {}", v.bogie_spacing_m, v.axle_spacing_m),
        );
    }
}

/// One speed, and a Newmark β that keeps the scheme unconditionally stable (2β ≥ γ).
fn simulation_rules(t: &mut Draft, written: &Written, diag: &mut Diagnostics) {
    let s = &t.model.simulation;
    if let (Some(_), Some(kmh)) = (
        written.span("simulation", "speed_mps"),
        written.span("simulation", "speed_kmh"),
    ) {
        let got = diag.written(kmh.clone());
        diag.at(
            kmh,
            "simulation.speed_kmh",
            "give either simulation.speed_mps or simulation.speed_kmh, not both",
            got,
        );
    }
    if 2.0 * s.newmark_beta < s.newmark_gamma {
        match written.span("simulation", "newmark_beta") {
            Some(span) => diag.at(
                span,
                "simulation.newmark_beta",
                "must be ≥ γ/2 (unconditionally stable Newmark: γ ≥ 1/2, 2β ≥ γ)",
                s.newmark_beta,
            ),
            None => diag.at(
                written.span("simulation", "newmark_gamma").unwrap_or(0..0),
                "simulation.newmark_gamma",
                "needs simulation.newmark_beta ≥ γ/2 (unconditionally stable Newmark)",
                format!("γ = {}, β = {}", s.newmark_gamma, s.newmark_beta),
            ),
        }
    }
}

/// `level` and `elements` come together.
fn damage_rules(_: &mut Draft, written: &Written, diag: &mut Diagnostics) {
    match (
        written.span("damage", "level"),
        written.span("damage", "elements"),
    ) {
        (None, Some(e)) => diag.at(
            e,
            "damage.level",
            "is required with damage.elements",
            "nothing",
        ),
        (Some(l), None) => diag.at(
            l,
            "damage.elements",
            "is required with damage.level",
            "nothing",
        ),
        _ => {}
    }
}

/// Reads and validates a model file.
///
/// Returns the paper's defaults overridden by the file, and the file's damage (`None` when it
/// has no `[damage]` section).
///
/// # Errors
/// Every problem found (a missing or unreadable file is one problem naming the path).
pub fn load_model_file(path: &Path) -> Result<(ModelParams, Option<Damage>), StudyErrors> {
    match super::validate::read_input_file(path, "model file") {
        Ok(src) => load_model_str(&src, path),
        Err(rule) => {
            let mut diag = Diagnostics::new(path, "");
            diag.whole("", &rule, "");
            Err(diag.finish(()).unwrap_err())
        }
    }
}

/// Parses and validates the text of a model file; `path` is only used in messages.
///
/// # Errors
/// Every problem found: a TOML syntax error (toml's message), or every unknown section or
/// field, wrong type and broken rule at once.
pub fn load_model_str(
    src: &str,
    path: &Path,
) -> Result<(ModelParams, Option<Damage>), StudyErrors> {
    let mut diag = Diagnostics::new(path, src);
    let root = match DeTable::parse(src) {
        Ok(t) => t,
        Err(e) => {
            diag.toml(&e);
            return Err(diag.finish(()).unwrap_err());
        }
    };
    let mut draft = Draft::default();
    let written = fields::read(
        root.get_ref(),
        &MODEL_FILE,
        &mut draft,
        &mut diag,
        Others::Report("a model file"),
    );
    let damage = written.has_section("damage").then(|| Damage {
        zones: vec![DamageZone {
            level: draft.damage_level.unwrap_or(0.0),
            elements: draft.damage_elements.unwrap_or_default(),
        }],
        dead_load_sag: draft.damage_dead_load_sag.unwrap_or(false),
    });
    diag.finish_sorted((draft.model, damage))
}

/// The model sections (`[vehicle]`, `[track]`, `[bridge]`, `[simulation]`) of a parsed study
/// file: the paper's model with their overrides, every problem recorded in `diag`, and what
/// was written where (a study checks its speeds against `simulation.speed_*`). The study's
/// other keys are left to its own schema.
pub fn read_study_sections(root: &DeTable<'_>, diag: &mut Diagnostics) -> (ModelParams, Written) {
    let mut draft = Draft::default();
    let written = fields::read(root, &STUDY_SECTIONS, &mut draft, diag, Others::Ignore);
    (draft.model, written)
}

/// A model (and its damage, if one zone) as the text of a model file that
/// [`load_model_str`] reads back to the same values (f64 written shortest-round-trip). A
/// damage of several zones does not fit one `[damage]` section and is left out.
pub fn model_to_toml(model: &ModelParams, damage: Option<&Damage>) -> String {
    let zone = damage.and_then(|d| match d.zones.as_slice() {
        [z] => Some(z),
        _ => None,
    });
    let draft = Draft {
        model: model.clone(),
        damage_level: zone.map(|z| z.level),
        damage_elements: zone.map(|z| z.elements.clone()),
        damage_dead_load_sag: zone.and(damage.map(|d| d.dead_load_sag)),
        span_m: None,
    };
    fields::write(&MODEL_FILE, &draft)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(src: &str) -> Result<(ModelParams, Option<Damage>), StudyErrors> {
        load_model_str(src, Path::new("m.toml"))
    }

    fn messages(src: &str) -> Vec<String> {
        load(src)
            .expect_err("expected problems")
            .problems
            .iter()
            .map(ToString::to_string)
            .collect()
    }

    #[test]
    fn empty_file_is_the_paper_model() {
        let (m, d) = load("").unwrap();
        assert_eq!(m, ModelParams::default());
        assert_eq!(d, None);
    }

    #[test]
    fn overrides_apply_and_integers_are_accepted_for_floats() {
        let src = "[vehicle]\nbody_mass_kg = 50000\n[bridge]\nelements = 80\ndamping_ratio = 0.02\n\
                   [simulation]\ndt_s = 0.0005\nspeed_kmh = 90.0\nconvective_terms = false\n\
                   [damage]\nlevel = 0.2\nelements = [22, 80]\n";
        let (m, d) = load(src).unwrap();
        assert_eq!(m.vehicle.body_mass_kg, 50000.0);
        assert_eq!(m.bridge.elements, 80);
        assert_eq!(m.bridge.damping_ratio, 0.02);
        assert_eq!(m.simulation.dt_s, 0.0005);
        assert!(
            (m.simulation.speed_mps - 25.0).abs() < 1e-12,
            "{}",
            m.simulation.speed_mps
        );
        assert!(!m.simulation.convective_terms);
        assert_eq!(d, Some(Damage::single(0.2, &[22, 80])));
    }

    #[test]
    fn unknown_fields_and_wrong_types_are_all_reported_with_location() {
        let src = "[vehicle]\nwheel_mas_kg = 1.0\nbody_mass_kg = \"heavy\"\n[bridge]\n\
                   elements = 74.5\n[trak]\nx = 1\n";
        let m = messages(src);
        assert_eq!(m.len(), 4, "{m:#?}");
        assert_eq!(
            m[0],
            "m.toml:2:1: vehicle.wheel_mas_kg: unknown field (did you mean `wheel_mass_kg`?), got 1.0"
        );
        assert_eq!(
            m[1],
            "m.toml:3:16: vehicle.body_mass_kg: must be a number, got string \"heavy\""
        );
        assert_eq!(
            m[2],
            "m.toml:5:12: bridge.elements: must be an integer, got float 74.5"
        );
        assert!(
            m[3].starts_with("m.toml:6:2: trak: unknown section (did you mean `track`?)"),
            "{}",
            m[3]
        );
    }

    #[test]
    fn every_rule_violation_is_reported_at_once() {
        let src = "[vehicle]\nwheel_mass_kg = -1.0\nprimary_damping_nspm = -5\n\
                   [track]\nsleeper_spacing_m = 0\n\
                   [bridge]\nelements = 0\ndamping_ratio = 1.0\n\
                   [simulation]\ndt_s = 0.0\nspeed_mps = -3\nnewmark_gamma = 0.4\n\
                   [damage]\nlevel = 1.0\nelements = [0, 22, 75]\n";
        let m = messages(src);
        let expect = [
            "m.toml:2:17: vehicle.wheel_mass_kg: must be positive (> 0), got -1",
            "m.toml:3:24: vehicle.primary_damping_nspm: must not be negative (≥ 0), got -5",
            "m.toml:5:21: track.sleeper_spacing_m: must be positive (> 0), got 0",
            "m.toml:7:12: bridge.elements: must be an integer ≥ 2, got 0",
            "m.toml:8:17: bridge.damping_ratio: must be in [0, 1), got 1",
            "m.toml:10:8: simulation.dt_s: must be positive (> 0), got 0",
            "m.toml:11:13: simulation.speed_mps: must be positive (> 0), got -3",
            "m.toml:12:17: simulation.newmark_gamma: must be ≥ 1/2",
            "m.toml:14:9: damage.level: must be in [0, 1), got 1",
            "m.toml:15:13: damage.elements: each element must be in 1..=74 (bridge.elements), got 0",
            "m.toml:15:20: damage.elements: each element must be in 1..=74 (bridge.elements), got 75",
        ];
        assert_eq!(m.len(), expect.len(), "{m:#?}");
        for (i, (got, want)) in m.iter().zip(expect).enumerate() {
            assert!(
                got.starts_with(want),
                "problem {i}: got {got:?}, expected prefix {want:?}"
            );
        }
    }

    #[test]
    fn shape_and_rule_problems_are_reported_together() {
        let src = "[vehicle]\nbody_mas_kg = 1.0\nwheel_mass_kg = -2.0\n\
                   [simulation]\ndt_s = \"fast\"\nspeed_kmh = 0\n";
        let m = messages(src);
        let expect = [
            "m.toml:2:1: vehicle.body_mas_kg: unknown field (did you mean `body_mass_kg`?), got 1.0",
            "m.toml:3:17: vehicle.wheel_mass_kg: must be positive (> 0), got -2",
            "m.toml:5:8: simulation.dt_s: must be a number, got string \"fast\"",
            "m.toml:6:13: simulation.speed_kmh: must be positive (> 0), got 0",
        ];
        assert_eq!(m, expect);
    }

    #[test]
    fn speed_in_both_units_is_an_error() {
        let m = messages("[simulation]\nspeed_mps = 30.0\nspeed_kmh = 108.0\n");
        assert_eq!(m.len(), 1);
        assert!(
            m[0].starts_with("m.toml:3:13: simulation.speed_kmh: give either"),
            "{}",
            m[0]
        );
    }

    #[test]
    fn newmark_accepts_unconditionally_stable_schemes_only() {
        // Newmark (1959) linear acceleration (γ = ½, β = 1/6) is only conditionally stable.
        let m = messages("[simulation]\nnewmark_beta = 0.1666666\n");
        assert!(
            m[0].contains("simulation.newmark_beta: must be ≥ γ/2"),
            "{}",
            m[0]
        );
        // γ = 0.6 with β = (γ + ½)²/4 = 0.3025: dissipative and unconditionally stable.
        let (p, _) = load("[simulation]\nnewmark_gamma = 0.6\nnewmark_beta = 0.3025\n").unwrap();
        assert_eq!(
            (p.simulation.newmark_gamma, p.simulation.newmark_beta),
            (0.6, 0.3025)
        );
        // γ raised without β: the default β = ¼ no longer satisfies 2β ≥ γ.
        let m = messages("[simulation]\nnewmark_gamma = 0.7\n");
        assert!(m[0].contains("needs simulation.newmark_beta"), "{}", m[0]);
    }

    #[test]
    fn damage_elements_follow_the_resolved_element_count() {
        let m = messages("[bridge]\nelements = 20\n[damage]\nlevel = 0.1\nelements = [21]\n");
        assert!(m[0].contains("1..=20"), "{}", m[0]);
        let m = messages("[damage]\nlevel = 0.1\n");
        assert!(m[0].contains("damage.elements: is required"), "{}", m[0]);
    }

    #[test]
    fn syntax_error_keeps_toml_message_and_location() {
        let m = messages("[bridge]\nelements = = 3\n");
        assert_eq!(m.len(), 1);
        assert!(m[0].starts_with("m.toml:2:"), "{}", m[0]);
    }

    #[test]
    fn non_finite_values_are_rejected() {
        let m = messages("[bridge]\nyoungs_modulus_pa = inf\n[vehicle]\nbody_mass_kg = nan\n");
        assert_eq!(m.len(), 2, "{m:#?}");
        assert!(
            m.iter().all(|s| s.contains("must be a finite number")),
            "{m:#?}"
        );
    }

    #[test]
    fn model_to_toml_round_trips() {
        let mut m = ModelParams::default();
        m.vehicle.body_mass_kg = 12345.678;
        m.track.margin_after_m = 55.5;
        m.bridge.elements = 60;
        m.simulation.speed_mps = 100.0 / 3.6;
        m.simulation.gravity = false;
        m.simulation.structure_self_weight = true;
        m.track.bearing_sleepers = BearingSleepers::Ballast;
        m.train.cars = 3;
        let mut d = Damage::single(0.3, &[5, 6]);
        d.dead_load_sag = true;
        let text = model_to_toml(&m, Some(&d));
        let (back, dback) = load(&text).unwrap();
        assert_eq!(back, m, "{text}");
        assert_eq!(dback, Some(d));
    }

    #[test]
    fn physics_options_are_read_and_checked() {
        let (m, d) = load(
            "[track]\nbearing_sleepers = \"ballast\"\n[simulation]\nstructure_self_weight = \
             true\n[train]\ncars = 2\n[damage]\nlevel = 0.1\nelements = [22, 23]\n\
             dead_load_sag = true\n",
        )
        .unwrap();
        assert_eq!(m.track.bearing_sleepers, BearingSleepers::Ballast);
        assert!(m.simulation.structure_self_weight);
        assert_eq!(m.train.cars, 2);
        assert!(d.unwrap().dead_load_sag);
        // The defaults: sleepers over the bearings on the bridge, a level rail, one car.
        let (m, _) = load("").unwrap();
        assert_eq!(m.track.bearing_sleepers, BearingSleepers::Bridge);
        assert!(!m.simulation.structure_self_weight);
        assert_eq!(m.train.cars, 1);
        let msgs = messages(
            "[track]\nbearing_sleepers = \"rails\"\n[train]\ncars = 0\n[damage]\n\
             level = 0.1\nelements = [2]\ndead_load_sag = 1\n",
        );
        let all = msgs.join("\n");
        for needle in [
            "m.toml:2:20: track.bearing_sleepers",
            "must be one of \"bridge\", \"ballast\", got string \"rails\"",
            "m.toml:4:8: train.cars: must be an integer ≥ 1",
            "damage.dead_load_sag",
        ] {
            assert!(all.contains(needle), "{needle:?} not in:\n{all}");
        }
    }

    /// Every field of every parameter struct has its table entry (and no entry names a field
    /// that does not exist): the names in the structs' `Debug` output against the tables.
    #[test]
    fn tables_cover_every_parameter() {
        fn debug_fields(debug: &str) -> Vec<String> {
            let inner = &debug[debug.find('{').unwrap() + 1..debug.rfind('}').unwrap()];
            inner
                .split(", ")
                .map(|kv| kv.split(':').next().unwrap().trim().to_string())
                .collect()
        }
        let m = ModelParams::default();
        let structs = [
            ("vehicle", format!("{:?}", m.vehicle)),
            ("track", format!("{:?}", m.track)),
            ("bridge", format!("{:?}", m.bridge)),
            ("simulation", format!("{:?}", m.simulation)),
            ("train", format!("{:?}", m.train)),
        ];
        for ((name, debug), section) in structs.iter().zip(&STUDY_SECTIONS) {
            assert_eq!(section.name, *name);
            let mut ours: Vec<String> = section
                .fields
                .iter()
                .filter(|f| f.get.is_some())
                .map(|f| f.name.to_string())
                .collect();
            let mut theirs = debug_fields(debug);
            ours.sort();
            theirs.sort();
            assert_eq!(ours, theirs, "section [{name}]");
        }
    }
}
