//! Figure file names that carry their values: `pod_vs_damage_120kmh_el22-23.png`,
//! `difference_map_120kmh_el22-23_damage10pct_noise1pct.png`. A group of rows is named by
//! its speed as written (km/h) and its damage label (`output::results::damage_label`: runs
//! of elements, `22-23+50-51`); a variability study's figure adds its configuration
//! (`pod_vs_damage_track_profile_120kmh_el22-23.png`). Names are ASCII: numbers outside
//! 10⁻⁴…10⁹ are written `1e306`.
//!
//! [`is_figure_name`] recognises every name a figure kind writes, in every format, and the
//! names of earlier versions (`pod_vs_damage_speed0_loc0.png`), so a new run removes them
//! from its folder as stale (`output::folder`).

/// A number in a file name: decimal, trailing zeros dropped (`120`, `112.5`, `0.5`), or
/// `1e306` / `1e-7` outside 10⁻⁴…10⁹; `nan`, `inf`.
pub fn file_number(v: f64) -> String {
    if v.is_nan() {
        return "nan".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf" } else { "-inf" }.into();
    }
    let a = v.abs();
    if a == 0.0 {
        return "0".into();
    }
    if (1e-4..1e9).contains(&a) {
        let t = format!("{v:.9}");
        let t = t.trim_end_matches('0').trim_end_matches('.');
        if t == "-0" { "0".into() } else { t.into() }
    } else {
        // Rust's `{:e}` is the shortest round trip: `1e306`, `1.5e-7`.
        format!("{v:e}")
    }
}

/// A fraction in per cent in a file name (`0.1` → `10`, `0.005` → `0.5`).
pub fn file_pct(fraction: f64) -> String {
    file_number(100.0 * fraction)
}

