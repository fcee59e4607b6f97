//! `driveby simulate` and `driveby modes` through the built binary: the files written (columns,
//! metadata), the bad-input contract (every problem named with file, line and field, or with
//! the argument; exit code 1; no output file), and the beam frequencies against the
//! Euler–Bernoulli closed form.

use std::path::Path;
use std::process::Output;

use arrow_array::{Array, Float64Array};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::common::{data, driveby};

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

fn run(args: &[&str]) -> Output {
    driveby().args(args).output().expect("spawn driveby")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Named f64 columns, in file order.
type Columns = Vec<(String, Vec<f64>)>;

/// The columns and the key–value metadata of a Parquet file.
fn read_parquet(path: &Path) -> (Columns, Vec<(String, String)>) {
    let file = std::fs::File::open(path).expect("open parquet");
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).expect("parquet reader");
    let meta: Vec<(String, String)> = builder
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .cloned()
        .unwrap_or_default()
        .into_iter()
        .map(|kv| (kv.key, kv.value.unwrap_or_default()))
        .collect();
    let schema = builder.schema().clone();
    let mut cols: Columns = schema
        .fields()
        .iter()
        .map(|f| (f.name().clone(), Vec::new()))
        .collect();
    for batch in builder.build().expect("build reader") {
        let batch = batch.expect("read batch");
        for (i, (_, v)) in cols.iter_mut().enumerate() {
            let a = batch
                .column(i)
                .as_any()
                .downcast_ref::<Float64Array>()
                .expect("f64 column");
            assert_eq!(a.null_count(), 0);
            v.extend_from_slice(a.values());
        }
    }
    (cols, meta)
}

fn meta_value<'a>(meta: &'a [(String, String)], key: &str) -> &'a str {
    meta.iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
        .unwrap_or_else(|| panic!("metadata key {key} missing: {meta:?}"))
}

#[test]
fn simulate_writes_parquet_with_the_pass_columns_and_model_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pass.parquet");
    let o = run(&["simulate", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "stderr: {}", stderr(&o));
    let (cols, meta) = read_parquet(&out);
    let names: Vec<&str> = cols.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, PASS_COLUMNS);
    let t = &cols[0].1;
    // Paper run: dt = 1.25 ms; the leading wheel starts 10 m before the bridge, so the front
    // bogie centre (1.5 m behind it) starts at −11.5 m and moves at 120/3.6 m/s.
    assert!(t.len() > 1000, "only {} samples", t.len());
    for (i, w) in t.windows(2).enumerate() {
        assert!(
            (w[1] - w[0] - 1.25e-3).abs() < 1e-9,
            "time step at {i}: {}, expected 1.25e-3",
            w[1] - w[0]
        );
    }
    let x = &cols[1].1;
    assert!(
        (x[0] + 11.5).abs() < 1e-9,
        "front bogie starts at {}, expected -11.5",
        x[0]
    );
    let v = (x[100] - x[0]) / (t[100] - t[0]);
    assert!(
        (v - 120.0 / 3.6).abs() < 1e-9,
        "speed {v}, expected {}",
        120.0 / 3.6
    );
    // At rest in static equilibrium at t = 0; wheel 1 carries about a quarter of the car's
    // weight, (59364.2 + 2·5630.8 + 4·1843.5)·9.81/4 N (paper Table 1), in compression.
    let contact = &cols[8].1;
    let quarter = (59364.2 + 2.0 * 5630.8 + 4.0 * 1843.5) * 9.81 / 4.0;
    assert!(
        (contact[0] - quarter).abs() < 0.05 * quarter,
        "wheel 1 contact force at t = 0: {}, expected ≈ {quarter}",
        contact[0]
    );
    // A level rail, and displacements measured from the dead-load state: the midspan is
    // still at rest (the vehicle is 10 m before the bridge).
    assert!(cols[9].1.iter().all(|&r| r == 0.0), "a level rail");
    assert!(
        cols[6].1[0].abs() < 1e-8,
        "midspan at t = 0: {}",
        cols[6].1[0]
    );
    assert_eq!(
        meta_value(&meta, "driveby.displacement_reference"),
        "dead_load_state"
    );
    assert_eq!(
        meta_value(&meta, "driveby.version"),
        env!("CARGO_PKG_VERSION")
    );
    assert_eq!(
        meta_value(&meta, "driveby.dt_s").parse::<f64>().unwrap(),
        1.25e-3
    );
    assert!(
        (meta_value(&meta, "driveby.speed_mps")
            .parse::<f64>()
            .unwrap()
            - 120.0 / 3.6)
            .abs()
            < 1e-12
    );
    let model = meta_value(&meta, "driveby.model");
    for needle in [
        "[vehicle]",
        "[track]",
        "[bridge]",
        "[simulation]",
        "body_mass_kg = 59364.2",
        "elements = 74",
    ] {
        assert!(
            model.contains(needle),
            "driveby.model lacks {needle:?}:\n{model}"
        );
    }
    // The recorded model is itself a valid model file.
    let again = dir.path().join("model.toml");
    std::fs::write(&again, model).unwrap();
    let o = run(&[
        "modes",
        "--model",
        again.to_str().unwrap(),
        "--count",
        "1",
        "--json",
    ]);
    assert!(
        o.status.success(),
        "recorded model is not a valid model file: {}",
        stderr(&o)
    );
}

