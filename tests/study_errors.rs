//! Bad study files (`tests/data/bad_studies/*.toml`): each gives its expected messages —
//! file, line:column, dotted field and rule — through the library and through
//! `driveby validate` (exit code 1, messages on stderr, nothing on stdout); the shipped
//! studies validate (exit code 0).

use std::path::PathBuf;

use crate::common::{data, driveby};

/// (file, the problems it must report in order, each as substrings of its message:
/// `file:line:col: field: rule`, then the value). Lines and columns are counted by hand in
/// the files.
const CASES: &[(&str, &[&[&str]])] = &[
    (
        "variability_bad_factors.toml",
        &[
            &[
                "variability_bad_factors.toml:3:33: variability.speed_kmh.std: must be finite and ≥ 0, got -5",
            ],
            &[
                "variability_bad_factors.toml:4:26: variability.payload_kg.uniform: needs a ≤ b, got [2000, 1000]",
            ],
            &[
                "variability_bad_factors.toml:5:28: variability.temperature_c.values: must not be empty, got []",
            ],
            &[
                "variability_bad_factors.toml:6:28: variability.primary_stiffness_factor: must be > 0 (a scale factor), got 0",
            ],
        ],
    ),
    (
        "variability_bad_profile.toml",
        &[
            &[
                "variability_bad_profile.toml:3:12: variability.track_profile.spectrum: the FRA class must be 1 to 6",
                "got fra:7",
            ],
            &[
                "variability_bad_profile.toml:4:21: variability.track_profile.wavelength_band_m: must be [min, max] with 0 < min < max",
                "got [100, 1]",
            ],
            &[
                "variability_bad_profile.toml:7:12: variability.track_evolution.spectrum: cannot read the PSD table",
                "missing.csv",
                "got psd:missing.csv",
            ],
        ],
    ),
    (
        "variability_speed_twice.toml",
        &[
            &[
                "variability_speed_twice.toml:1:14: speeds_kmh: a variability study has one nominal speed",
                "got [80, 120]",
            ],
            &[
                "variability_speed_twice.toml:6:10: analysis.domain: must be \"position\" when the speed varies",
                "got time",
            ],
        ],
    ),
    (
        "variability_every_bogie_in_time.toml",
        &[
            &[
                "variability_every_bogie_in_time.toml:3:8: variability.train.cars: must be at least 1, got 0",
            ],
            &[
                "variability_every_bogie_in_time.toml:6:10: analysis.domain: must be \"position\"",
                "every_bogie",
                "got time",
            ],
        ],
    ),
    (
        "unknown_field.toml",
        &[&["unknown_field.toml:3:1: realisation: unknown field `realisation`, expected one of"]],
    ),
    (
        "wrong_type.toml",
        &[&["wrong_type.toml:3:10: noise.levels: invalid type: string \"1 %\", expected a list"]],
    ),
    (
        "damage_too_large.toml",
        &[&[
            "damage_too_large.toml:3:21: damage.levels: must be in [0, 1)",
            ", got 1",
        ]],
    ),
    (
        "negative_noise.toml",
        &[&[
            "negative_noise.toml:2:16: noise.levels: must be non-negative",
            "got -0.01",
        ]],
    ),
    (
        "empty_damage_levels.toml",
        &[&["empty_damage_levels.toml:3:10: damage.levels: must not be empty"]],
    ),
    (
        "empty_noise_levels.toml",
        &[&["empty_noise_levels.toml:2:14: noise.levels_pct: must not be empty"]],
    ),
    (
        "empty_speeds.toml",
        &[&["empty_speeds.toml:1:14: speeds_kmh: must not be empty"]],
    ),
    (
        "element_out_of_range.toml",
        &[&[
            "element_out_of_range.toml:3:29: damage.locations[1]: each element must be in \
             1..=74 (bridge.elements), got 75",
        ]],
    ),
    (
        "noisy_map_not_a_level.toml",
        &[&[
            "noisy_map_not_a_level.toml:5:21: outputs.noisy_maps: must be one of the non-zero \
             noise levels [0.01, 0.02], got 0.03",
        ]],
    ),
    (
        "span_not_whole_elements.toml",
        &[&[
            "span_not_whole_elements.toml:2:10: bridge.span_m: must be a whole number (≥ 2) of \
             elements of track.sleeper_spacing_m / 2 = 0.2725 m (20 m is 73.394 elements): use \
             19.8925 m or 20.165 m, or change track.sleeper_spacing_m, got 20",
        ]],
    ),
    (
        "span_and_elements.toml",
        &[&[
            "span_and_elements.toml:3:10: bridge.span_m: give bridge.span_m or bridge.elements, \
             not both",
        ]],
    ),
    (
        "zones_not_contiguous.toml",
        &[&[
            "zones_not_contiguous.toml:2:14: damage.locations[0]: a location is one zone of \
             consecutive elements (localisation is scored against its centre); these are 2 \
             zones, 22-23 and 50-51: give each as its own location, damage.locations = \
             [[22, 23], [50, 51]] (damage in several zones at once is not supported), got \
             [22, 23, 50, 51]",
        ]],
    ),
    (
        "zero_realisations.toml",
        &[&["zero_realisations.toml:1:16: realisations: must be at least 1, got 0"]],
    ),
    (
        "pointwise_with_crn.toml",
        &[&[
            "pointwise_with_crn.toml:6:10: wavelet.method: ",
            "needs method = \"direct\"",
        ]],
    ),
    (
        "density_needs_absolute.toml",
        &[&[
            "density_needs_absolute.toml:3:13: noise.reference: must be \"absolute\" with \
             noise.levels_ug_per_sqrt_hz",
            "got std",
        ]],
    ),
    (
        "absolute_with_percent.toml",
        &[&[
            "absolute_with_percent.toml:3:14: noise.levels_pct: has no meaning with reference = \
             \"absolute\"",
        ]],
    ),
    (
        "window_on_pointwise.toml",
        &[&[
            "window_on_pointwise.toml:3:20: noise.reference_window: only applies to the \
             relative references std, rms and peak, not \"pointwise\"",
        ]],
    ),
    (
        "scalogram_not_a_level.toml",
        &[&[
            "scalogram_not_a_level.toml:5:20: outputs.scalograms: must be one of the damage \
             levels [0, 0.05, 0.1], got 0.2",
        ]],
    ),
    (
        "scales_above_nyquist.toml",
        &[&[
            "scales_above_nyquist.toml:3:10: wavelet.scales: ",
            "Nyquist frequency 400 Hz",
        ]],
    ),
    (
        "scales_below_nyquist.toml",
        &[&[
            "scales_below_nyquist.toml:3:10: wavelet.scales: scale 0.4 (pseudo-frequency 500 Hz) \
             reaches the Nyquist frequency 400 Hz: scales must exceed 0.5 samples",
        ]],
    ),
    (
        "duplicate_scales.toml",
        &[&[
            "duplicate_scales.toml:2:10: wavelet.scales: scale 10 is repeated (scales must be \
             distinct)",
        ]],
    ),
    (
        "duplicate_locations.toml",
        &[&[
            "duplicate_locations.toml:3:34: damage.locations[2]: must differ from \
             damage.locations[0] (the same elements), got [22, 23]",
        ]],
    ),
    (
        "duplicate_positions.toml",
        &[&[
            "duplicate_positions.toml:3:27: damage.positions_m: selects the same elements as \
             damage.positions_m[0] = 5.9 m (each location once), got 6.0",
        ]],
    ),
    (
        "duplicate_key.toml",
        &[&["duplicate_key.toml:3:1: duplicate key `wavelet.backend` (each key is written once)"]],
    ),
    (
        "unknown_section.toml",
        &[&[
            "unknown_section.toml:2:2: vehicles: unknown field `vehicles`, expected one of",
            "`vehicle`, `track`, `bridge`, `simulation`, `train`",
        ]],
    ),
    (
        "unknown_variant.toml",
        &[&["unknown_variant.toml:2:11: wavelet.backend: unknown variant `cuda`"]],
    ),
    (
        "syntax_error.toml",
        &[&["syntax_error.toml:2:1: missing comma between array elements"]],
    ),
    (
        "model_section_problems.toml",
        &[
            &[
                "model_section_problems.toml:3:1: bridge.elemnts: unknown field (did you mean \
             `elements`?)",
            ],
            &["model_section_problems.toml:6:16: vehicle.body_mass_kg: must be a number"],
        ],
    ),
    (
        "several_problems.toml",
        &[
            &["several_problems.toml:2:16: realisations: must be at least 1, got 0"],
            &["several_problems.toml:3:20: false_alarm_rate: must be in (0, 1), got 1.5"],
            &["several_problems.toml:4:19: baseline_passes: must be at least 1, got 0"],
            &["several_problems.toml:5:28: localisation_tolerance_m: must be positive, got -1"],
            &["several_problems.toml:6:14: speeds_kmh: must not be empty"],
            &["several_problems.toml:9:31: damage.levels.end: must be in [0, 1)"],
            &["several_problems.toml:10:13: damage.elements: each element must be in 1..=74"],
            &["several_problems.toml:13:16: noise.levels: must be non-negative"],
            &["several_problems.toml:16:10: wavelet.scales: range end 10 is below its start 50"],
            &["several_problems.toml:17:13: wavelet.precision: must be in 4..=20"],
            &["several_problems.toml:20:17: bridge.damping_ratio: must be in [0, 1), got 1.5"],
        ],
    ),
];

