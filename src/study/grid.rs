//! The grid of a validated [`Study`]: one [`Scenario`] per combination of speed, damage
//! location, damage level and noise level, in a fixed order.
//!
//! **Order** (outermost first): speed, damage location, damage level, noise level; each axis
//! in the study's order (speeds, damage levels and noise levels ascending; locations as
//! written). So
//! `index = ((speed_index · L + location_index) · D + damage_index) · N + noise_index`
//! with L locations, D damage levels and N noise levels, and consecutive scenarios share
//! their clean pass except across a damage-level or location boundary.
//!
//! Damage level 0 is the healthy bridge: it appears once per location (a healthy control of
//! that location's curve) but is one clean pass per speed, see [`Study::clean_passes`].

use super::types::{DamageLocation, Method, Study};
use crate::model::mps_to_kmh;
use crate::wavelet::pseudo_frequency_hz;

/// One cell of the study grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scenario {
    /// Position in [`Study::scenarios`] (see the module docs for the order).
    pub index: usize,
    /// Index into [`Study::speeds_mps`].
    pub speed_index: usize,
    /// Vehicle speed, m/s.
    pub speed_mps: f64,
    /// Index into [`Study::damage_locations`].
    pub location_index: usize,
    /// Index into [`Study::damage_levels`].
    pub damage_index: usize,
    /// Depth loss α in [0, 1) of the location's elements.
    pub damage_level: f64,
    /// Index into [`Study::noise_levels`].
    pub noise_index: usize,
    /// Noise level ε (0.01 = 1 %).
    pub noise_level: f64,
}

impl Study {
    /// Every scenario of the grid, in the order of the module docs; `scenarios()[i].index
    /// == i`.
    pub fn scenarios(&self) -> Vec<Scenario> {
        let mut out = Vec::with_capacity(self.scenario_count());
        for (speed_index, &speed_mps) in self.speeds_mps.iter().enumerate() {
            for location_index in 0..self.damage_locations.len() {
                for (damage_index, &damage_level) in self.damage_levels.iter().enumerate() {
                    for (noise_index, &noise_level) in self.noise_levels.iter().enumerate() {
                        out.push(Scenario {
                            index: out.len(),
                            speed_index,
                            speed_mps,
                            location_index,
                            damage_index,
                            damage_level,
                            noise_index,
                            noise_level,
                        });
                    }
                }
            }
        }
        out
    }

    /// The number of scenarios: speeds × locations × damage levels × noise levels.
    pub fn scenario_count(&self) -> usize {
        self.speeds_mps.len()
            * self.damage_locations.len()
            * self.damage_levels.len()
            * self.noise_levels.len()
    }

    /// Distinct clean (noise-free) passes the grid needs: per speed, one healthy pass plus
    /// one per location and non-zero damage level. (The healthy pass serves level 0 of every
    /// location and the null distribution.)
    pub fn clean_passes(&self) -> usize {
        let damaged = self.damage_levels.iter().filter(|&&a| a > 0.0).count();
        self.speeds_mps.len() * (1 + self.damage_locations.len() * damaged)
    }

    /// The passes a run simulates: the clean passes of the grid, or, with `[variability]`,
    /// per configuration K baseline passes and one tested pass per damage case for every
    /// realisation and K + 1 passes per null pair (a configuration where nothing varies:
    /// the grid's clean passes; where only the site varies, a realisation's K baseline
    /// passes are one pass — `study::run::ensemble`).
    pub fn passes_to_simulate(&self) -> usize {
        let Some(v) = &self.variability else {
            return self.clean_passes();
        };
        let k = v.baseline_passes;
        let cases = self.clean_passes();
        v.configurations()
            .iter()
            .map(|c| {
                let per_pass_draws = c.varying.speed || c.varying.vehicle || c.varying.temperature;
                if !c.varying.any() {
                    cases
                } else if per_pass_draws {
                    self.realisations * (k + cases) + self.null_pairs * (k + 1)
                } else {
                    self.realisations * (1 + cases) + self.null_pairs * 2
                }
            })
            .sum()
    }

