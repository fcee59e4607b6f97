//! Every physical parameter of the train–track–bridge model, with the paper's values as
//! defaults (Bowe, Quirke, Cantero & OBrien 2015, Tables 1–3; DESIGN.md §2).
//!
//! These are plain, already-validated numbers in SI units. Reading them from TOML (with
//! file/line errors) lives in `study::model_spec`; building matrices from them lives in the
//! other files of [`crate::model`].

/// The 10-DOF "half-car" vehicle (paper Table 1, Chinese Star power car).
///
/// DOFs: body bounce and pitch, two bogies' bounce and pitch, four wheels' vertical
/// displacement. Wheel 1 leads; axle offsets are measured backwards from the leading wheel.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleParams {
    /// Mass of one wheel (wheelset share), kg. Table 1: 1843.5.
    pub wheel_mass_kg: f64,
    /// Mass of one bogie, kg. Table 1: 5630.8.
    pub bogie_mass_kg: f64,
    /// Pitch moment of inertia of one bogie, kg·m². Table 1: 9487.
    pub bogie_inertia_kgm2: f64,
    /// Mass of the car body, kg. Table 1: 59364.2.
    pub body_mass_kg: f64,
    /// Pitch moment of inertia of the car body, kg·m². Table 1: 1.723e6.
    pub body_inertia_kgm2: f64,
    /// Primary suspension stiffness per wheel, N/m. Table 1: 4.7992e6.
    pub primary_stiffness_npm: f64,
    /// Primary suspension damping per wheel, N·s/m. Table 1: 60e3.
    pub primary_damping_nspm: f64,
    /// Secondary suspension stiffness per bogie, N/m. Table 1: 1.7716e6.
    pub secondary_stiffness_npm: f64,
    /// Secondary suspension damping per bogie, N·s/m. Table 1: 90e3.
    pub secondary_damping_nspm: f64,
    /// Distance between the two bogie centres, m. Table 1: 11.46.
    pub bogie_spacing_m: f64,
    /// Distance between the two axles of a bogie, m. Table 1: 3.
    pub axle_spacing_m: f64,
    /// Overhang of the body beyond the outer axles, front and back, m. Table 1: 3.
    /// Geometry only (it sets the train length); it carries no stiffness.
    pub overhang_m: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        // Bowe et al. 2015, Table 1.
        Self {
            wheel_mass_kg: 1843.5,
            bogie_mass_kg: 5630.8,
            bogie_inertia_kgm2: 9487.0,
            body_mass_kg: 59364.2,
            body_inertia_kgm2: 1.723e6,
            primary_stiffness_npm: 4.7992e6,
            primary_damping_nspm: 60e3,
            secondary_stiffness_npm: 1.7716e6,
            secondary_damping_nspm: 90e3,
            bogie_spacing_m: 11.46,
            axle_spacing_m: 3.0,
            overhang_m: 3.0,
        }
    }
}

impl VehicleParams {
    /// Offsets of the four wheels behind the leading wheel, m: `[0, a, b, b + a]` with
    /// `a` the axle spacing and `b` the bogie spacing (x₂ = x₁ − 3, x₃ = x₁ − 11.46,
    /// x₄ = x₁ − 14.46 for the paper's car).
    pub fn wheel_offsets_m(&self) -> [f64; 4] {
        let a = self.axle_spacing_m;
        let b = self.bogie_spacing_m;
        [0.0, a, b, b + a]
    }

    /// Total mass of the vehicle, kg (body + 2 bogies + 4 wheels).
    pub fn total_mass_kg(&self) -> f64 {
        self.body_mass_kg + 2.0 * self.bogie_mass_kg + 4.0 * self.wheel_mass_kg
    }

    /// Length of one car over its body, m: the distance from one car's leading wheel to the
    /// next car's in a train, `axle_spacing + bogie_spacing + 2·overhang` (20.46 m for the
    /// paper's car).
    pub fn car_length_m(&self) -> f64 {
        self.axle_spacing_m + self.bogie_spacing_m + 2.0 * self.overhang_m
    }
}