/// A configuration name made safe for a file name.
pub fn file_word(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// `_{kmh}kmh_el{label}` of a group.
pub fn place(kmh: f64, elements: &[usize]) -> String {
    format!(
        "_{}kmh_el{}",
        file_number(kmh),
        crate::output::results::damage_label(elements)
    )
}

/// `{base}[_{configuration}]_{kmh}kmh_el{label}`: a group's figure (the configuration only
/// when the study has several).
pub fn group_stem(base: &str, configuration: Option<&str>, kmh: f64, elements: &[usize]) -> String {
    let config = configuration.map_or(String::new(), |c| format!("_{}", file_word(c)));
    format!("{base}{config}{}", place(kmh, elements))
}

/// What follows `_{kmh}kmh_el{label}` at the start of `rest`, if it starts so.
pub fn after_place(rest: &str) -> Option<&str> {
    let rest = rest.strip_prefix('_')?;
    let at = rest.find("kmh_el")?;
    let number = &rest[..at];
    let numeric = |s: &str| {
        !s.is_empty()
            && (s
                .bytes()
                .all(|b| b.is_ascii_digit() || b"+-.e".contains(&b))
                || ["nan", "inf", "-inf"].contains(&s))
    };
    if !numeric(number) {
        return None;
    }
    let label = &rest[at + "kmh_el".len()..];
    let n = label
        .bytes()
        .take_while(|b| b.is_ascii_digit() || *b == b'-' || *b == b'+')
        .count();
    (n > 0 && label.as_bytes()[0].is_ascii_digit()).then(|| &label[n..])
}

/// Whether `stem` is `{base}[_{word}]_{kmh}kmh_el{label}` (a word of ASCII letters, digits,
/// `-` and `_`).
pub fn is_group_stem(stem: &str, base: &str) -> bool {
    let Some(rest) = stem.strip_prefix(base) else {
        return false;
    };
    if after_place(rest) == Some("") {
        return true;
    }
    // A configuration word, then the place: try each `_` that could start the place.
    let Some(r) = rest.strip_prefix('_') else {
        return false;
    };
    r.char_indices().any(|(i, c)| {
        c == '_'
            && i > 0
            && r[..i]
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
            && after_place(&r[i..]) == Some("")
    })
}

/// Whether `number` is a [`file_number`] followed by `pct`.
pub fn is_pct(s: &str) -> bool {
    s.strip_suffix("pct").is_some_and(|n| {
        !n.is_empty()
            && n.bytes()
                .all(|b| b.is_ascii_digit() || b"+-.e".contains(&b))
    })
}

/// The figure formats a name may end with.
const EXTENSIONS: [&str; 3] = [".png", ".svg", ".pdf"];

/// Whether `name` (a file name in a results folder) is one a figure writes: a stem of one of
/// `kinds`' figures, or of an earlier version, in a figure format.
pub fn is_figure_name(name: &str, kinds: &[super::FigureKind]) -> bool {
    let Some(stem) = EXTENSIONS.iter().find_map(|e| name.strip_suffix(e)) else {
        return false;
    };
    kinds.iter().any(|k| (k.is_stem)(stem)) || (name.ends_with(".png") && legacy_stem(stem))
}

/// The configuration names of a factorial variability study (`study::variability`), which
/// earlier versions put in figure names.
const FACTORIAL_NAMES: [&str; 7] = [
    "none",
    "speed",
    "vehicle",
    "temperature",
    "track_profile",
    "track_evolution",
    "all",
];

/// The figure names of driveby 0.2 before names carried values
/// (`pod_vs_damage_speed0_loc0`, `difference_map_speed0_loc0_damage10.0pct_noise0.00pct`).
fn legacy_stem(stem: &str) -> bool {
    fn speed_loc(rest: &str) -> Option<&str> {
        let number = |t: &str| -> Option<usize> {
            let n = t.bytes().take_while(u8::is_ascii_digit).count();
            (n > 0).then_some(n)
        };
        let t = rest.strip_prefix("_speed")?;
        let t = &t[number(t)?..];
        let t = t.strip_prefix("_loc")?;
        Some(&t[number(t)?..])
    }
    let group = |stem: &str, base: &str| {
        let places = |rest: &str| rest.is_empty() || speed_loc(rest).is_some_and(str::is_empty);
        stem.strip_prefix(base).is_some_and(|rest| {
            places(rest)
                || FACTORIAL_NAMES.iter().any(|n| {
                    rest.strip_prefix('_')
                        .and_then(|r| r.strip_prefix(n))
                        .is_some_and(places)
                })
        })
    };
    if group(stem, "pod_vs_damage")
        || group(stem, "detectability_map")
        || stem == "d90_by_configuration"
        || stem
            .strip_prefix("d90_by_configuration")
            .and_then(speed_loc)
            .is_some_and(str::is_empty)
    {
        return true;
    }
    let Some(tail) = stem.strip_prefix("difference_map").and_then(speed_loc) else {
        return false;
    };
    let Some((damage, noise)) = tail
        .strip_prefix("_damage")
        .and_then(|t| t.split_once("pct_noise"))
    else {
        return false;
    };
    let decimal = |v: &str| {
        let mut parts = v.splitn(2, '.');
        let digits = |p: Option<&str>| {
            p.is_some_and(|p| !p.is_empty() && p.bytes().all(|b| b.is_ascii_digit()))
        };
        digits(parts.next()) && digits(parts.next())
    };
    decimal(damage) && noise.strip_suffix("pct").is_some_and(decimal)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_in_names_are_short_ascii_decimals() {
        assert_eq!(file_number(120.0), "120");
        assert_eq!(file_number(112.5), "112.5");
        assert_eq!(file_pct(0.1), "10");
        assert_eq!(file_pct(0.005), "0.5");
        assert_eq!(file_pct(0.009000000000000001), "0.9");
        assert_eq!(file_number(1e306), "1e306");
        assert_eq!(file_number(f64::NAN), "nan");
    }

    #[test]
    fn group_names_carry_speed_and_elements() {
        assert_eq!(
            group_stem("pod_vs_damage", None, 120.0, &[22, 23]),
            "pod_vs_damage_120kmh_el22-23"
        );
        assert_eq!(
            group_stem("pod_vs_damage", Some("track_profile"), 80.5, &[22, 23, 50]),
            "pod_vs_damage_track_profile_80.5kmh_el22-23+50"
        );
        for yes in [
            "pod_vs_damage_120kmh_el22-23",
            "pod_vs_damage_track_profile_80.5kmh_el22-23+50",
            "pod_vs_damage_all_1e306kmh_el1",
        ] {
            assert!(is_group_stem(yes, "pod_vs_damage"), "{yes}");
        }
        for no in [
            "pod_vs_damage",
            "pod_vs_damage_120kmh",
            "pod_vs_damage_120kmh_el",
            "pod_vs_damage_120kmh_el22-23_copy",
            "pod_vs_damage_mine.png",
            "pod_vs_damage_xkmh_el2",
        ] {
            assert!(!is_group_stem(no, "pod_vs_damage"), "{no}");
        }
    }

    #[test]
    fn earlier_names_are_still_recognised() {
        for yes in [
            "pod_vs_damage",
            "pod_vs_damage_speed1_loc0",
            "detectability_map_all_speed0_loc1",
            "d90_by_configuration",
            "difference_map_speed0_loc0_damage10.0pct_noise0.00pct",
        ] {
            assert!(legacy_stem(yes), "{yes}");
        }
        assert!(!legacy_stem("my_plot"));
    }
}