    /// The pass-count sweep's sentence of [`Study::summary`] (empty without `[passes]`): its
    /// points and their extra Monte Carlo cost, `indicators` being the study's own.
    fn describe_pass_sweep(&self, indicators: usize) -> String {
        let Some(p) = &self.passes else {
            return String::new();
        };
        let points = p.points(self.baseline_passes);
        let list = |v: &[usize]| {
            v.iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        };
        // Unit noise signals drawn per realisation: the study's K + 1, a point's K_b + K_t.
        let own = self.baseline_passes + 1;
        let slots: usize = points.iter().map(|q| q.baseline + q.tested).sum();
        format!(
            " Pass-count sweep: K_test in [{}] at a baseline of {}, K_baseline in [{}] at \
             one tested pass: {} more Monte Carlo points (each its own null pairs and \
             threshold), {} more damage indicators ({:.1}× the study's own) and {:.1}× the \
             study's unit-noise signals ({} per realisation and null pair over all points, \
             {own} for the study's own).",
            list(&p.tested),
            if self.baseline_passes == 1 {
                "1 pass".to_string()
            } else {
                format!("{} passes", self.baseline_passes)
            },
            list(&p.baseline),
            points.len(),
            points.len() * indicators,
            points.len() as f64,
            (own + slots) as f64 / own as f64,
            slots,
        )
    }

    /// The variability sentence of [`Study::summary`], empty without `[variability]`.
    fn describe_variability(&self) -> String {
        let Some(v) = &self.variability else {
            return String::new();
        };
        let names: Vec<String> = v.configurations().into_iter().map(|c| c.name).collect();
        let signal = match v.sensors {
            super::variability::Sensors::FrontBogie => "the front bogie's signal",
            super::variability::Sensors::EveryBogie => "every bogie's signal, averaged",
        };
        let domain = super::fields::Named::name(&v.domain);
        format!(
            " Variability: {n} configuration{s} ({list}); per realisation {k} baseline passes \
             and {cases} tested passes sharing their draws, per null pair {k1} passes; a train \
             of {cars} car{cs}, {signal}, compared in the {domain} domain.",
            n = names.len(),
            s = if names.len() == 1 { "" } else { "s" },
            list = names.join(", "),
            k = v.baseline_passes,
            cases = self.clean_passes(),
            k1 = v.baseline_passes + 1,
            cars = v.cars,
            cs = if v.cars == 1 { "" } else { "s" },
        )
    }