#[test]
fn simulate_writes_csv_and_model_file_overrides_apply() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pass.csv");
    let model = data("models/valid.toml");
    let o = run(&[
        "simulate",
        "--model",
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "stderr: {}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), PASS_COLUMNS.join(","));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse::<f64>().unwrap()).collect())
        .collect();
    assert!(rows.iter().all(|r| r.len() == PASS_COLUMNS.len()));
    // valid.toml sets 100 km/h.
    let v = (rows[10][1] - rows[0][1]) / (rows[10][0] - rows[0][0]);
    assert!(
        (v - 100.0 / 3.6).abs() < 1e-6,
        "speed {v}, expected {}",
        100.0 / 3.6
    );
}

#[test]
fn moving_force_writes_only_its_four_columns() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("force.parquet");
    let o = run(&[
        "simulate",
        "--moving-force",
        "100000",
        "--speed-kmh",
        "72",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "stderr: {}", stderr(&o));
    let (cols, meta) = read_parquet(&out);
    let names: Vec<&str> = cols.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "time_s",
            "front_bogie_x_m",
            "midspan_disp_m",
            "midspan_acc_mps2"
        ]
    );
    // The force starts at the left support (x = 0) at t = 0 and moves at 72 km/h = 20 m/s.
    let (t, x) = (&cols[0].1, &cols[1].1);
    assert!(x[0].abs() < 1e-12, "force starts at {}", x[0]);
    assert!(
        (x[50] - 20.0 * t[50]).abs() < 1e-9,
        "x(t = {}) = {}",
        t[50],
        x[50]
    );
    assert_eq!(meta_value(&meta, "driveby.mode"), "moving_force");
    assert_eq!(
        meta_value(&meta, "driveby.moving_force_n")
            .parse::<f64>()
            .unwrap(),
        1e5
    );

    let csv = dir.path().join("force.csv");
    let o = run(&[
        "simulate",
        "--moving-force",
        "1e5",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "stderr: {}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        text.lines().next().unwrap(),
        "time_s,front_bogie_x_m,midspan_disp_m,midspan_acc_mps2"
    );
}

#[test]
fn tensile_contact_is_a_warning_naming_wheel_and_time() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lift.csv");
    let model = data("models/lift_off.toml");
    let o = run(&[
        "simulate",
        "--model",
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert!(o.status.success(), "stderr: {err}");
    let warnings: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("warning: wheel "))
        .collect();
    assert!(
        !warnings.is_empty(),
        "no tensile-contact warning in:\n{err}"
    );
    for w in &warnings {
        assert!(
            w.contains("tensile") && w.contains(" at t = "),
            "warning lacks force or time: {w}"
        );
    }
    // The warning's time is the first sample with a negative wheel-1 force, if wheel 1 lifts.
    let text = std::fs::read_to_string(&out).unwrap();
    let first_tensile = text.lines().skip(1).find_map(|l| {
        let c: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        (c[8] < 0.0).then_some(c[0])
    });
    if let Some(t) = first_tensile {
        let w1 = warnings
            .iter()
            .find(|w| w.starts_with("warning: wheel 1:"))
            .unwrap_or_else(|| panic!("wheel 1 goes tensile at t = {t} s but has no warning"));
        assert!(
            w1.contains(&format!("t = {t:.4} s")),
            "{w1} vs first tensile sample t = {t}"
        );
    }
}