/// The track (paper Table 2). Values the paper marks "per rail" are already doubled here for
/// the planar model.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackParams {
    /// Rail Young's modulus, Pa. Table 2: 2.059e11.
    pub rail_youngs_modulus_pa: f64,
    /// Rail second moment of area, both rails, m⁴. Table 2: 2 × 3.217e-5.
    pub rail_second_moment_m4: f64,
    /// Rail mass per unit length, both rails, kg/m. Table 2: 2 × 60.64.
    pub rail_mass_per_length_kgpm: f64,
    /// Rail pad stiffness (rail–sleeper), N/m. Table 2: 6.5e7.
    pub pad_stiffness_npm: f64,
    /// Rail pad damping, N·s/m. Table 2: 7.5e4.
    pub pad_damping_nspm: f64,
    /// Sleeper mass (both half-sleepers), kg. Table 2: 2 × 125.5.
    pub sleeper_mass_kg: f64,
    /// Sleeper spacing, m. Table 2: 0.545. Rail elements are half of it.
    pub sleeper_spacing_m: f64,
    /// Ballast stiffness (sleeper–ballast mass), N/m. Table 2: 137.75e6.
    pub ballast_stiffness_npm: f64,
    /// Ballast damping, N·s/m. Table 2: 5.88e4.
    pub ballast_damping_nspm: f64,
    /// Ballast mass per sleeper, kg. Table 2: 531.4.
    pub ballast_mass_kg: f64,
    /// Sub-ballast stiffness (ballast mass–ground), N/m. Table 2: 77.5e6.
    pub subballast_stiffness_npm: f64,
    /// Sub-ballast damping, N·s/m. Table 2: 3.115e4.
    pub subballast_damping_nspm: f64,
    /// Beam–sleeper pad stiffness on the bridge (no ballast there), N/m. Table 2: 77.5e6.
    pub beam_pad_stiffness_npm: f64,
    /// Beam–sleeper pad damping, N·s/m. Table 2: 90e3.
    pub beam_pad_damping_nspm: f64,
    /// Rail modelled before the bridge's left support, m **(choice)**: long enough that the
    /// whole vehicle starts on track (the leading wheel starts `approach_m` before the bridge)
    /// and doubling it changes the bogie signal by < 1 %.
    pub margin_before_m: f64,
    /// Rail modelled after the bridge's right support, m **(choice)**, same rule. The vehicle
    /// keeps moving during the free vibration, so this must also hold the leading wheel's
    /// final position (≈ 48 m past the support for the paper pass; more at higher speed or
    /// longer free vibration — the solver says how much is needed when it is too short).
    pub margin_after_m: f64,
    /// Where the two sleepers over the bridge bearings (x = 0 and x = L) rest: on the bridge,
    /// through the beam–sleeper pad to the fixed support (the default, as in Cantero's TTB-2D),
    /// or on ballast like the sleepers of the approach track.
    pub bearing_sleepers: BearingSleepers,
}

/// Where the sleepers over the bridge bearings rest ([`TrackParams::bearing_sleepers`]).
///
/// The track has a sleeper every `sleeper_spacing_m`, one above each bearing. The paper's
/// model (Cantero's TTB-2D, which Bowe et al. 2015 ran) puts all of them from x = 0 to x = L on
/// the beam, the two over the bearings joined through the beam pad to the fixed support: 38
/// sleepers on the paper's bridge. Putting those two on ballast instead moves the stiffness
/// step at each abutment one sleeper bay (0.545 m) onto the bridge and changes the healthy
/// front-bogie acceleration by ≈ 38 % RMS below 15 Hz within ±5 m of the bridge ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BearingSleepers {
    /// On the beam pad over the fixed support (TTB-2D; the default).
    #[default]
    Bridge,
    /// On ballast and sub-ballast, like the approach track (this crate's choice before 0.2).
    Ballast,
}

impl Default for TrackParams {
    fn default() -> Self {
        // Bowe et al. 2015, Table 2 (per-rail values doubled for the planar model).
        Self {
            rail_youngs_modulus_pa: 2.059e11,
            rail_second_moment_m4: 2.0 * 3.217e-5,
            rail_mass_per_length_kgpm: 2.0 * 60.64,
            pad_stiffness_npm: 6.5e7,
            pad_damping_nspm: 7.5e4,
            sleeper_mass_kg: 2.0 * 125.5,
            sleeper_spacing_m: 0.545,
            ballast_stiffness_npm: 137.75e6,
            ballast_damping_nspm: 5.88e4,
            ballast_mass_kg: 531.4,
            subballast_stiffness_npm: 77.5e6,
            subballast_damping_nspm: 3.115e4,
            beam_pad_stiffness_npm: 77.5e6,
            beam_pad_damping_nspm: 90e3,
            // Measured (solver::pass margin probe, paper pass): 40/60 → 80/120 m changes the
            // front-bogie signal by 0.002 % of its peak, 30/55 m by 0.04 %.
            margin_before_m: 30.0,
            margin_after_m: 60.0,
            bearing_sleepers: BearingSleepers::Bridge,
        }
    }
}