    /// A one-paragraph description of the study: the grid, the Monte Carlo effort, the
    /// scales and the backend (what `driveby validate` prints).
    pub fn summary(&self) -> String {
        let pct = |v: f64| format!("{}", tidy_pct(v));
        let span = |v: &[f64], f: &dyn Fn(f64) -> String, unit: &str| match v {
            [one] => format!("{}{unit}", f(*one)),
            [first, .., last] => format!("{}–{}{unit}", f(*first), f(*last)),
            [] => String::new(),
        };
        let kmh: Vec<f64> = self.speeds_mps.iter().map(|&v| mps_to_kmh(v)).collect();
        let plural =
            |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
        let locations: Vec<String> = self
            .damage_locations
            .iter()
            .map(DamageLocation::describe)
            .collect();
        let dt = self.model.simulation.dt_s;
        let freqs = match self.scales.as_slice() {
            [] => String::new(),
            [one] => format!("{} Hz", tidy3(pseudo_frequency_hz(*one, dt))),
            [first, .., last] => format!(
                "{}–{} Hz",
                tidy3(pseudo_frequency_hz(*first, dt)),
                tidy3(pseudo_frequency_hz(*last, dt))
            ),
        };
        let backend = self.backend.name();
        let method = match self.method {
            Method::CommonRandomNumbers => "crn (common random numbers)",
            Method::Direct => "direct",
        };
        let configurations = self
            .variability
            .as_ref()
            .map_or(1, |v| v.configurations().len());
        let indicators = configurations
            * (self.scenario_count() * self.realisations
                + self.speeds_mps.len() * self.noise_levels.len() * self.null_pairs);
        format!(
            "study `{name}` ({path}): {n} scenarios = {speeds} ({kmh} km/h) × {locs} ({loc_list}) \
             × {levels} ({lv} %) × {noises} ({nv} %, {reference} reference); {passes} \
             passes to simulate at dt = {dt} s; {real} per scenario and {nulls} \
             (false-alarm rate {alpha}, baseline of {baseline}, localisation tolerance {tol} m): \
             {indicators} damage indicators; {scales} ({sv} samples, {freqs}), {disc} \
             discretisation; backend {backend}, method {method}; seed {seed}.{scan}{variability}\
             {sweep}",
            name = self.name,
            path = self.source_path.display(),
            n = self.scenario_count(),
            speeds = plural(self.speeds_mps.len(), "speed", "speeds"),
            kmh = span(&kmh, &|v| format!("{}", tidy3(v)), ""),
            locs = plural(
                self.damage_locations.len(),
                "damage location",
                "damage locations"
            ),
            loc_list = locations.join(", "),
            levels = plural(self.damage_levels.len(), "damage level", "damage levels"),
            lv = span(&self.damage_levels, &pct, ""),
            noises = plural(self.noise_levels.len(), "noise level", "noise levels"),
            nv = span(&self.noise_levels, &pct, ""),
            reference = self.noise_reference.name(),
            passes = match self.variability {
                None => format!("{} clean", self.clean_passes()),
                Some(_) => format!("about {}", self.passes_to_simulate()),
            },
            real = plural(self.realisations, "realisation", "realisations"),
            nulls = plural(self.null_pairs, "null pair", "null pairs"),
            alpha = self.false_alarm_rate,
            baseline = plural(
                self.variability
                    .as_ref()
                    .map_or(self.baseline_passes, |v| v.baseline_passes),
                "pass",
                "passes"
            ),
            tol = self.localisation_tolerance_m,
            scales = plural(self.scales.len(), "scale", "scales"),
            sv = span(&self.scales, &|v| format!("{}", tidy3(v)), ""),
            disc = self.discretisation.name(),
            seed = self.seed,
            scan = match self.scan {
                None => " No scan.".to_string(),
                Some(b) => match b.levels {
                    super::BankLevels::Linear => format!(
                        " Scan: a linear bank of {} damage zones ({} template passes per speed).",
                        b.locations, b.locations
                    ),
                    super::BankLevels::Grid { count, max_level } => format!(
                        " Scan: a grid bank of {} damage zones × {count} levels up to {} % ({} \
                         template passes per speed).",
                        b.locations,
                        tidy_pct(max_level),
                        b.locations * count
                    ),
                },
            },
            variability = self.describe_variability(),
            sweep = self.describe_pass_sweep(indicators),
        )
    }
}

impl DamageLocation {
    /// `elements 22–23` (a contiguous run) or `elements 3, 7, 9`.
    pub fn describe(&self) -> String {
        let e = &self.elements;
        let contiguous = e.windows(2).all(|w| w[1] == w[0] + 1);
        match e.as_slice() {
            [one] => format!("element {one}"),
            [first, .., last] if contiguous => format!("elements {first}–{last}"),
            _ => {
                let list: Vec<String> = e.iter().map(|x| x.to_string()).collect();
                format!("elements {}", list.join(", "))
            }
        }
    }
}

/// A fraction in per cent, without float noise (0.07 → 7, not 7.000000000000001).
fn tidy_pct(v: f64) -> f64 {
    (v * 100.0 * 1e9).round() / 1e9
}