#[test]
fn non_finite_state_exits_2_naming_step_and_time_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("nf.parquet");
    // A finite force whose response overflows f64: the state turns infinite within a few steps.
    let o = run(&[
        "simulate",
        "--moving-force",
        "1e308",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(
        err.contains("non-finite state at step ") && err.contains("(t = "),
        "{err}"
    );
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "something was written"
    );
}

/// Each bad model file, with the `line:col: field` every message must carry.
const BAD_MODELS: [(&str, &[&str]); 8] = [
    (
        "unknown_field.toml",
        &["3:1: vehicle.body_mas_kg: unknown field"],
    ),
    (
        "wrong_type.toml",
        &["3:12: bridge.elements: must be an integer"],
    ),
    (
        "nonpositive_mass.toml",
        &["3:17: vehicle.wheel_mass_kg: must be positive"],
    ),
    (
        "nonpositive_dt.toml",
        &["3:8: simulation.dt_s: must be positive"],
    ),
    (
        "nonpositive_speed.toml",
        &["3:13: simulation.speed_kmh: must be positive"],
    ),
    (
        "damage_level.toml",
        &["3:9: damage.level: must be in [0, 1)"],
    ),
    (
        "damage_element.toml",
        &["4:17: damage.elements: each element must be in 1..=74"],
    ),
    (
        "several_problems.toml",
        &[
            "3:1: vehicle.body_mas_kg: unknown field",
            "4:17: vehicle.bogie_mass_kg: must be positive",
            "7:17: bridge.damping_ratio: must be a number",
            "10:8: simulation.dt_s: must be positive",
            "11:13: simulation.speed_mps: must be positive",
            "15:13: damage.elements: each element must be in 1..=74",
        ],
    ),
];

#[test]
fn bad_model_files_name_file_line_and_field_exit_1_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    for (file, expected) in BAD_MODELS {
        let path = data(&format!("models/{file}"));
        for cmd in ["simulate", "modes"] {
            let out = dir.path().join("out.parquet");
            let mut args = vec![cmd, "--model", path.to_str().unwrap()];
            if cmd == "simulate" {
                args.extend(["--out", out.to_str().unwrap()]);
            }
            let o = run(&args);
            let err = stderr(&o);
            assert_eq!(
                o.status.code(),
                Some(1),
                "{cmd} {file}: exit code; stderr: {err}"
            );
            for e in expected {
                let want = format!("{}:{e}", path.display());
                assert!(
                    err.contains(&want),
                    "{cmd} {file}: stderr lacks {want:?}:\n{err}"
                );
            }
            // One message per problem, nothing else.
            let problems = err.lines().filter(|l| l.contains(file)).count();
            assert_eq!(
                problems,
                expected.len(),
                "{cmd} {file}: problem count in:\n{err}"
            );
            assert_eq!(
                std::fs::read_dir(dir.path()).unwrap().count(),
                0,
                "{cmd} {file}: something was written"
            );
        }
    }
}

