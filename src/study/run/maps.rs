//! The difference maps written to `scalograms.parquet` and plotted (the paper's Figures 5,
//! 6 and 8): for each damage level of `outputs.scalograms`, the noise-free map R_d of every
//! speed and location, and noisy examples — realisation 0 at each level of
//! `[outputs] noisy_maps` (default: [`noisy_map_level`]), formed literally as the direct path
//! forms it.

use super::monte_carlo::noisy_difference;
use super::passes::SpeedSetup;
use super::{Engine, RunError};
use crate::detect::indicator::peak_of_combination;
use crate::noise::stream::{Purpose, mean_unit_noise, unit_noise};
use crate::solver::PassRecord;
use crate::study::results::DifferenceMap;

/// The noise level of the noisy example map (the paper's Figure 8 uses 1 %): 1 % when the
/// grid has it, else the smallest non-zero level; `None` without noise.
fn noisy_map_level(levels: &[f64]) -> Option<f64> {
    // Bowe et al. 2015, Fig. 8: 1 % noise.
    if levels.contains(&0.01) {
        return Some(0.01);
    }
    levels
        .iter()
        .copied()
        .filter(|&e| e > 0.0)
        .min_by(f64::total_cmp)
}

impl Engine<'_> {
    /// The difference maps of `outputs.scalograms`: noise-free, and realisation 0 at each
    /// noise level of `outputs.noisy_maps` (default: [`noisy_map_level`]).
    pub(super) fn difference_maps(
        &self,
        setups: &[SpeedSetup],
        passes: &[PassRecord],
    ) -> Result<Vec<DifferenceMap>, RunError> {
        let study = self.study;
        let (seed, k) = (study.seed, study.baseline_passes as u64);
        let noisy: Vec<f64> = match &study.outputs.noisy_maps {
            Some(chosen) => chosen.iter().map(|&i| study.noise_levels[i]).collect(),
            None => noisy_map_level(&study.noise_levels).into_iter().collect(),
        };
        let mut maps = Vec::new();
        for (si, setup) in setups.iter().enumerate() {
            let (s_count, w) = (study.scales.len(), setup.window.len());
            let h = &passes[setup.healthy];
            let picked: Vec<_> = setup
                .cases
                .iter()
                .filter_map(|c| c.damage.map(|d| (c, d)))
                .filter(|(_, d)| study.outputs.scalograms.contains(&d.damage_index))
                .collect();
            if picked.is_empty() {
                continue;
            }
            let nb = mean_unit_noise(seed, Purpose::BaselineNoise, 0, k, setup.n);
            let nd = unit_noise(seed, Purpose::DamagedNoise, 0, 0, setup.n);
            for (case, d) in picked {
                let mut variants = vec![(0.0, None, case.map.clone())];
                for &eps in &noisy {
                    let sig: Vec<f64> =
                        noisy_difference(setup, passes, case, eps, (&nb, &nd)).collect();
                    let mut out = vec![0.0; s_count * w];
                    self.backend
                        .transform(&setup.plan, &sig, setup.window.clone(), &mut out)?;
                    variants.push((eps, Some(0), out));
                }
                for (eps, realisation, values) in variants {
                    let p = peak_of_combination(Some(&values), &[], s_count, w);
                    maps.push(DifferenceMap {
                        speed_index: si,
                        speed_mps: setup.speed_mps,
                        location_index: d.location_index,
                        damage_elements: study.damage_locations[d.location_index].elements.clone(),
                        damage_x_m: case.x_c,
                        damage_level: case.level,
                        noise_level: eps,
                        realisation,
                        scales: study.scales.clone(),
                        dt_s: h.dt_s,
                        window: setup.window.clone(),
                        time_s: h.time_s[setup.window.clone()].to_vec(),
                        bogie_x_m: h.front_bogie_x_m[setup.window.clone()].to_vec(),
                        values,
                        peak_value: p.value,
                        peak_scale_index: p.scale_index,
                        peak_column: p.sample,
                    });
                }
            }
        }
        Ok(maps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noisy_example_map_uses_1_percent_else_the_smallest_noise() {
        assert_eq!(noisy_map_level(&[0.0, 0.005, 0.01, 0.02]), Some(0.01));
        assert_eq!(noisy_map_level(&[0.0, 0.03, 0.02]), Some(0.02));
        assert_eq!(noisy_map_level(&[0.0]), None);
    }
}