fn tidy3(v: f64) -> f64 {
    (v * 1e3).round() / 1e3
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::study::from_toml_str;

    fn study(src: &str) -> Study {
        from_toml_str(src, Path::new("g.toml")).unwrap()
    }

    #[test]
    fn grid_is_speed_location_damage_noise_outermost_first() {
        let s = study(
            "speeds_kmh = [80, 120]\n[damage]\nlevels = [0, 0.1, 0.2]\n\
             locations = [[10, 11], [22, 23]]\n[noise]\nlevels = [0, 0.02]\n",
        );
        let grid = s.scenarios();
        assert_eq!(grid.len(), 2 * 2 * 3 * 2);
        assert_eq!(s.scenario_count(), grid.len());
        // The order written out as nested loops, independently of `scenarios`.
        let mut i = 0;
        for (si, kmh) in [80.0, 120.0].into_iter().enumerate() {
            for li in 0..2 {
                for (di, d) in [0.0, 0.1, 0.2].into_iter().enumerate() {
                    for (ni, n) in [0.0, 0.02].into_iter().enumerate() {
                        let g = grid[i];
                        assert_eq!(g.index, i);
                        assert_eq!(
                            (
                                g.speed_index,
                                g.location_index,
                                g.damage_index,
                                g.noise_index
                            ),
                            (si, li, di, ni),
                            "scenario {i}"
                        );
                        assert!((g.speed_mps - kmh / 3.6).abs() < 1e-12, "scenario {i}");
                        assert_eq!((g.damage_level, g.noise_level), (d, n), "scenario {i}");
                        i += 1;
                    }
                }
            }
        }
        // Per speed: one healthy pass + 2 locations × 2 non-zero levels.
        assert_eq!(s.clean_passes(), 2 * (1 + 2 * 2));
    }

    #[test]
    fn a_variability_study_counts_its_passes_per_configuration() {
        let s = study(
            "realisations = 3\nnull_pairs = 20\n[damage]\nlevels = [0, 0.1, 0.2]\n\
             locations = [[22, 23]]\n[variability]\nbaseline_passes = 2\nfactorial = true\n\
             speed_kmh = { mean = 120, std = 2 }\n[variability.track_profile]\n\
             spectrum = \"fra:5\"\n",
        );
        // Tested passes per realisation: healthy + 2 damaged.
        let none = 3;
        // R·(K + 3) + N·(K + 1).
        let speed = 3 * (2 + 3) + 20 * (2 + 1);
        // The K baseline passes over one site are one pass: R·(1 + 3) + N·2.
        let profile = 3 * (1 + 3) + 20 * 2;
        assert_eq!(s.passes_to_simulate(), none + speed + profile + speed);
        let text = s.summary();
        assert!(text.contains("about 205 passes to simulate"), "{text}");
        assert!(
            text.contains("4 configurations (none, speed, track_profile, all)"),
            "{text}"
        );
        assert!(text.contains("baseline of 2 passes"), "{text}");
    }

    #[test]
    fn location_description() {
        let l = DamageLocation {
            elements: vec![22, 23],
        };
        assert_eq!(l.describe(), "elements 22–23");
        let l = DamageLocation {
            elements: vec![3, 7],
        };
        assert_eq!(l.describe(), "elements 3, 7");
    }

    #[test]
    fn summary_names_the_grid_and_effort() {
        let s =
            study("realisations = 100\n[damage]\nlevels = [0, 0.1]\n[noise]\nlevels = [0.01]\n");
        let text = s.summary();
        for part in [
            "2 scenarios = 1 speed (120 km/h)",
            "2 clean passes",
            "100 realisations per scenario and 100 null pairs",
            "41 scales (10–50 samples, 20–4 Hz)",
            "backend auto",
            "Scan: a linear bank of 30 damage zones (30 template passes per speed).",
        ] {
            assert!(text.contains(part), "missing {part:?} in {text}");
        }
        let grid = study("[damage]\nlevels = [0, 0.1]\n[scan]\nlocations = 4\nlevels = 3\n");
        let text = grid.summary();
        assert!(
            text.contains(
                "Scan: a grid bank of 4 damage zones × 3 levels up to 10 % (12 template passes \
                 per speed)."
            ),
            "{text}"
        );
        let off = study("[scan]\nenabled = false\n");
        assert!(off.summary().contains(" No scan."));
    }
}