fn bad(file: &str) -> PathBuf {
    data(&format!("bad_studies/{file}"))
}

/// Each expected message is one reported problem, in order, and nothing else is reported.
#[test]
fn bad_studies_report_every_expected_problem() {
    for (file, expected) in CASES {
        let errors = match driveby::study::load(&bad(file)) {
            Ok(_) => panic!("{file}: validated, expected {expected:?}"),
            Err(e) => e,
        };
        let got: Vec<String> = errors.problems.iter().map(|p| p.to_string()).collect();
        assert_eq!(
            got.len(),
            expected.len(),
            "{file}: got {got:#?}, expected {expected:#?}"
        );
        for (i, (line, parts)) in got.iter().zip(expected.iter()).enumerate() {
            for want in *parts {
                assert!(
                    line.contains(want),
                    "{file}, problem {i}: got {line:?}, expected it to contain {want:?}"
                );
            }
        }
    }
}

/// Every file in the folder has a case, so a new bad study cannot go untested.
#[test]
fn every_bad_study_file_has_a_case() {
    let dir = data("bad_studies");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    files.sort();
    let mut cases: Vec<String> = CASES.iter().map(|(f, _)| f.to_string()).collect();
    cases.sort();
    assert_eq!(files, cases);
}

#[test]
fn cli_validate_exits_1_with_the_messages_on_stderr() {
    for (file, expected) in CASES {
        let out = driveby().arg("validate").arg(bad(file)).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{file}: stderr {stderr}");
        assert!(
            out.stdout.is_empty(),
            "{file}: stdout {:?}",
            String::from_utf8_lossy(&out.stdout)
        );
        for want in expected.iter().flat_map(|parts| parts.iter()) {
            assert!(
                stderr.contains(want),
                "{file}: stderr {stderr:?} lacks {want:?}"
            );
        }
        assert_eq!(stderr.lines().count(), expected.len(), "{file}: {stderr}");
    }
}

