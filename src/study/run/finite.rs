//! The engine's one guard against overflow: before a speed's results are tabulated, every
//! threshold τ(ε), every damage indicator and every noise-free peak must be finite. Finite
//! inputs can still overflow (an absolute noise of 5e307 m/s² makes DI = inf), and a
//! non-finite DI would be silently counted as detected or not; the run stops instead, naming
//! the first one (the treatment `driveby cwt` gives a non-finite coefficient). The plain
//! engine checks each speed ([`check`]), the ensemble engine each configuration
//! ([`check_numbers`]).

use super::RunError;
use super::passes::SpeedSetup;
use super::tabulate::{Cell, SpeedOutcome};
use crate::model::mps_to_kmh;
use crate::study::Study;

/// `Ok` when every number of `outcome` (speed `setup`) is finite.
///
/// # Errors
/// [`RunError::NonFinite`] naming the first threshold, noise-free peak or DI that is not.
pub(super) fn check(
    study: &Study,
    setup: &SpeedSetup,
    outcome: &SpeedOutcome,
) -> Result<(), RunError> {
    let levels: Vec<f64> = setup.cases.iter().map(|c| c.level).collect();
    let noise_free: Vec<f64> = setup.cases.iter().map(|c| c.peak.value).collect();
    let at = format!("at {:.2} km/h", mps_to_kmh(setup.speed_mps));
    check_numbers(
        study,
        &at,
        &outcome.tau,
        &levels,
        &noise_free,
        &outcome.cells,
    )
}

/// The same for a configuration of a variability study (`ensemble.rs`): `at` says where
/// (`in configuration 2`), `levels` and `noise_free` are per damage case, `cells` per
/// (case, noise level).
///
/// # Errors
/// [`RunError::NonFinite`] naming the first number that is not finite.
pub(super) fn check_numbers(
    study: &Study,
    at: &str,
    tau: &[f64],
    levels: &[f64],
    noise_free: &[f64],
    cells: &[Cell],
) -> Result<(), RunError> {
    let n_eps = study.noise_levels.len();
    let noise = |e: usize| format!("noise level {}", number(study.noise_levels[e]));
    if let Some((e, &value)) = tau.iter().enumerate().find(|(_, t)| !t.is_finite()) {
        return Err(RunError::NonFinite {
            what: format!("the detection threshold {at}, {}", noise(e)),
            value,
        });
    }
    for (c, level) in levels.iter().enumerate() {
        let level = format!("damage level {level}");
        if let Some(&value) = noise_free.get(c).filter(|v| !v.is_finite()) {
            return Err(RunError::NonFinite {
                what: format!("the noise-free damage indicator {at}, {level}"),
                value,
            });
        }
        for e in 0..n_eps {
            let Some(cell) = cells.get(c * n_eps + e) else {
                continue;
            };
            if let Some((r, &value)) = cell.di.iter().enumerate().find(|(_, d)| !d.is_finite()) {
                return Err(RunError::NonFinite {
                    what: format!(
                        "the damage indicator of realisation {r} {at}, {level}, {}",
                        noise(e)
                    ),
                    value,
                });
            }
        }
    }
    Ok(())
}

/// `v` as a message writes it: `0.01`, but `5e307` rather than 308 digits.
fn number(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn study() -> Study {
        let src = "name = \"f\"\nrealisations = 4\nnull_pairs = 32\nspeeds_kmh = [100]\n\
                   [damage]\nlevels = [0.0, 0.1]\nelements = [22, 23]\n\
                   [noise]\nlevels = [0.0, 0.01]\n";
        crate::study::from_toml_str(src, std::path::Path::new("f.toml")).unwrap()
    }

    fn cells(di: &[f64]) -> Vec<Cell> {
        (0..4)
            .map(|_| {
                let mut c = Cell::located(None, 1.0);
                c.di = di.to_vec();
                c
            })
            .collect()
    }

    #[test]
    fn the_first_non_finite_number_is_named_and_finite_ones_pass() {
        let s = study();
        let (levels, clean) = ([0.0, 0.1], [1.0, 2.0]);
        let ok = check_numbers(
            &s,
            "here",
            &[0.5, 0.6],
            &levels,
            &clean,
            &cells(&[1.0, 2.0]),
        );
        assert!(ok.is_ok());
        let err = check_numbers(
            &s,
            "here",
            &[0.5, f64::INFINITY],
            &levels,
            &clean,
            &cells(&[]),
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("threshold here, noise level 0.01") && err.contains("inf"),
            "{err}"
        );
        let err = check_numbers(
            &s,
            "here",
            &[0.5, 0.6],
            &levels,
            &[1.0, f64::NAN],
            &cells(&[]),
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("noise-free damage indicator here, damage level 0.1"),
            "{err}"
        );
        let mut c = cells(&[1.0, 2.0, 3.0]);
        c[3].di[2] = f64::NEG_INFINITY;
        let err = check_numbers(&s, "here", &[0.5, 0.6], &levels, &clean, &c)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("realisation 2 here, damage level 0.1, noise level 0.01"),
            "{err}"
        );
    }
}
