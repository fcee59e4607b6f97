//! A study file of a recorded fleet (`driveby detect --calibrate-study`): the fleet's size,
//! speed spread and pass-to-pass scatter (`recording::calibrate`) written as a robustness
//! study, so that a user can ask what damage this fleet would detect on a bridge.
//!
//! The fleet gives `[variability] baseline_passes` (K), `speed_kmh = { mean, std }` (or a
//! fixed speed when the passes do not differ), `[analysis] domain = "position"` and
//! `[noise] levels = [ε̂]`. Everything the recordings cannot tell — the bridge, the damage
//! grid and location, the scales, the Monte Carlo effort — is the paper's default, written out
//! for the user to edit. ε̂ lumps measurement noise with every other pass-to-pass difference
//! (speed effects included), so a study that also varies the speed counts the speed twice: its
//! detectability is a conservative bound.

use crate::model::mps_to_kmh;
use crate::recording::calibrate::FleetEstimate;

/// The study text for `fleet`, recorded in `source` (named in its header comment).
pub fn fleet_study(fleet: &FleetEstimate, source: &str) -> String {
    let sig = |v: f64| format!("{}", (v * 1e4).round() / 1e4);
    let speed = if fleet.speed_std_mps.is_finite() && fleet.speed_std_mps > 0.0 {
        format!(
            "{{ mean = {}, std = {} }}",
            sig(mps_to_kmh(fleet.speed_mean_mps)),
            sig(mps_to_kmh(fleet.speed_std_mps))
        )
    } else {
        sig(mps_to_kmh(fleet.speed_mean_mps))
    };
    let noise = if fleet.noise_level.is_finite() {
        format!("[{}]", sig(fleet.noise_level))
    } else {
        // One pass has no scatter: the sensor's noise is unknown.
        "[0.0]".to_string()
    };
    format!(
        "# A study of the fleet recorded in {source} (driveby detect --calibrate-study).\n\
         # From the recordings: {k} baseline passes, their speeds ({min}-{max} km/h) and their\n\
         # pass-to-pass scatter as a noise level (it lumps sensor noise with every other\n\
         # difference between passes, speed effects included: a conservative bound).\n\
         # The bridge, the damage grid and location, the scales and the Monte Carlo effort\n\
         # are the paper's defaults: edit them for this bridge.\n\
         name = \"fleet\"\n\
         seed = 1\n\
         realisations = 200\n\
         null_pairs = 200\n\
         false_alarm_rate = 0.05\n\
         \n\
         [damage]\n\
         levels = [0.0, 0.05, 0.1, 0.2, 0.3]\n\
         locations = [[22, 23]]\n\
         \n\
         [noise]\n\
         levels = {noise}\n\
         reference = \"std\"\n\
         \n\
         [wavelet]\n\
         scales = {{ start = 10, end = 50, step = 2 }}\n\
         method = \"direct\"\n\
         \n\
         [variability]\n\
         baseline_passes = {k}\n\
         speed_kmh = {speed}\n\
         \n\
         [analysis]\n\
         domain = \"position\"\n",
        k = fleet.passes,
        min = sig(mps_to_kmh(fleet.speed_min_mps)),
        max = sig(mps_to_kmh(fleet.speed_max_mps)),
    )
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::noise::factors::Distribution;
    use crate::study::from_toml_str;

    fn fleet(passes: usize, std_kmh: f64, noise: f64) -> FleetEstimate {
        FleetEstimate {
            passes,
            scatter_rms_mps2: 0.01,
            mean_signal_std_mps2: 0.1,
            noise_level: noise,
            speed_mean_mps: 118.5 / 3.6,
            speed_std_mps: std_kmh / 3.6,
            speed_min_mps: 114.0 / 3.6,
            speed_max_mps: 123.0 / 3.6,
        }
    }

    #[test]
    fn the_fleet_study_validates_and_carries_the_fleet() {
        let text = fleet_study(&fleet(12, 2.5, 0.031), "rec/");
        let s = from_toml_str(&text, Path::new("fleet.toml")).expect("a valid study");
        let v = s.variability.as_ref().expect("[variability]");
        assert_eq!(v.baseline_passes, 12);
        match &v.speed_mps {
            Distribution::Normal { mean, std, .. } => {
                assert!((mean * 3.6 - 118.5).abs() < 1e-9, "{mean}");
                assert!((std * 3.6 - 2.5).abs() < 1e-9, "{std}");
            }
            other => panic!("speed {other:?}"),
        }
        assert_eq!(s.noise_levels, vec![0.031]);
        assert!(text.contains("recorded in rec/"));
        // A fleet at one speed: the speed is fixed.
        let text = fleet_study(&fleet(3, 0.0, 0.02), "rec/");
        let s = from_toml_str(&text, Path::new("fleet.toml")).expect("a valid study");
        assert!(s.variability.as_ref().unwrap().speed_mps.is_fixed());
    }
}