/// The simply supported bridge beam (paper Table 3).
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeParams {
    /// Young's modulus, Pa. Table 3: 25e9.
    pub youngs_modulus_pa: f64,
    /// Second moment of area, m⁴. Table 3: 1.46.
    pub second_moment_m4: f64,
    /// Mass per unit length, kg/m. Table 3: 17777.
    pub mass_per_length_kgpm: f64,
    /// Number of beam elements; each equals a rail element (half a sleeper spacing), so the
    /// span is `elements × sleeper_spacing / 2` = 74 × 0.2725 = 20.165 m. Paper §2.3: 74.
    pub elements: usize,
    /// Rayleigh damping ratio on the first two modes. Table 3: 0.01.
    pub damping_ratio: f64,
}

impl Default for BridgeParams {
    fn default() -> Self {
        // Bowe et al. 2015, Table 3 and §2.3.
        Self {
            youngs_modulus_pa: 25e9,
            second_moment_m4: 1.46,
            mass_per_length_kgpm: 17777.0,
            elements: 74,
            damping_ratio: 0.01,
        }
    }
}

/// How a pass is integrated in time.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationParams {
    /// Time step, s **(choice)**: 1.25 ms (DESIGN.md §3: the paper's scale band 10–50 then
    /// maps to 20–4 Hz).
    pub dt_s: f64,
    /// Vehicle speed, m/s. Paper §4: 120 km/h.
    pub speed_mps: f64,
    /// Distance from the leading wheel to the left support at t = 0, m. Paper §2.4: 10.
    pub approach_m: f64,
    /// Free-vibration time after the last wheel leaves the bridge, s. DESIGN.md §2: 1.
    pub free_vibration_s: f64,
    /// Newmark γ. Newmark (1959) average acceleration: 1/2.
    pub newmark_gamma: f64,
    /// Newmark β. Newmark (1959) average acceleration: 1/4.
    pub newmark_beta: f64,
    /// Keep the convective wheel terms (N′·v, N″·v²) of the moving contact.
    pub convective_terms: bool,
    /// Apply the vehicle's weight (the static initial state is the vehicle's weight on the
    /// track; off, the pass starts from rest with no load at all).
    pub gravity: bool,
    /// Gravitational acceleration, m/s².
    pub gravity_mps2: f64,
    /// Also load the track and bridge with their own weight, so that the rail follows the
    /// structure's dead-load sag (≈ 10 mm at midspan on the paper's bridge) and the vehicle
    /// rides through that dip. Off by default: track is laid, tamped and surveyed on the
    /// structure after it carries its own weight, so the rail is level in the dead-load state
    /// and the dynamic problem is solved about that state (exact, the system being linear; as
    /// in the paper's model, Cantero's TTB-2D). On reproduces this crate's results before 0.2
    /// (DESIGN.md once asked for "gravity on every mass").
    pub structure_self_weight: bool,
}

/// km/h → m/s: 1 km/h = 1/3.6 m/s exactly, by definition.
pub fn kmh_to_mps(v: f64) -> f64 {
    v / 3.6
}

/// m/s → km/h for messages and output columns, rounded to 1e-9 km/h so that a speed given in
/// km/h comes back as written (120 km/h → 33.333…336 m/s → 120, not 120.00000000000001).
pub fn mps_to_kmh(v: f64) -> f64 {
    (v * 3.6 * 1e9).round() / 1e9
}

impl Default for SimulationParams {
    fn default() -> Self {
        Self {
            dt_s: 1.25e-3,
            speed_mps: kmh_to_mps(120.0),
            approach_m: 10.0,
            free_vibration_s: 1.0,
            newmark_gamma: 0.5,
            newmark_beta: 0.25,
            convective_terms: true,
            gravity: true,
            gravity_mps2: 9.81,
            structure_self_weight: false,
        }
    }
}

/// Damage: a loss `level` of section depth in chosen beam elements (1-based, 1..=elements).
/// The element's second moment of area becomes `I·(1 − level)³`; its mass is unchanged
/// (DESIGN.md §2, **choice**). Several zones may carry different levels.
///
/// Damage changes the beam's damping too: the Rayleigh coefficients are fitted to the bridge's
/// damping ratio on the *damaged* beam's first two modes (as TTB-2D does), so `C` follows `K`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Damage {
    /// Damaged zones; empty means a healthy bridge.
    pub zones: Vec<DamageZone>,
    /// The damage arose after the track was levelled on the healthy structure: the damaged
    /// structure's extra dead-load deflection at the rail, u_dead(damaged) − u_dead(healthy),
    /// becomes a rail profile that every pass rides over (`solver::dead_load_sag`). Off, the
    /// rail is level in the damaged structure's dead-load state too (re-levelled track, or a
    /// purely dynamic view of the damage).
    pub dead_load_sag: bool,
}