#[test]
fn cli_validate_accepts_the_shipped_studies() {
    let studies = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies");
    for (file, scenarios) in [
        ("bowe2015.toml", "186 scenarios"),
        ("quick.toml", "12 scenarios"),
        ("robustness.toml", "576 scenarios"),
    ] {
        let out = driveby()
            .arg("validate")
            .arg(studies.join(file))
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{file}: stderr {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains(scenarios), "{file}: {stdout}");
    }
}

#[test]
fn cli_validate_names_a_missing_file() {
    let out = driveby()
        .arg("validate")
        .arg(bad("no_such_study.toml"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("no_such_study.toml: cannot read the study file"),
        "{stderr}"
    );
}

/// Issue 13: inputs that would run for hours or exhaust memory (each passed `validate` and
/// then panicked, aborted or grew without bound) are refused by `validate` and by `run`
/// alike, at once, naming the field, the estimate and the limit; nothing is written.
#[test]
fn r13_runaway_studies_are_refused_before_any_work_by_validate_and_run() {
    let levels: String = (0..3_000_000)
        .map(|i| format!("{}", i as f64 * 1e-7))
        .collect::<Vec<_>>()
        .join(",");
    let cases: Vec<(String, &str)> = vec![
        (
            "realisations = 1000000000000".into(),
            "2:16: realisations: the study needs about",
        ),
        (
            "realisations = 9223372036854775807".into(),
            "realisations: the study needs about",
        ),
        (
            "speeds_kmh = [1e-6]".into(),
            // 31 clean passes and the scan's 30 template passes (issue 12), 1.70e11 steps
            // each.
            "speeds_kmh: the study needs about 1.04e13 time steps",
        ),
        (
            "[simulation]\ndt_s = 1e-9".into(),
            "simulation.dt_s: the study needs about",
        ),
        (
            "[bridge]\nelements = 10000000".into(),
            "exceed the limit of 100000",
        ),
        (
            "[wavelet]\nscales = { log_start = 10, log_end = 50, count = 1000000000 }".into(),
            "wavelet.scales.count: at most 100000 scales",
        ),
        (
            "baseline_passes = 1000000000".into(),
            "baseline_passes: the baselines need about",
        ),
        // 3 million levels written out are a ~30 MB file: the study-file cap (issue 15)
        // refuses it before it is parsed.
        (
            format!("[damage]\nlevels = [{levels}]"),
            "the study file is larger than 1 MiB",
        ),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (i, (body, needle)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("runaway{i}.toml"));
        std::fs::write(&path, format!("name = \"r{i}\"\n{body}\n")).unwrap();
        let out = dir.path().join(format!("out{i}"));
        for cmd in ["validate", "run"] {
            let t = std::time::Instant::now();
            let mut c = driveby();
            c.arg(cmd).arg(&path);
            if cmd == "run" {
                c.arg("--out").arg(&out);
            }
            let o = c.output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(1), "{cmd} case {i}: {err}");
            assert!(err.contains(needle), "{cmd} case {i}: {err}");
            assert!(
                err.contains("limit") || err.contains("at most") || err.contains("larger than"),
                "{cmd} case {i}: {err}"
            );
            assert!(t.elapsed().as_secs_f64() < 10.0, "{cmd} case {i} took long");
            assert!(!out.exists(), "{cmd} case {i} wrote {}", out.display());
        }
    }
}

