//! The unit of every column driveby writes, spelled once and stored in each Parquet field's
//! metadata under [`UNIT_KEY`] (pyarrow: `schema.field(name).metadata[b"unit"]`).
//!
//! Names carry their SI unit as a suffix (`_m`, `_s`, `_mps`, `_mps2`, `_kmh`, `_hz`, `_n`,
//! `_kg`, `_c`); the rest are listed by name. Units follow UDUNITS spelling: `1` for a
//! dimensionless number (counts, indices, fractions such as `damage_level` and `pod`),
//! `none` for a value that is not a quantity (labels, flags, lists of element numbers).
//! Damage indicators and thresholds are CWT coefficients of a front-bogie acceleration with
//! the scale in samples and the 1/√a normalisation, so they carry the acceleration's unit.

/// The Parquet field-metadata key of a column's unit.
pub const UNIT_KEY: &str = "unit";

/// The unit of the column `name`, or `None` for a name driveby does not write.
pub fn unit_of(name: &str) -> Option<&'static str> {
    let by_name = match name {
        // CWT coefficients and what is derived from them (docs/WAVELET.md).
        "di" | "di_mean" | "di_std" | "di_p05" | "di_p50" | "di_p95" | "di_min" | "di_max"
        | "di_noise_free" | "threshold" | "coefficient" | "coefficient_diff" => "m/s^2",
        // The scan statistic (a correlation with a unit-norm template: the signal's unit),
        // its threshold, and the hit/miss decision thresholds of `pod_model.parquet`.
        "di_scan" | "di_scan_mean" | "di_scan_std" | "di_scan_p50" | "di_scan_noise_free"
        | "threshold_scan" | "roc_threshold" | "decision" | "floor" => "m/s^2",
        // Issue 12's probabilities, sizes, model parameters (on the link scale of a
        // dimensionless damage level) and counts.
        "deflection"
        | "pod_matched_filter"
        | "pod_neyman_pearson"
        | "auc"
        | "auc_scan"
        | "pod_scan"
        | "pod_scan_ci_low"
        | "pod_scan_ci_high"
        | "detections_scan"
        | "scan_loc_hit_rate"
        | "scan_size"
        | "scan_size_mean"
        | "scan_size_p50"
        | "d90_matched_filter"
        | "d90_matched_filter_lower_level"
        | "d90_matched_filter_upper_level"
        | "d90_neyman_pearson"
        | "d90_neyman_pearson_lower_level"
        | "d90_neyman_pearson_upper_level"
        | "d90_scan"
        | "d90_scan_lower_level"
        | "d90_scan_upper_level"
        | "observations"
        | "censored_below"
        | "censored_above"
        | "hits"
        | "intercept"
        | "slope"
        | "sigma"
        | "cov_00"
        | "cov_01"
        | "cov_02"
        | "cov_11"
        | "cov_12"
        | "cov_22"
        | "log_likelihood"
        | "deviance"
        | "a50"
        | "a90"
        | "a90_95"
        | "pod_lower95" => "1",
        "detected_scan"
        | "detector"
        | "model"
        | "link"
        | "size_scale"
        | "response_scale"
        | "chosen"
        | "note"
        | "d90_matched_filter_status"
        | "d90_neyman_pearson_status"
        | "d90_scan_status" => "none",
        // Scales in samples; fractions and probabilities; counts and indices.
        "scale"
        | "noise_free_scale"
        | "damage_level"
        | "noise_level"
        | "pod"
        | "pod_ci_low"
        | "pod_ci_high"
        | "false_alarm_rate"
        | "loc_hit_rate"
        | "p_value"
        | "d90"
        | "d90_95"
        | "d90_lower_level"
        | "d90_upper_level"
        | "d90_95_lower_level"
        | "d90_95_upper_level"
        | "primary_stiffness_factor"
        | "secondary_stiffness_factor"
        | "primary_damping_factor"
        | "secondary_damping_factor"
        | "scenario"
        | "realisation"
        | "realisations"
        | "speed_index"
        | "location_index"
        | "noise_index"
        | "scale_index"
        | "sample"
        | "samples"
        | "pass"
        | "index"
        | "null_pairs"
        | "baseline_passes"
        | "tested_passes"
        | "passes"
        | "detections"
        | "null_size"
        | "other" => "1",
        "study"
        | "variability"
        | "damage_elements"
        | "damage_label"
        | "noise_reference"
        | "noise_reference_window"
        | "method"
        | "backend"
        | "hit"
        | "detected"
        | "in_window"
        | "null"
        | "role"
        | "file"
        | "pass_label"
        | "map_file"
        | "kind"
        | "d90_status"
        | "d90_95_status"
        | "sweep" => "none",
        _ => "",
    };
    if !by_name.is_empty() {
        return Some(by_name);
    }
    let name = name
        .strip_prefix("tested_")
        .filter(|s| !s.is_empty())
        .unwrap_or(name);
    // Longest suffix first: `_mps2` before `_mps` before `_s`.
    const SUFFIXES: [(&str, &str); 9] = [
        ("_mps2", "m/s^2"),
        ("_mps", "m/s"),
        ("_kmh", "km/h"),
        ("_hz", "Hz"),
        ("_kg", "kg"),
        ("_m", "m"),
        ("_s", "s"),
        ("_n", "N"),
        ("_c", "degC"),
    ];
    SUFFIXES
        .iter()
        .find(|(s, _)| name.ends_with(s))
        .map(|&(_, u)| u)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suffixes_give_si_units_and_listed_names_theirs() {
        for (name, unit) in [
            ("front_bogie_acc_mps2", "m/s^2"),
            ("speed_mps", "m/s"),
            ("speed_kmh", "km/h"),
            ("time_s", "s"),
            ("damage_x_m", "m"),
            ("pseudo_freq_hz", "Hz"),
            ("wheel1_contact_force_n", "N"),
            ("tested_payload_kg", "kg"),
            ("tested_temperature_c", "degC"),
            ("di", "m/s^2"),
            ("threshold", "m/s^2"),
            ("pod", "1"),
            ("damage_label", "none"),
        ] {
            assert_eq!(unit_of(name), Some(unit), "{name}");
        }
        assert_eq!(unit_of("no_such_thing"), None);
    }
}