#[test]
fn missing_model_file_is_named() {
    let o = run(&["modes", "--model", "/nonexistent/model.toml"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("/nonexistent/model.toml"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn bad_cli_values_name_the_argument_exit_1_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.parquet");
    let out = out.to_str().unwrap();
    let cases: [(&[&str], &[&str]); 8] = [
        (
            &["--speed-kmh=-5"],
            &["--speed-kmh: must be a finite number > 0, got -5"],
        ),
        (
            &["--dt", "0"],
            &["--dt: must be a finite number > 0, got 0"],
        ),
        (
            &["--damage-level", "1.2", "--damage-elements", "22,23"],
            &["--damage-level: must be in [0, 1), got 1.2"],
        ),
        (
            &["--damage-level", "0.1", "--damage-elements", "0,75"],
            &[
                "--damage-elements: each element must be in 1..=74 (bridge.elements), got 0",
                "--damage-elements: each element must be in 1..=74 (bridge.elements), got 75",
            ],
        ),
        (
            &["--moving-force=-1"],
            &["--moving-force: must be a finite number > 0"],
        ),
        (&["--speed-kmh", "fast"], &["--speed-kmh"]),
        (&["--damage-level", "0.1"], &["--damage-elements"]),
        (
            &["--speed-kmh", "0", "--dt=-1"],
            &[
                "--speed-kmh: must be a finite number > 0",
                "--dt: must be a finite number > 0",
            ],
        ),
    ];
    for (extra, expected) in cases {
        let mut args = vec!["simulate", "--out", out];
        args.extend_from_slice(extra);
        let o = run(&args);
        let err = stderr(&o);
        assert_eq!(
            o.status.code(),
            Some(1),
            "{extra:?}: exit code; stderr: {err}"
        );
        for e in expected {
            assert!(err.contains(e), "{extra:?}: stderr lacks {e:?}:\n{err}");
        }
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            0,
            "{extra:?}: wrote a file"
        );
    }
    let txt = dir.path().join("out.txt");
    let o = run(&["simulate", "--out", txt.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--out: must end in .parquet or .csv"),
        "{}",
        stderr(&o)
    );
    assert!(!txt.exists());
    let o = run(&["modes", "--count", "0"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--count: must be at least 1"),
        "{}",
        stderr(&o)
    );
}

/// f_n = π n²/(2L²)·√(EI/μ) for a simply supported Euler–Bernoulli beam (e.g. Clough &
/// Penzien, *Dynamics of Structures*, §18-2), paper Table 3 with L = 74 × 0.2725 m.
fn paper_beam_frequency_hz(n: usize) -> f64 {
    let (e, i, mu, l) = (25e9_f64, 1.46_f64, 17777.0_f64, 74.0 * 0.2725_f64);
    std::f64::consts::PI * (n * n) as f64 / (2.0 * l * l) * (e * i / mu).sqrt()
}

fn json_array(v: &serde_json::Value, key: &str) -> Vec<serde_json::Value> {
    v.get(key)
        .and_then(|a| a.as_array())
        .unwrap_or_else(|| panic!("no array {key} in {v}"))
        .clone()
}

#[test]
fn modes_json_gives_the_paper_beam_frequencies() {
    let o = run(&["modes", "--count", "3", "--json"]);
    assert!(o.status.success(), "stderr: {}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is JSON");
    let f: Vec<f64> = json_array(&v, "frequencies_hz")
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(f.len(), 3, "{v}");
    // 5.5353, 22.141, 49.818 Hz (DESIGN.md §2).
    for (i, got) in f.iter().enumerate() {
        let want = paper_beam_frequency_hz(i + 1);
        let rel = (got - want).abs() / want;
        assert!(
            rel < 5e-4,
            "f{}: got {got}, expected {want}, rel {rel:e}, tol 5e-4",
            i + 1
        );
    }
    // Damage lowers f1.
    let o = run(&[
        "modes",
        "--count",
        "1",
        "--json",
        "--damage-level",
        "0.3",
        "--damage-elements",
        "22,23",
    ]);
    assert!(o.status.success(), "stderr: {}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let f1 = json_array(&v, "frequencies_hz")[0].as_f64().unwrap();
    assert!(f1 < f[0], "damaged f1 {f1} not below healthy {}", f[0]);
}

#[test]
fn coupled_modes_mark_the_bridge_mode_near_the_mass_loaded_beam() {
    let o = run(&["modes", "--coupled", "--count", "20", "--json"]);
    assert!(o.status.success(), "stderr: {}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let f: Vec<f64> = json_array(&v, "frequencies_hz")
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let b: Vec<bool> = json_array(&v, "bridge_dominated")
        .iter()
        .map(|x| x.as_bool().unwrap())
        .collect();
    assert_eq!(f.len(), b.len());
    let first = f
        .iter()
        .zip(&b)
        .find(|(_, d)| **d)
        .map(|(f, _)| *f)
        .unwrap_or_else(|| panic!("no bridge-dominated mode among {f:?}"));
    // At 5.5 Hz the rail (2 × 60.64 kg/m) and sleepers (2 × 125.5 kg every 0.545 m) ride on
    // the beam through pads far stiffer than that mode needs (paper Table 2), so they act as
    // added mass: f ≈ f1·√(μ / (μ + μ_rail + m_s/L_s)) = 5.447 Hz. Rail bending (0.04 % of
    // the beam's EI) and pad flexibility shift it by well under 1 %.
    let mu = 17777.0_f64;
    let added = 2.0 * 60.64 + 2.0 * 125.5 / 0.545;
    let want = paper_beam_frequency_hz(1) * (mu / (mu + added)).sqrt();
    let rel = (first - want).abs() / want;
    assert!(
        rel < 0.01,
        "first bridge mode {first} Hz, expected {want} Hz, rel {rel:e}, tol 1e-2"
    );
    let o = run(&["modes", "--coupled", "--count", "5"]);
    assert!(o.status.success(), "stderr: {}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("frequency_hz"));
}

#[test]
fn dead_load_sag_flag_puts_the_damaged_sag_under_the_wheels() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sag.parquet");
    let o = run(&[
        "simulate",
        "--damage-level",
        "0.1",
        "--damage-elements",
        "22,23",
        "--dead-load-sag",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "stderr: {}", stderr(&o));
    let (cols, meta) = read_parquet(&out);
    let profile = &cols[9].1;
    let lowest = profile.iter().fold(0.0f64, |m, &r| m.min(r));
    // ≈ −0.18 mm (tests/physics.rs checks the shape against two beam solutions).
    assert!(
        (-2.1e-4..-1.5e-4).contains(&lowest),
        "lowest wheel-1 profile {lowest:e} m"
    );
    assert!(meta_value(&meta, "driveby.damage").contains("\"dead_load_sag\":true"));
    let o = run(&[
        "simulate",
        "--moving-force",
        "1e5",
        "--dead-load-sag",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "stderr: {}", stderr(&o));
    assert!(stderr(&o).contains("--dead-load-sag"), "{}", stderr(&o));
}

/// The number written for `key` in a TOML text (`key = value` on its own line).
fn toml_number(text: &str, key: &str) -> f64 {
    text.lines()
        .find_map(|l| l.strip_prefix(&format!("{key} = ")))
        .unwrap_or_else(|| panic!("{key} missing in\n{text}"))
        .trim()
        .parse()
        .expect("a number")
}

#[test]
fn simulate_rides_a_drawn_profile_with_hand_set_factors() {
    use driveby::model::ModelParams;
    use driveby::noise::irregularity::{TrackSpectrum, WavelengthBand};
    let dir = tempfile::tempdir().unwrap();
    let pass = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec!["simulate", "--dt", "0.0025", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = run(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        read_parquet(&out)
    };
    let varied = [
        "--track-profile",
        "fra:5",
        "--profile-seed",
        "11",
        "--temperature-c",
        "0",
        "--payload-kg",
        "4000",
        "--cars",
        "2",
    ];
    let (cols, meta) = pass("a.parquet", &varied);
    let col = |c: &Columns, name: &str| c.iter().find(|(n, _)| n == name).unwrap().1.clone();

    // The factors reach the model written with the pass: E(0 °C) = E·(1 − 0.003·(0 − 20)),
    // the payload on the body, two cars.
    let paper = ModelParams::default();
    let model = meta_value(&meta, "driveby.model");
    let e = toml_number(model, "youngs_modulus_pa");
    assert!(
        (e / paper.bridge.youngs_modulus_pa - 1.06).abs() < 1e-12,
        "E = {e}"
    );
    assert_eq!(
        toml_number(model, "body_mass_kg"),
        paper.vehicle.body_mass_kg + 4000.0
    );
    assert_eq!(toml_number(model, "cars"), 2.0);
    let variation = meta_value(&meta, "driveby.pass_variation");
    assert!(
        variation.contains("\"track_profile\":\"fra:5\""),
        "{variation}"
    );
    assert!(variation.contains("\"profile_seed\":11"), "{variation}");

    // The leading wheel rode over a profile of the FRA class-5 spectrum's size: its RMS along
    // the line against √(∫ S dΩ) over the 1–100 m band. One realisation over ~150 m of line
    // holds few of the longest waves, so only the size is fixed here (cm for m would move it
    // tenfold); the spectrum's shape and variance are checked against Welch estimates over
    // many realisations in `noise::irregularity`.
    let profile = col(&cols, "wheel1_profile_m");
    let rms = (profile.iter().map(|r| r * r).sum::<f64>() / profile.len() as f64).sqrt();
    let sigma = TrackSpectrum::Fra(5)
        .variance_m2(&WavelengthBand::default())
        .sqrt();
    assert!(
        rms > 0.4 * sigma && rms < 2.5 * sigma,
        "rms {rms} vs σ {sigma}"
    );

    // Same seed, same profile; another seed, another; no profile, a level rail.
    let (again, _) = pass("b.parquet", &varied);
    assert_eq!(col(&again, "wheel1_profile_m"), profile);
    let mut other = varied;
    other[3] = "12";
    let (other, _) = pass("c.parquet", &other);
    assert_ne!(col(&other, "wheel1_profile_m"), profile);
    let (level, _) = pass("d.parquet", &[]);
    assert!(col(&level, "wheel1_profile_m").iter().all(|&r| r == 0.0));
}

#[test]
fn simulate_names_every_bad_variation_argument_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.parquet");
    let o = run(&[
        "simulate",
        "--track-profile",
        "fra:9",
        "--temperature-c",
        "400",
        "--payload-kg",
        "-1",
        "--cars",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    for needle in [
        "--track-profile: the FRA class must be 1 to 6",
        "--temperature-c: must be finite",
        "--payload-kg: must be a finite number ≥ 0, got -1",
        "--cars: must be an integer ≥ 1, got 0",
    ] {
        assert!(err.contains(needle), "missing {needle:?} in\n{err}");
    }
    assert!(!out.exists());
    let o = run(&[
        "simulate",
        "--moving-force",
        "1e5",
        "--track-profile",
        "fra:4",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--track-profile: a moving force crosses the bare beam"));
    assert!(!out.exists());
}

/// Issue 13: a pass or an eigenproblem that would run for hours or exhaust memory is refused
/// before any work (within seconds, nothing written) with the estimate and the limit;
/// `--max-*` raise the limits explicitly.
#[test]
fn r13_runaway_passes_and_modes_are_refused_with_the_estimate_and_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.parquet");
    let o = out.to_str().unwrap();
    let big = dir.path().join("big.toml");
    std::fs::write(&big, "[bridge]\nelements = 2000000\n").unwrap();
    let b = big.to_str().unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (
            // About 100 m at 1e-3 km/h: 3.6e5 s, 2.9e8 steps of 1.25 ms, 160 bytes each.
            &["simulate", "--speed-kmh", "1e-3", "--out", o],
            &[
                "the pass (1.70e8 time steps at 0.001 km/h, dt 0.00125 s) needs about 27.226 GB",
                "the limit is 16 GB; raise it with --max-memory-gb",
            ],
        ),
        (
            &["simulate", "--dt", "1e-9", "--out", o],
            &[
                "exceeds the limit of 1.0e9 time steps of the solver (raise it with \
                 --max-time-steps)",
                "dt 1e-9 s",
            ],
        ),
        (
            // Raising one limit leaves the other.
            &[
                "simulate",
                "--dt",
                "1e-9",
                "--max-time-steps",
                "1e10",
                "--out",
                o,
            ],
            &["needs about 443.608 GB of memory"],
        ),
        (
            &["modes", "--model", b],
            &[
                "2000000 bridge elements exceed the limit of 100000 (raise it with \
                 --max-elements)",
                // 6 dense matrices of (2 · 2 000 001)² doubles.
                "the dense eigenproblem (4000002 DOFs) needs about 7.68e5 GB",
            ],
        ),
        (
            &["modes", "--model", b, "--coupled", "--max-elements", "1e7"],
            &["the dense eigenproblem (at least 4000002 DOFs)"],
        ),
    ];
    for (args, needles) in cases {
        let t = std::time::Instant::now();
        let r = run(args);
        let err = stderr(&r);
        assert_eq!(r.status.code(), Some(1), "{args:?}: {err}");
        for n in *needles {
            assert!(err.contains(n), "{args:?}: lacks `{n}`: {err}");
        }
        assert!(
            t.elapsed().as_secs_f64() < 10.0,
            "{args:?} took {:?}",
            t.elapsed()
        );
        assert!(!out.exists(), "{args:?} wrote {o}");
    }
    // A lowered limit refuses the paper's own pass: the flags are the limits.
    let r = run(&["simulate", "--max-time-steps", "10", "--out", o]);
    assert_eq!(r.status.code(), Some(1));
    assert!(
        stderr(&r).contains("exceeds the limit of 1.0e1 time steps"),
        "{}",
        stderr(&r)
    );
    let r = run(&["simulate", "--max-memory-gb", "0", "--out", o]);
    assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
    assert!(stderr(&r).contains("must be a positive finite number, got 0"));
}