#[test]
fn r13_limits_are_explicit_and_can_be_raised_or_lowered() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("l.toml");
    let run = |body: &str| {
        std::fs::write(&path, body).unwrap();
        driveby().arg("validate").arg(&path).output().unwrap()
    };
    // A slow speed over the default limit, accepted once the limits are raised.
    let slow = "speeds_kmh = [0.001]\nbaseline_passes = 1\n[scan]\nenabled = false\n";
    assert_eq!(run(slow).status.code(), Some(1));
    let raised = format!(
        "{slow}[limits]\nmax_time_steps = 1e12\nmax_memory_gb = 1e4\nmax_noise_samples = 1e13\n"
    );
    let o = run(&raised);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The shipped quick study, refused under a lowered limit with the estimate.
    let quick = std::fs::read_to_string(data("../../studies/quick.toml")).unwrap();
    let o = run(&format!("{quick}\n[limits]\nmax_time_steps = 10\n"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("time steps of the solver (the limit is 1.0e1"),
        "{err}"
    );
}

/// Issue 13: above ~180 km/h the default 60 m margin after the bridge is too short; it is
/// sized from the speed and the train, so `validate` and `run` agree (`run` used to fail
/// with `track.margin_after_m = 60 m is too short … need at least 71.115 m`).
#[test]
fn r13_validate_and_run_agree_above_180_kmh() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fast.toml");
    std::fs::write(
        &path,
        "name = \"fast\"\nspeeds_kmh = [250]\nrealisations = 20\nnull_pairs = 20\n\
         [damage]\nlevels = [0.0, 0.2]\n[noise]\nlevels = [0.0]\n\
         [wavelet]\nbackend = \"cpu\"\n[scan]\nlocations = 2\nlevels = 1\n\
         [outputs]\nplots = false\nscalograms = []\n",
    )
    .unwrap();
    let v = driveby().arg("validate").arg(&path).output().unwrap();
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    let r = driveby()
        .arg("run")
        .arg(&path)
        .arg("--out")
        .arg(dir.path().join("out"))
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    // A margin the user fixes too short is refused by validate itself, with the need.
    std::fs::write(&path, "speeds_kmh = [250]\n[track]\nmargin_after_m = 60\n").unwrap();
    let v = driveby().arg("validate").arg(&path).output().unwrap();
    let err = String::from_utf8_lossy(&v.stderr);
    assert_eq!(v.status.code(), Some(1), "{err}");
    assert!(err.contains("track.margin_after_m: is too short"), "{err}");
}