/// One damaged zone: the same depth loss in each listed element.
#[derive(Debug, Clone, PartialEq)]
pub struct DamageZone {
    /// Depth loss α in [0, 1).
    pub level: f64,
    /// 1-based element numbers.
    pub elements: Vec<usize>,
}

impl Damage {
    /// A healthy bridge.
    pub fn none() -> Self {
        Self::default()
    }

    /// One zone of depth loss `level` over `elements` (1-based).
    pub fn single(level: f64, elements: &[usize]) -> Self {
        Self {
            zones: vec![DamageZone {
                level,
                elements: elements.to_vec(),
            }],
            dead_load_sag: false,
        }
    }

    /// Whether any element loses stiffness.
    pub fn is_healthy(&self) -> bool {
        self.zones
            .iter()
            .all(|z| z.level == 0.0 || z.elements.is_empty())
    }

    /// Stiffness factor `(1 − α)³` of element `element` (1-based); 1 when undamaged. If
    /// zones overlap, their depth losses compound: `Π (1 − αᵢ)³`.
    pub fn stiffness_factor(&self, element: usize) -> f64 {
        self.zones
            .iter()
            .filter(|z| z.elements.contains(&element))
            .map(|z| (1.0 - z.level).powi(3))
            .product()
    }
}

/// A train of identical cars ([`crate::model::train`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainParams {
    /// Number of cars, each the vehicle of [`VehicleParams`], ≥ 1. Paper: 1 (the power car
    /// alone).
    pub cars: usize,
}

impl Default for TrainParams {
    fn default() -> Self {
        Self { cars: 1 }
    }
}

/// The whole model: what `--model FILE` and a study's `[vehicle]`, `[track]`, `[bridge]`,
/// `[simulation]`, `[train]` sections override.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelParams {
    pub vehicle: VehicleParams,
    pub track: TrackParams,
    pub bridge: BridgeParams,
    pub simulation: SimulationParams,
    pub train: TrainParams,
}

impl ModelParams {
    /// Length of one rail (and beam) element, m: half a sleeper spacing (paper §2.2).
    pub fn element_length_m(&self) -> f64 {
        self.track.sleeper_spacing_m / 2.0
    }

    /// The discretised bridge span, m (74 × 0.2725 = 20.165 m by default).
    pub fn span_m(&self) -> f64 {
        self.bridge.elements as f64 * self.element_length_m()
    }

    /// The shortest track margins (before, after the bridge), m, that a pass at up to
    /// `max_speed_mps` of this model's train needs (the solver's own rule, `solver::pass`):
    /// the last wheel starts `approach + train length` before the left support, the leading
    /// wheel ends `train length + v·free_vibration` (plus a step) past the right support, and a
    /// clearance of 4 rail elements is kept from each clamped rail end. For the paper pass:
    /// 25.6 m and 48.9 m (the defaults are 30 and 60).
    pub fn required_margins_m(&self, max_speed_mps: f64) -> (f64, f64) {
        let v = &self.vehicle;
        let cars = self.train.cars.max(1) as f64;
        let train = (cars - 1.0) * v.car_length_m() + v.bogie_spacing_m + v.axle_spacing_m;
        let clear = 4.0 * self.element_length_m();
        let s = &self.simulation;
        let before = s.approach_m + train + clear;
        let after = train + max_speed_mps * (s.free_vibration_s + s.dt_s) + clear;
        (before, after)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_given_in_kmh_come_back_as_written() {
        for kmh in [80.0, 100.0, 120.0, 160.0, 250.0, 300.0, 72.5] {
            assert_eq!(mps_to_kmh(kmh_to_mps(kmh)), kmh);
        }
        // Not the plain product, which is off by one unit in the last place.
        assert_ne!(kmh_to_mps(120.0) * 3.6, 120.0);
        assert_eq!(kmh_to_mps(36.0), 10.0);
    }

    #[test]
    fn paper_span_and_first_frequency() {
        let m = ModelParams::default();
        assert!((m.span_m() - 20.165).abs() < 1e-12);
        // Euler–Bernoulli simply supported beam: f1 = π/(2L²)·√(EI/μ) = 5.5353 Hz (DESIGN §2).
        let b = &m.bridge;
        let f1 = std::f64::consts::PI / (2.0 * m.span_m().powi(2))
            * (b.youngs_modulus_pa * b.second_moment_m4 / b.mass_per_length_kgpm).sqrt();
        assert!((f1 - 5.5353).abs() < 5e-4, "f1 = {f1}");
    }

    #[test]
    fn damage_factor_is_cubic_in_depth_loss() {
        let d = Damage::single(0.1, &[22, 23]);
        assert!((d.stiffness_factor(22) - 0.729).abs() < 1e-12);
        assert_eq!(d.stiffness_factor(21), 1.0);
    }
}
