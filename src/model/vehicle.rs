//! The 10-DOF vehicle (paper Table 1, Figure 1): its 6 body/bogie DOFs as a small dense block
//! and the wheel attachment vectors.
//!
//! DOFs `q = [z_v, θ_v, z_b1, θ_b1, z_b2, θ_b2]`, z up, θ such that a point a distance `s`
//! *ahead* of a centre moves by `z + s·θ`. The four wheel DOFs are not unknowns here: each
//! wheel follows the rail under it, `z_wi = N(ξᵢ)·u_e` (DESIGN.md §2), and the solver couples
//! them in.
//!
//! - secondary suspension, bogie j at `s_j = ±b/2` from the body centre:
//!   elongation `δ = z_bj − z_v − s_j·θ_v`, energy `½k_s·δ²`, dissipation `½c_s·δ̇²`.
//! - primary suspension, wheel i on bogie j at `t_i = ±a/2` from the bogie centre:
//!   `δ = z_wi − e_iᵀq` with `e_i = ∂(z_bj + t_i·θ_bj)/∂q`. The vehicle-side part
//!   `k_p·e_i·e_iᵀ` (and `c_p·e_i·e_iᵀ`) is in [`Vehicle::k`] ([`Vehicle::c`]); the rail-side
//!   and coupling parts are added by the solver.

// Index loops mirror the matrix formulas in the docs; iterator rewrites would obscure them.
#![allow(clippy::needless_range_loop)]

use super::params::VehicleParams;

/// Number of body/bogie DOFs.
pub const NQ: usize = 6;

/// The assembled vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    /// Diagonal mass matrix of `q`.
    pub mass: [f64; NQ],
    /// Stiffness of `q`: secondary springs plus the vehicle side of the primary springs.
    pub k: [[f64; NQ]; NQ],
    /// Damping of `q`, same structure.
    pub c: [[f64; NQ]; NQ],
    /// Attachment vector `e_i` of each wheel's primary suspension on `q`.
    pub attach: [[f64; NQ]; 4],
    /// Offsets of the wheels behind wheel 1, m.
    pub wheel_offsets_m: [f64; 4],
    pub wheel_mass_kg: f64,
    pub primary_stiffness_npm: f64,
    pub primary_damping_nspm: f64,
    /// Total mass, kg.
    pub total_mass_kg: f64,
}

/// Index of the front bogie's bounce DOF in `q`.
pub const FRONT_BOGIE: usize = 2;
/// Index of the rear bogie's bounce DOF in `q`.
pub const REAR_BOGIE: usize = 4;
/// Index of the body's bounce DOF in `q`.
pub const BODY: usize = 0;

impl Vehicle {
    /// Builds the vehicle matrices from its parameters.
    pub fn new(p: &VehicleParams) -> Self {
        let mut k = [[0.0; NQ]; NQ];
        let mut c = [[0.0; NQ]; NQ];
        let add = |mat: &mut [[f64; NQ]; NQ], g: &[f64; NQ], s: f64| {
            for i in 0..NQ {
                for j in 0..NQ {
                    mat[i][j] += s * g[i] * g[j];
                }
            }
        };
        let half_b = p.bogie_spacing_m / 2.0;
        let half_a = p.axle_spacing_m / 2.0;
        // Secondary: bogie 1 (front) ahead of the body centre, bogie 2 behind.
        for (j, s) in [(0usize, half_b), (1, -half_b)] {
            let mut g = [0.0; NQ];
            g[2 + 2 * j] = 1.0;
            g[0] = -1.0;
            g[1] = -s;
            add(&mut k, &g, p.secondary_stiffness_npm);
            add(&mut c, &g, p.secondary_damping_nspm);
        }
        // Primary: wheels 1, 2 on bogie 1 (front, rear axle); 3, 4 on bogie 2.
        let mut attach = [[0.0; NQ]; 4];
        for (i, e) in attach.iter_mut().enumerate() {
            let j = i / 2;
            let t = if i % 2 == 0 { half_a } else { -half_a };
            e[2 + 2 * j] = 1.0;
            e[3 + 2 * j] = t;
            add(&mut k, e, p.primary_stiffness_npm);
            add(&mut c, e, p.primary_damping_nspm);
        }
        Self {
            mass: [
                p.body_mass_kg,
                p.body_inertia_kgm2,
                p.bogie_mass_kg,
                p.bogie_inertia_kgm2,
                p.bogie_mass_kg,
                p.bogie_inertia_kgm2,
            ],
            k,
            c,
            attach,
            wheel_offsets_m: p.wheel_offsets_m(),
            wheel_mass_kg: p.wheel_mass_kg,
            primary_stiffness_npm: p.primary_stiffness_npm,
            primary_damping_nspm: p.primary_damping_nspm,
            total_mass_kg: p.total_mass_kg(),
        }
    }

    /// Gravity load on `q`, N (positive up).
    pub fn gravity(&self, g: f64) -> [f64; NQ] {
        [
            -self.mass[0] * g,
            0.0,
            -self.mass[2] * g,
            0.0,
            -self.mass[4] * g,
            0.0,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rigid_vehicle_on_fixed_wheels_carries_its_weight_statically() {
        // With the wheels held at z = 0, K·q = F_gravity; each primary spring then carries
        // (m_b + m_v/2)/2·g (by symmetry of the paper's car) — an independent hand result.
        let p = VehicleParams::default();
        let v = Vehicle::new(&p);
        let f = v.gravity(9.81);
        let km = nalgebra::SMatrix::<f64, 6, 6>::from_fn(|i, j| v.k[i][j]);
        let q = km
            .lu()
            .solve(&nalgebra::SVector::<f64, 6>::from(f))
            .unwrap();
        for (i, e) in v.attach.iter().enumerate() {
            let zb: f64 = (0..6).map(|j| e[j] * q[j]).sum();
            let spring = -p.primary_stiffness_npm * zb;
            let expected = (p.bogie_mass_kg + p.body_mass_kg / 2.0) / 2.0 * 9.81;
            assert!(
                (spring - expected).abs() < 1e-8 * expected,
                "wheel {}: spring force {spring} N, expected {expected} N",
                i + 1
            );
        }
    }
}