/// Issue 13: what validation lets pass but a user should hear about — a zone by position
/// rounded out to more elements than its length, noise levels that read like per cent —
/// is printed as `file:line:col: warning: field: …` by `validate` and by `run` (exit 0).
#[test]
fn r13_warnings_name_the_field_and_are_printed_by_validate_and_run() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.toml");
    std::fs::write(
        &path,
        "name = \"w\"\nrealisations = 5\nnull_pairs = 20\n\
         [damage]\nlevels = [0, 0.1]\npositions_m = [6.0]\nlength_m = 0.3\n\
         [noise]\nlevels = [0, 1, 2]\n\
         [wavelet]\nscales = [10, 20]\nbackend = \"cpu\"\n\
         [outputs]\nsignals = false\nplots = false\nscalograms = []\n",
    )
    .unwrap();
    let p = path.display().to_string();
    let expected = [
        // [5.85, 6.15] m overlaps element 22 (5.7225–5.995 m) and 23 (5.995–6.2675 m).
        format!(
            "{p}:6:16: warning: damage.positions_m: 6 m ± 0.15 m selects elements 22, 23 \
             (2 × 0.2725 m = 0.545 m), more than damage.length_m = 0.3 m"
        ),
        format!(
            "{p}:9:10: warning: noise.levels: 1 is 100 % of the reference; levels are \
             fractions (0.01 = 1 %): for per cent write noise.levels_pct = [0, 1, 2]"
        ),
    ];
    let out = dir.path().join("out");
    for cmd in ["validate", "run"] {
        let mut c = driveby();
        c.arg(cmd).arg(&path);
        if cmd == "run" {
            c.args(["--quiet", "--out"]).arg(&out);
        }
        let o = c.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{cmd}: {err}");
        for e in &expected {
            assert!(err.contains(e.as_str()), "{cmd}: lacks `{e}`: {err}");
        }
    }
    // Levels in per cent, and a zone on element edges: no warning.
    std::fs::write(
        &path,
        "[damage]\npositions_m = [5.995]\nlength_m = 0.545\n[noise]\nlevels_pct = [0, 1, 2]\n",
    )
    .unwrap();
    let o = driveby().arg("validate").arg(&path).output().unwrap();
    assert!(o.status.success());
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Issue 13: `speeds_kmh = { start, end, step }` like the other axes; `bridge.span_m` sets
/// the elements (span = elements × sleeper spacing / 2).
#[test]
fn r13_speed_ranges_and_a_span_are_accepted() {
    let s = driveby::study::from_toml_str(
        "speeds_kmh = { start = 80, end = 120, step = 20 }\n[bridge]\nspan_m = 19.8925\n",
        std::path::Path::new("s.toml"),
    )
    .unwrap();
    let kmh: Vec<f64> = s
        .speeds_mps
        .iter()
        .map(|&v| driveby::model::mps_to_kmh(v))
        .collect();
    for (got, want) in kmh.iter().zip([80.0, 100.0, 120.0]) {
        assert!((got - want).abs() < 1e-9, "{kmh:?}");
    }
    assert_eq!(kmh.len(), 3);
    // 19.8925 m / 0.2725 m = 73 elements.
    assert_eq!(s.model.bridge.elements, 73);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
}
