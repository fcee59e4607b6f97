//! One pass of the vehicle over the track and bridge, and the moving-force verification run.
//!
//! **Coupled equations** (DESIGN.md §2; Bowe et al. 2015 Eq. 2). Unknowns: track + bridge DOFs
//! `u` (banded, [`crate::model::track`]) and body/bogie DOFs `q` ([`crate::model::vehicle`]).
//! Wheel i follows the rail, `z_wi = nᵢᵀu` with `nᵢ = N(ξᵢ)` of the element under it at
//! `xᵢ(t) = x₁(0) + v·t − offsetᵢ`; so `ż_wi = nᵢᵀu̇ + v·nᵢ′ᵀu` and
//! `z̈_wi = nᵢᵀü + 2v·nᵢ′ᵀu̇ + v²·nᵢ″ᵀu` (the convective terms, dropped when
//! `simulation.convective_terms` is off). A rail profile r(x) ([`crate::model::profile`]; the
//! level rail by default) adds `r`, `v·r′` and `v²·r″` at each wheel to `z_w`, `ż_w`, `z̈_w`
//! (always, with or without the convective terms of `u`: they are the profile's excitation).
//! The wheel's equation,
//! `m_w·z̈_w = F_c − m_w·g − k_p·(z_w − eᵢᵀq) − c_p·(ż_w − eᵢᵀq̇)`, gives the contact force
//! `F_c` (positive in compression) that the rail receives as `−nᵢ·F_c`. Hence the moving
//! terms (per wheel):
//!
//! ```text
//! M_uu += m_w·n·nᵀ
//! C_uu += c_p·n·nᵀ + 2·m_w·v·n·n′ᵀ          C_uq += −c_p·n·eᵀ   C_qu += −c_p·e·nᵀ
//! K_uu += k_p·n·nᵀ + c_p·v·n·n′ᵀ + m_w·v²·n·n″ᵀ   K_uq += −k_p·n·eᵀ   K_qu += −k_p·e·nᵀ − c_p·v·e·n′ᵀ
//! F_u  += −m_w·g·n − n·(k_p·r + c_p·v·r′ + m_w·v²·r″)      F_q += e·(k_p·r + c_p·v·r′)
//! ```
//!
//! **Time stepping.** Newmark-β on the whole system ([`super::newmark`]) with the matrices at
//! `t_{n+1}`. The effective matrix splits into the constant banded `B = K + a₀M + a₁C` of the
//! track + bridge (factored once per pass), the constant vehicle block `V`, and the moving
//! coupling handled by the bordered update of [`super::coupling`]. Per step: one fused
//! `M·p_m + C·p_c` product ([`BandPair`]) of the predictors, the moving-contact terms on
//! ≤ 16 rail DOFs, one two-chain banded solve ([`TwoChain`]), the bordered update, and the
//! Newmark update, which also forms the next step's predictors in the same sweep
//! ([`NewmarkConstants::update_and_predict`]).
//!
//! **Dead-load state.** The rail is level in the dead-load state: track is laid and surveyed on
//! the structure after it carries its own weight. The system is linear, so the dynamic problem
//! is solved exactly about that state: the structure's own weight is not applied, and `u`
//! (hence `midspan_disp_m` and every displacement output) is measured from the dead-load
//! state. `simulation.structure_self_weight` applies it anyway (the rail then follows the
//! structure's self-weight sag, ≈ 10 mm at midspan on the paper's bridge — this crate's
//! behaviour before 0.2). Damage that arose after the track was levelled
//! ([`Damage::dead_load_sag`]) makes the damaged structure's extra dead-load deflection a rail
//! profile ([`super::dead_load::dead_load_sag`]).
//!
//! **Initial state.** The static solution `K₀·U₀ = F` (the vehicle's weight, the vehicle at
//! rest at its start, so without the convective terms), zero velocity and acceleration: the
//! four contact forces then sum to the vehicle's weight. **(choice)** With convective terms on,
//! the moving-contact terms are not in this equilibrium and start a small transient (front
//! bogie ≈ 0.03 m/s² in the paper pass, gone before the bridge); including them in the
//! static solve was tried and gives a larger one (0.15 m/s²), because its "equilibrium" holds
//! the wheel forces `m_w·v²·n″ᵀu` of a wheel running over a *static* deflection bowl.
//!
//! **Moving force** ([`simulate_moving_force`]): the bare beam, Rayleigh-damped, at rest, under
//! `−P·N(x)ᵀ` at `x = v·t` while `0 ≤ x ≤ L`, then free vibration.

// Index loops mirror the matrix formulas in the docs; iterator rewrites would obscure them.
#![allow(clippy::needless_range_loop)]

use super::SolverError;
use super::coupling::{Bordered, CouplingCoef, InverseColumns};
use super::dead_load::dead_load_sag;
use super::modes::rayleigh_coefficients;
use super::newmark::{BandedNewmark, NewmarkBeta, NewmarkConstants};
use super::record::{PassRecord, SolverWarning};
use crate::linalg::banded::{BandPair, BandedSym};
use crate::linalg::{F64x4, Lanes, TwoChain};
use crate::model::profile::RailProfile;
use crate::model::track::{BareBeam, LinePoint, TrackBridge, beam_point};
use crate::model::train::Train;
use crate::model::vehicle::{self, NQ};
use crate::model::{Damage, ModelParams};

/// A rail clearance kept between a wheel and a clamped rail end, in elements.
const END_CLEARANCE_ELEMENTS: f64 = 4.0;

fn check_params(model: &ModelParams) -> Result<(), SolverError> {
    let s = &model.simulation;
    let positive = [
        ("simulation.speed_mps", s.speed_mps),
        ("simulation.dt_s", s.dt_s),
        ("vehicle.wheel_mass_kg", model.vehicle.wheel_mass_kg),
        ("vehicle.body_mass_kg", model.vehicle.body_mass_kg),
        ("vehicle.bogie_mass_kg", model.vehicle.bogie_mass_kg),
        (
            "vehicle.primary_stiffness_npm",
            model.vehicle.primary_stiffness_npm,
        ),
        (
            "vehicle.secondary_stiffness_npm",
            model.vehicle.secondary_stiffness_npm,
        ),
        ("track.sleeper_spacing_m", model.track.sleeper_spacing_m),
    ];
    for (name, v) in positive {
        if !(v > 0.0 && v.is_finite()) {
            return Err(SolverError::InvalidModel(format!(
                "{name} must be positive and finite, got {v}"
            )));
        }
    }
    if !(s.free_vibration_s >= 0.0 && s.approach_m >= 0.0) {
        return Err(SolverError::InvalidModel(format!(
            "simulation.free_vibration_s and approach_m must be >= 0, got {} and {}",
            s.free_vibration_s, s.approach_m
        )));
    }
    if model.train.cars == 0 {
        return Err(SolverError::InvalidModel(
            "train.cars must be at least 1, got 0".into(),
        ));
    }
    if model.bridge.elements < 2 {
        return Err(SolverError::InvalidModel(format!(
            "bridge.elements must be >= 2, got {}",
            model.bridge.elements
        )));
    }
    Ok(())
}

fn step_count(duration_s: f64, dt: f64) -> usize {
    (duration_s / dt - 1e-9).ceil().max(1.0) as usize
}

fn dot_point<T: Lanes>(p: &LinePoint, v: &[f64; 4], x: &[T]) -> T {
    let mut s = T::default();
    for r in 0..4 {
        if let Some(d) = p.dofs[r] {
            s += x[d] * v[r];
        }
    }
    s
}

/// [`dot_point`] over lane `lane` of interleaved pairs (the predictors of `Coupled::p`).
fn dot_point_lane<T: Lanes>(p: &LinePoint, v: &[f64; 4], x: &[[T; 2]], lane: usize) -> T {
    let mut s = T::default();
    for r in 0..4 {
        if let Some(d) = p.dofs[r] {
            s += x[d][lane] * v[r];
        }
    }
    s
}

fn dot6<T: Lanes>(a: &[f64; NQ], b: &[T; NQ]) -> T {
    let mut s = T::default();
    for k in 0..NQ {
        s += b[k] * a[k];
    }
    s
}

/// The coupled track + bridge + train integrator (crate-internal; the public entry points
/// are [`simulate_pass`], [`simulate_passes_over`] and [`simulate_moving_force`]).
///
/// Generic over [`Lanes`]: `f64` integrates one pass; [`F64x4`] integrates four passes that
/// share every matrix and differ only in their rail profiles (lane by lane the same arithmetic
/// in the same order, so each lane is bit for bit its single pass).
pub(crate) struct Coupled<T: Lanes = f64> {
    pub(crate) tb: TrackBridge,
    pub(crate) train: Train,
    speed: f64,
    /// Speed the contact points move at (0 freezes them, for the energy test).
    motion_speed: f64,
    conv: bool,
    g: f64,
    /// The structure's own weight when `simulation.structure_self_weight` is on.
    self_weight: Option<Vec<f64>>,
    /// What the wheels ride over besides the rail's deflection, one per lane.
    profiles: Vec<RailProfile>,
    nk: NewmarkConstants,
    /// The effective matrix for the per-step solve (two interleaved chains).
    keff: TwoChain,
    /// `M` and `C` of the track + bridge for the fused right-hand-side product.
    mc: BandPair,
    cols: InverseColumns,
    coupling: Bordered<T>,
    x1_start: f64,
    pub(crate) t: f64,
    pub(crate) u: Vec<T>,
    pub(crate) ud: Vec<T>,
    pub(crate) udd: Vec<T>,
    /// Body/bogie DOFs of each car.
    pub(crate) q: Vec<[T; NQ]>,
    pub(crate) qd: Vec<[T; NQ]>,
    pub(crate) qdd: Vec<[T; NQ]>,
    /// The predictors `[a₀u + a₂u̇ + a₃ü, a₁u + a₄u̇ + a₅ü]` of the current state, padded for
    /// [`BandPair::mul_add`]; kept up to date by every step's update
    /// ([`NewmarkConstants::update_and_predict`]), so `u`, `ud`, `udd` change only there.
    p: Vec<[T; 2]>,
    rhs: Vec<T>,
    /// The two-chain solve's packed buffer ([`TwoChain::solve_in_place_with`]).
    scratch: Vec<[T; 2]>,
    contacts: Vec<LinePoint>,
    rq: Vec<[T; NQ]>,
    q_new: Vec<[T; NQ]>,
}

impl<T: Lanes> Coupled<T> {
    /// Assembles, finds the static state with the leading wheel at `x1_start`, factors the
    /// dynamic matrix and precomputes the inverse columns for the rail DOFs the wheels visit
    /// up to `x1_end` (the leading wheel's last position). Lane `l` rides over `profiles[l]`.
    ///
    /// # Panics
    /// If `profiles.len() != T::WIDTH`.
    pub(crate) fn new(
        model: &ModelParams,
        damage: &Damage,
        profiles: &[RailProfile],
        x1_start: f64,
        x1_end: f64,
        motion_speed: f64,
    ) -> Result<Self, SolverError> {
        assert_eq!(profiles.len(), T::WIDTH, "one profile per lane");
        assert!(T::WIDTH <= 4, "profile_at keeps at most four lanes");
        check_params(model)?;
        let s = &model.simulation;
        let rayleigh = rayleigh_coefficients(model, damage)?;
        let tb = TrackBridge::assemble(
            model,
            damage,
            model.track.margin_before_m,
            model.track.margin_after_m,
            rayleigh,
        );
        let train = Train::new(model);
        let clear = END_CLEARANCE_ELEMENTS * tb.le;
        let x_last = x1_start - train.length_m();
        if x_last < tb.x_first + clear {
            return Err(SolverError::InvalidModel(format!(
                "track.margin_before_m = {} m is too short: the last wheel starts {:.3} m before \
                 the left support; need at least {:.3} m",
                model.track.margin_before_m,
                -x_last,
                -x_last + clear
            )));
        }
        let span = model.span_m();
        if x1_end > tb.x_last() - clear {
            return Err(SolverError::InvalidModel(format!(
                "track.margin_after_m = {} m is too short: the leading wheel reaches {:.3} m past \
                 the right support by the end of the run; need at least {:.3} m",
                model.track.margin_after_m,
                x1_end - span,
                x1_end - span + clear
            )));
        }
        let g = if s.gravity { s.gravity_mps2 } else { 0.0 };
        let v = s.speed_mps;
        let conv = s.convective_terms;
        let veh = &train.car;
        let (mw, kp, cp) = (
            veh.wheel_mass_kg,
            veh.primary_stiffness_npm,
            veh.primary_damping_nspm,
        );
        let nm = NewmarkBeta {
            beta: s.newmark_beta,
            gamma: s.newmark_gamma,
        };
        let nk = nm.constants(s.dt_s)?;
        let n = tb.n;
        let cars = train.cars;
        let profile_at = |x: f64| -> T { T::from_fn(|l| profiles[l].at(x)[0]) };

        // Static state: K(0)·U₀ = F, the train's weight (and the profile under the wheels).
        let mut contacts = Vec::with_capacity(4 * cars);
        contacts_at(&tb, &train.wheel_offsets_m, x1_start, &mut contacts)?;
        let self_weight = s.structure_self_weight.then(|| tb.dead_load.clone());
        let mut kfac = tb.k.clone();
        kfac.factor_in_place()?;
        let static_dofs: Vec<usize> = contacts
            .iter()
            .flat_map(|c| c.dofs.into_iter().flatten())
            .collect();
        // Exact columns: the static state is solved once, to round-off in every row.
        let static_cols = InverseColumns::with_cutoff(&kfac, &static_dofs, 0.0);
        let mut u0: Vec<T> = match &self_weight {
            Some(w) => w.iter().map(|&f| T::splat(f)).collect(),
            None => vec![T::default(); n],
        };
        let gq = veh.gravity(g).map(T::splat);
        let mut rq0 = vec![gq; cars];
        for (i, c) in contacts.iter().enumerate() {
            let r = profile_at(x1_start - train.wheel_offsets_m[i]);
            let load = T::splat(mw * g) + r * kp;
            for k in 0..4 {
                if let Some(d) = c.dofs[k] {
                    u0[d] -= load * c.shape.n[k];
                }
            }
            for k in 0..NQ {
                rq0[i / 4][k] += r * (veh.attach[i % 4][k] * kp);
            }
        }
        kfac.solve_in_place(&mut u0);
        // The train at rest: no moving-contact (convective) terms.
        let static_coef = CouplingCoef {
            cw: kp,
            cw1: 0.0,
            cw2: 0.0,
            cq: kp,
            cq1: 0.0,
            cp: kp,
        };
        let mut q0 = vec![[T::default(); NQ]; cars];
        Bordered::new(static_coef, &veh.attach, &veh.k).solve(
            &contacts,
            &static_cols,
            &mut u0,
            &rq0,
            &mut q0,
        );
        drop(static_cols);
        drop(kfac);

        // Dynamic effective matrices.
        let mut keff_band = tb.k.clone();
        keff_band.add_scaled(nk.a0, &tb.m);
        keff_band.add_scaled(nk.a1, &tb.c);
        let keff = TwoChain::new(&keff_band)?;
        keff_band.factor_in_place()?;
        let mut vmat = veh.k;
        for i in 0..NQ {
            for j in 0..NQ {
                vmat[i][j] += nk.a1 * veh.c[i][j];
            }
            vmat[i][i] += nk.a0 * veh.mass[i];
        }
        let coef = CouplingCoef {
            cw: kp + nk.a0 * mw + nk.a1 * cp,
            cw1: if conv {
                cp * v + 2.0 * nk.a1 * mw * v
            } else {
                0.0
            },
            cw2: if conv { mw * v * v } else { 0.0 },
            cq: kp + nk.a1 * cp,
            cq1: if conv { cp * v } else { 0.0 },
            cp: kp + nk.a1 * cp,
        };
        let coupling = Bordered::new(coef, &veh.attach, &vmat);
        // Every rail DOF the wheels visit.
        let first = tb
            .rail_point(x_last)
            .expect("checked against the margin")
            .element;
        let last = tb
            .rail_point(x1_end.max(x1_start))
            .expect("checked against the margin")
            .element;
        let visited: Vec<usize> = (first..=last + 1)
            .flat_map(|k| tb.rail_dofs[k].into_iter().flatten())
            .collect();
        let cols = InverseColumns::new(&keff_band, &visited);
        drop(keff_band);
        let mc = BandPair::new(&tb.m, &tb.c);
        let mut p = vec![[T::default(); 2]; mc.padded_len()];
        let zero = T::default();
        for (pi, ui) in p[mc.pad()..].iter_mut().zip(&u0) {
            *pi = nk.predictor_pair(*ui, zero, zero);
        }

        Ok(Self {
            speed: v,
            motion_speed,
            conv,
            g,
            self_weight,
            profiles: profiles.to_vec(),
            nk,
            keff,
            mc,
            cols,
            coupling,
            x1_start,
            t: 0.0,
            u: u0,
            ud: vec![T::default(); n],
            udd: vec![T::default(); n],
            q: q0,
            qd: vec![[T::default(); NQ]; cars],
            qdd: vec![[T::default(); NQ]; cars],
            p,
            rhs: vec![T::default(); n],
            scratch: Vec::with_capacity(n),
            contacts,
            rq: vec![[T::default(); NQ]; cars],
            q_new: vec![[T::default(); NQ]; cars],
            tb,
            train,
        })
    }

    /// Leading wheel position at time `t`.
    pub(crate) fn x1_at(&self, t: f64) -> f64 {
        self.x1_start + self.motion_speed * t
    }

    /// `[r, r′, r″]` of every lane's profile at `x`.
    #[inline]
    fn profile_at(&self, x: f64) -> [T; 3] {
        // At most four lanes (F64x4): a stack buffer, no allocation per wheel and step.
        let mut values = [[0.0; 3]; 4];
        for (v, p) in values.iter_mut().zip(&self.profiles) {
            if !p.is_level() {
                *v = p.at(x);
            }
        }
        std::array::from_fn(|k| T::from_fn(|l| values[l][k]))
    }

    /// The contact points of every wheel at time `t` (4 per car).
    #[cfg(test)]
    pub(crate) fn contacts(&self, t: f64) -> Result<Vec<LinePoint>, SolverError> {
        let mut out = Vec::with_capacity(self.train.wheel_offsets_m.len());
        contacts_at(
            &self.tb,
            &self.train.wheel_offsets_m,
            self.x1_at(t),
            &mut out,
        )?;
        Ok(out)
    }

    /// Advances one step (to `t + dt`).
    #[inline(always)]
    pub(crate) fn step(&mut self) -> Result<(), SolverError> {
        let nk = self.nk;
        let t_next = self.t + nk.dt;
        let x1 = self.x1_at(t_next);
        contacts_at(
            &self.tb,
            &self.train.wheel_offsets_m,
            x1,
            &mut self.contacts,
        )?;
        let (p0, n) = (self.mc.pad(), self.u.len());
        self.mc.mul_add(&self.p, &mut self.rhs);
        if let Some(w) = &self.self_weight {
            for (r, g) in self.rhs.iter_mut().zip(w) {
                *r += T::splat(*g);
            }
        }
        let veh = &self.train.car;
        let (mw, cp, kp, v) = (
            veh.wheel_mass_kg,
            veh.primary_damping_nspm,
            veh.primary_stiffness_npm,
            self.speed,
        );
        let gq = veh.gravity(self.g);
        let mut pcq_car = Vec::with_capacity(self.train.cars);
        for car in 0..self.train.cars {
            let mut pmq = [T::default(); NQ];
            let mut pcq = [T::default(); NQ];
            nk.predictors(
                &self.q[car],
                &self.qd[car],
                &self.qdd[car],
                &mut pmq,
                &mut pcq,
            );
            for k in 0..NQ {
                self.rq[car][k] = T::splat(gq[k]) + pmq[k] * veh.mass[k] + dot6(&veh.c[k], &pcq);
            }
            pcq_car.push(pcq);
        }
        let p = &self.p[p0..p0 + n];
        for i in 0..self.contacts.len() {
            let c = &self.contacts[i];
            let (car, e) = (i / 4, &veh.attach[i % 4]);
            let h = &c.shape;
            let npm = dot_point_lane(c, &h.n, p, 0);
            let npc = dot_point_lane(c, &h.n, p, 1);
            let n1pc = if self.conv {
                dot_point_lane(c, &h.d1, p, 1)
            } else {
                T::default()
            };
            let epc = dot6(e, &pcq_car[car]);
            // The profile under the wheel: known forcing on the rail and on the vehicle.
            let [r0, r1, r2] = self.profile_at(x1 - self.train.wheel_offsets_m[i]);
            let spring = r0 * kp + r1 * (cp * v);
            let f = npm * mw + npc * cp + n1pc * (2.0 * mw * v)
                - epc * cp
                - T::splat(mw * self.g)
                - spring
                - r2 * (mw * v * v);
            for r in 0..4 {
                if let Some(d) = c.dofs[r] {
                    self.rhs[d] += f * h.n[r];
                }
            }
            let fq = spring - npc * cp;
            for k in 0..NQ {
                self.rq[car][k] += fq * e[k];
            }
        }
        self.keff
            .solve_in_place_with(&mut self.rhs, &mut self.scratch);
        self.coupling.solve(
            &self.contacts,
            &self.cols,
            &mut self.rhs,
            &self.rq,
            &mut self.q_new,
        );
        nk.update_and_predict(
            &self.rhs,
            &mut self.u,
            &mut self.ud,
            &mut self.udd,
            &mut self.p[p0..p0 + n],
        );
        for car in 0..self.train.cars {
            let (q, qd, qdd) = (&mut self.q[car], &mut self.qd[car], &mut self.qdd[car]);
            let q_new = &self.q_new[car];
            for k in 0..NQ {
                let a = (q_new[k] - q[k]) * nk.a0 - qd[k] * nk.a2 - qdd[k] * nk.a3;
                qd[k] += qdd[k] * nk.a6 + a * nk.a7;
                qdd[k] = a;
                q[k] = q_new[k];
            }
        }
        self.t = t_next;
        Ok(())
    }

    /// Wheel `i`'s (train-wide index, 4 per car) displacement, velocity, acceleration and
    /// contact force at the current time; `moving = false` evaluates them for the train at
    /// rest (the static initial state).
    pub(crate) fn wheel_state(&self, contacts: &[LinePoint], i: usize, moving: bool) -> [T; 4] {
        let c = &contacts[i];
        let h = &c.shape;
        let v = self.speed;
        let [r0, r1, r2] = self.profile_at(self.x1_at(self.t) - self.train.wheel_offsets_m[i]);
        let z = dot_point(c, &h.n, &self.u) + r0;
        let (mut zd, mut zdd) = if self.conv && moving {
            (
                dot_point(c, &h.n, &self.ud) + dot_point(c, &h.d1, &self.u) * v,
                dot_point(c, &h.n, &self.udd)
                    + dot_point(c, &h.d1, &self.ud) * (2.0 * v)
                    + dot_point(c, &h.d2, &self.u) * (v * v),
            )
        } else {
            (dot_point(c, &h.n, &self.ud), dot_point(c, &h.n, &self.udd))
        };
        if moving {
            zd += r1 * v;
            zdd += r2 * (v * v);
        }
        let veh = &self.train.car;
        let (car, e) = (i / 4, &veh.attach[i % 4]);
        let f = (zdd + T::splat(self.g)) * veh.wheel_mass_kg
            + (z - dot6(e, &self.q[car])) * veh.primary_stiffness_npm
            + (zd - dot6(e, &self.qd[car])) * veh.primary_damping_nspm;
        [z, zd, zdd, f]
    }
}

/// The contact point of every wheel (offsets behind the leading wheel at `x1`) into `out`.
fn contacts_at(
    tb: &TrackBridge,
    offsets: &[f64],
    x1: f64,
    out: &mut Vec<LinePoint>,
) -> Result<(), SolverError> {
    out.clear();
    for (i, o) in offsets.iter().enumerate() {
        let x = x1 - o;
        out.push(tb.rail_point(x).ok_or_else(|| {
            SolverError::InvalidModel(format!(
                "wheel {} at x = {x:.3} m is off the modelled rail [{:.3}, {:.3}] m",
                i + 1,
                tb.x_first,
                tb.x_last()
            ))
        })?);
    }
    Ok(())
}

/// Simulates one pass of the vehicle of `model` over the track and the bridge with `damage`
/// (module docs) on a level rail: static equilibrium with the leading wheel `approach_m` before
/// the left support, then Newmark-β until the last wheel has left the bridge plus
/// `free_vibration_s`. With [`Damage::dead_load_sag`] the wheels ride over the damaged
/// structure's extra dead-load sag.
///
/// # Errors
/// [`SolverError::InvalidModel`] for unusable parameters (including track margins too short
/// for the run), [`SolverError::NotPositiveDefinite`] from a factorisation, and
/// [`SolverError::NonFinite`] if the state blows up.
pub fn simulate_pass(model: &ModelParams, damage: &Damage) -> Result<PassRecord, SolverError> {
    simulate_pass_over(model, damage, &RailProfile::level())
}

/// [`simulate_pass`] with the wheels riding over `profile` (added to the dead-load sag when
/// [`Damage::dead_load_sag`] is set).
///
/// # Errors
/// As [`simulate_pass`].
pub fn simulate_pass_over(
    model: &ModelParams,
    damage: &Damage,
    profile: &RailProfile,
) -> Result<PassRecord, SolverError> {
    let mut out = run_passes::<f64>(model, damage, std::slice::from_ref(profile), None)?;
    Ok(out.pop().expect("one lane"))
}

/// The first `samples` samples of [`simulate_pass`]'s record (all of it if the pass is
/// shorter): the same pass stopped early, each sample bit for bit the whole pass's (the
/// time stepping is causal, and the setup's inverse columns are computed column by column,
/// so visiting fewer rail DOFs changes none of them). For records read only up to a point,
/// as the scan reads its templates (`study::run::bank`).
///
/// # Errors
/// As [`simulate_pass`].
pub fn simulate_pass_head(
    model: &ModelParams,
    damage: &Damage,
    samples: usize,
) -> Result<PassRecord, SolverError> {
    let level = [RailProfile::level()];
    let mut out = run_passes::<f64>(model, damage, &level, Some(samples))?;
    Ok(out.pop().expect("one lane"))
}

/// Passes that share everything but the rail profile, one per entry of `profiles`, stepped
/// together four at a time (one factorisation, one coupling update and one vectorised banded
/// solve per step for four passes; the private `Coupled` state). Each record equals
/// [`simulate_pass_over`]'s for its profile bit for bit.
///
/// # Errors
/// As [`simulate_pass`]; an error in any pass of a group of four fails the call.
pub fn simulate_passes_over(
    model: &ModelParams,
    damage: &Damage,
    profiles: &[RailProfile],
) -> Result<Vec<PassRecord>, SolverError> {
    let mut out = Vec::with_capacity(profiles.len());
    for group in profiles.chunks(4) {
        match group.len() {
            1 => out.extend(run_passes::<f64>(model, damage, group, None)?),
            _ => out.extend(run_lanes::<F64x4>(model, damage, group)?),
        }
    }
    Ok(out)
}

/// `group` (at most `T::WIDTH` profiles) stepped together, the unused lanes filled with the
/// group's first profile and their records dropped.
fn run_lanes<T: Lanes>(
    model: &ModelParams,
    damage: &Damage,
    group: &[RailProfile],
) -> Result<Vec<PassRecord>, SolverError> {
    let lanes: Vec<RailProfile> = (0..T::WIDTH)
        .map(|l| group.get(l).unwrap_or(&group[0]).clone())
        .collect();
    let mut recs = run_passes::<T>(model, damage, &lanes, None)?;
    recs.truncate(group.len());
    Ok(recs)
}

/// The pass loop for `T::WIDTH` lanes, one record per lane: [`run_passes_impl`] compiled
/// for AVX-512 or AVX2 where the CPU has them, else for the baseline x86-64 (SSE2); the
/// same bits every way ([`crate::linalg`], "Instruction sets").
fn run_passes<T: Lanes>(
    model: &ModelParams,
    damage: &Damage,
    profiles: &[RailProfile],
    head: Option<usize>,
) -> Result<Vec<PassRecord>, SolverError> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512vl")
    {
        // SAFETY: the CPU has AVX-512F and AVX-512VL (checked above), hence AVX2.
        return unsafe { run_passes_avx512::<T>(model, damage, profiles, head) };
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked above).
        return unsafe { run_passes_avx2::<T>(model, damage, profiles, head) };
    }
    run_passes_impl::<T>(model, damage, profiles, head)
}

/// `$name`: [`run_passes_impl`] compiled with the target features `$features`; only called
/// where the CPU has them.
macro_rules! pass_loop_build {
    ($(#[$doc:meta])* $name:ident, $features:literal) => {
        $(#[$doc])*
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $name<T: Lanes>(
            model: &ModelParams,
            damage: &Damage,
            profiles: &[RailProfile],
            head: Option<usize>,
        ) -> Result<Vec<PassRecord>, SolverError> {
            run_passes_impl::<T>(model, damage, profiles, head)
        }
    };
}

pass_loop_build!(
    /// [`run_passes_impl`] compiled for AVX-512 (F and VL). Only called where the CPU has them.
    run_passes_avx512,
    "avx2,avx512f,avx512vl"
);
pass_loop_build!(
    /// [`run_passes_impl`] compiled for AVX2. Only called where the CPU has it.
    run_passes_avx2,
    "avx2"
);

/// The pass loop itself, inlined into each instruction set's build together with the time
/// step's kernels (`#[inline(always)]` on [`Coupled::step`] and the functions it calls).
/// `head`: stop after that many samples (at most the whole pass; [`simulate_pass_head`]).
#[inline(always)]
fn run_passes_impl<T: Lanes>(
    model: &ModelParams,
    damage: &Damage,
    profiles: &[RailProfile],
    head: Option<usize>,
) -> Result<Vec<PassRecord>, SolverError> {
    let s = &model.simulation;
    check_params(model)?;
    let profiles: Vec<RailProfile> = if damage.dead_load_sag && !damage.is_healthy() {
        let sag = dead_load_sag(model, damage)?;
        profiles
            .iter()
            .map(|p| p.clone().plus(sag.clone()))
            .collect()
    } else {
        profiles.to_vec()
    };
    let span = model.span_m();
    let train_length = Train::new(model).length_m();
    let x1_start = -s.approach_m;
    let t_leave = (s.approach_m + span + train_length) / s.speed_mps;
    let steps = step_count(t_leave + s.free_vibration_s, s.dt_s);
    let steps = head.map_or(steps, |h| steps.min(h.saturating_sub(1)));
    let x1_end = x1_start + s.speed_mps * steps as f64 * s.dt_s;
    let mut sys = Coupled::<T>::new(model, damage, &profiles, x1_start, x1_end, s.speed_mps)?;
    let mid = sys
        .tb
        .beam_point(span / 2.0)
        .expect("midspan lies on the beam");
    let front_bogie = sys.train.bogie_offsets_m[0];
    let wheels = sys.train.wheel_offsets_m.len();

    let len = steps + 1;
    let trailing = 2 * (sys.train.cars - 1);
    let mut recs: Vec<PassRecord> = (0..T::WIDTH)
        .map(|_| PassRecord {
            dt_s: s.dt_s,
            time_s: Vec::with_capacity(len),
            front_bogie_x_m: Vec::with_capacity(len),
            front_bogie_acc_mps2: Vec::with_capacity(len),
            rear_bogie_acc_mps2: Vec::with_capacity(len),
            body_acc_mps2: Vec::with_capacity(len),
            wheel_acc_mps2: std::array::from_fn(|_| Vec::with_capacity(len)),
            contact_force_n: std::array::from_fn(|_| Vec::with_capacity(len)),
            midspan_disp_m: Vec::with_capacity(len),
            midspan_acc_mps2: Vec::with_capacity(len),
            wheel1_profile_m: Vec::with_capacity(len),
            trailing_bogie_acc_mps2: vec![Vec::with_capacity(len); trailing],
            bogie_offsets_m: sys
                .train
                .bogie_offsets_m
                .iter()
                .map(|o| o - front_bogie)
                .collect(),
            warnings: Vec::new(),
        })
        .collect();
    let mut warned = vec![false; wheels * T::WIDTH];
    let mut contacts = Vec::with_capacity(wheels);
    let mut states = Vec::with_capacity(wheels);
    for step in 0..=steps {
        if step > 0 {
            sys.step()?;
        }
        let t = step as f64 * s.dt_s;
        sys.t = t; // keep t exact (no drift from repeated addition)
        contacts_at(
            &sys.tb,
            &sys.train.wheel_offsets_m,
            sys.x1_at(t),
            &mut contacts,
        )?;
        states.clear();
        states.extend((0..wheels).map(|i| sys.wheel_state(&contacts, i, step > 0)));
        let mid_u = dot_point(&mid, &mid.shape.n, &sys.u);
        let mid_a = dot_point(&mid, &mid.shape.n, &sys.udd);
        let x_front = sys.x1_at(t) - front_bogie;
        let mut finite = true;
        for (l, rec) in recs.iter_mut().enumerate() {
            rec.time_s.push(t);
            rec.front_bogie_x_m.push(x_front);
            rec.front_bogie_acc_mps2
                .push(sys.qdd[0][vehicle::FRONT_BOGIE].lane(l));
            rec.rear_bogie_acc_mps2
                .push(sys.qdd[0][vehicle::REAR_BOGIE].lane(l));
            rec.body_acc_mps2.push(sys.qdd[0][vehicle::BODY].lane(l));
            for (k, series) in rec.trailing_bogie_acc_mps2.iter_mut().enumerate() {
                let (car, bogie) = (1 + k / 2, k % 2);
                let dof = [vehicle::FRONT_BOGIE, vehicle::REAR_BOGIE][bogie];
                series.push(sys.qdd[car][dof].lane(l));
            }
            for (i, state) in states.iter().enumerate() {
                let [_, _, zdd, f] = state.map(|v| v.lane(l));
                if i < 4 {
                    rec.wheel_acc_mps2[i].push(zdd);
                    rec.contact_force_n[i].push(f);
                }
                finite &= f.is_finite();
                if f < 0.0 && !warned[l * wheels + i] {
                    warned[l * wheels + i] = true;
                    rec.warnings.push(SolverWarning::TensileContact {
                        wheel: i + 1,
                        time_s: t,
                        force_n: f,
                    });
                }
            }
            rec.midspan_disp_m.push(mid_u.lane(l));
            rec.midspan_acc_mps2.push(mid_a.lane(l));
            rec.wheel1_profile_m.push(profiles[l].at(sys.x1_at(t))[0]);
        }
        // Every banded solve couples all DOFs, so a NaN or ∞ anywhere reaches the vehicle and
        // the contact forces within a step: checking those is enough (and O(1) per wheel).
        finite &= sys
            .q
            .iter()
            .chain(&sys.qdd)
            .flatten()
            .all(|v| v.is_finite())
            && mid_a.is_finite();
        if !finite {
            return Err(SolverError::NonFinite { step, time_s: t });
        }
    }
    Ok(recs)
}

/// A constant downward force `force_n` crossing the bare bridge beam at
/// `model.simulation.speed_mps` from `x = 0` at `t = 0` to `x = L`, then
/// `free_vibration_s` of free vibration (module docs). The beam starts at rest, undeformed, no
/// gravity; Rayleigh damping as for the bridge of a pass. The record's `front_bogie_x_m` is the
/// force position `v·t` (continuing past L after it has left); the vehicle vectors are empty.
///
/// # Errors
/// As [`simulate_pass`].
pub fn simulate_moving_force(
    model: &ModelParams,
    damage: &Damage,
    force_n: f64,
) -> Result<PassRecord, SolverError> {
    let s = &model.simulation;
    check_params(model)?;
    if !force_n.is_finite() {
        return Err(SolverError::InvalidModel(format!(
            "moving force must be finite, got {force_n}"
        )));
    }
    let span = model.span_m();
    let (a, b) = rayleigh_coefficients(model, damage)?;
    let beam = BareBeam::assemble(model, damage);
    // C = a·M + b·K.
    let mut c = BandedSym::zeros(beam.n, beam.m.kd());
    c.add_scaled(a, &beam.m);
    c.add_scaled(b, &beam.k);
    let nm = NewmarkBeta {
        beta: s.newmark_beta,
        gamma: s.newmark_gamma,
    };
    let mut sim = BandedNewmark::new(beam.m.clone(), c, &beam.k, nm, s.dt_s)?;
    let steps = step_count(span / s.speed_mps + s.free_vibration_s, s.dt_s);
    let mid = beam_point(&beam.dofs, beam.le, span / 2.0).expect("midspan on the beam");
    let mut rec = PassRecord {
        dt_s: s.dt_s,
        ..PassRecord::default()
    };
    let mut f = vec![0.0; beam.n];
    for step in 0..=steps {
        let t = step as f64 * s.dt_s;
        if step > 0 {
            f.iter_mut().for_each(|v| *v = 0.0);
            let x = s.speed_mps * t;
            if x <= span
                && let Some(p) = beam_point(&beam.dofs, beam.le, x)
            {
                for r in 0..4 {
                    if let Some(d) = p.dofs[r] {
                        f[d] -= force_n * p.shape.n[r];
                    }
                }
            }
            sim.step(&f);
            if !(sim.u.iter().sum::<f64>().is_finite() && sim.a.iter().sum::<f64>().is_finite()) {
                return Err(SolverError::NonFinite { step, time_s: t });
            }
        }
        rec.time_s.push(t);
        rec.front_bogie_x_m.push(s.speed_mps * t);
        rec.midspan_disp_m
            .push(dot_point(&mid, &mid.shape.n, &sim.u));
        rec.midspan_acc_mps2
            .push(dot_point(&mid, &mid.shape.n, &sim.a));
    }
    Ok(rec)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// Dense `K(t)`, `M(t)` and `F` of the full coupled system (track + bridge DOFs, then the
    /// 6 body/bogie DOFs of each car), written out term by term from the module docs as an
    /// oracle.
    fn dense_system(
        sys: &Coupled,
        t: f64,
        conv: bool,
    ) -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>) {
        let tb = &sys.tb;
        let n = tb.n;
        let veh = &sys.train.car;
        let cars = sys.train.cars;
        let nq = NQ * cars;
        let (mw, kp, cp, v, g) = (
            veh.wheel_mass_kg,
            veh.primary_stiffness_npm,
            veh.primary_damping_nspm,
            sys.speed,
            sys.g,
        );
        let mut k = DMatrix::zeros(n + nq, n + nq);
        let mut m = DMatrix::zeros(n + nq, n + nq);
        let mut f = DVector::zeros(n + nq);
        for i in 0..n {
            for j in 0..n {
                k[(i, j)] = tb.k.get(i, j);
                m[(i, j)] = tb.m.get(i, j);
            }
            f[i] = sys.self_weight.as_ref().map_or(0.0, |w| w[i]);
        }
        let gq = veh.gravity(g);
        for car in 0..cars {
            let o = n + NQ * car;
            for a in 0..NQ {
                for b in 0..NQ {
                    k[(o + a, o + b)] = veh.k[a][b];
                }
                m[(o + a, o + a)] = veh.mass[a];
                f[o + a] = gq[a];
            }
        }
        for (i, c) in sys.contacts(t).unwrap().iter().enumerate() {
            let h = &c.shape;
            let (o, e) = (n + NQ * (i / 4), &veh.attach[i % 4]);
            for r in 0..4 {
                let Some(dr) = c.dofs[r] else { continue };
                f[dr] -= mw * g * h.n[r];
                for s in 0..4 {
                    let Some(ds) = c.dofs[s] else { continue };
                    m[(dr, ds)] += mw * h.n[r] * h.n[s];
                    k[(dr, ds)] += kp * h.n[r] * h.n[s];
                    if conv {
                        k[(dr, ds)] += cp * v * h.n[r] * h.d1[s] + mw * v * v * h.n[r] * h.d2[s];
                    }
                }
                for a in 0..NQ {
                    k[(dr, o + a)] -= kp * h.n[r] * e[a];
                    k[(o + a, dr)] -= kp * e[a] * h.n[r];
                    if conv {
                        k[(o + a, dr)] -= cp * v * e[a] * h.d1[r];
                    }
                }
            }
        }
        (k, m, f)
    }

    /// The state `[u, q of car 1, q of car 2, …]` as one vector.
    fn state(u: &[f64], q: &[[f64; NQ]]) -> DVector<f64> {
        DVector::from_iterator(
            u.len() + NQ * q.len(),
            u.iter().copied().chain(q.iter().flatten().copied()),
        )
    }

    fn short_model() -> ModelParams {
        let mut m = ModelParams::default();
        m.track.margin_before_m = 32.0;
        m.track.margin_after_m = 12.0;
        m
    }

    #[test]
    fn static_state_has_zero_acceleration_and_wheels_carry_the_weight() {
        for (conv, cars) in [(true, 1), (false, 1), (true, 2)] {
            let mut model = short_model();
            model.simulation.convective_terms = conv;
            model.train.cars = cars;
            model.track.margin_before_m += 20.46 * (cars - 1) as f64;
            let x1 = -model.simulation.approach_m;
            let sys = Coupled::<f64>::new(
                &model,
                &Damage::none(),
                &[RailProfile::level()],
                x1,
                x1,
                model.simulation.speed_mps,
            )
            .unwrap();
            let (k, m, f) = dense_system(&sys, 0.0, false);
            let n = sys.tb.n;
            let nq = NQ * cars;
            let state = state(&sys.u, &sys.q);
            // ü(0) = M⁻¹·(F − K·U₀) with U̇(0) = 0.
            let resid = &f - &k * &state;
            let acc = m.lu().solve(&resid).unwrap();
            // Translational DOFs in m/s² (rail, sleeper, ballast, beam w; body and bogie
            // bounce); rotations (rad/s²) have tiny rotary inertia (μ·l³/420 per rail node),
            // where the oracle's own round-off in F − K·U₀ (≈ ε·|K·U₀|) is amplified.
            let rot: Vec<usize> = sys
                .tb
                .rail_dofs
                .iter()
                .chain(&sys.tb.beam_dofs)
                .filter_map(|d| d[1])
                .chain((0..cars).flat_map(|c| [1, 3, 5].map(|r| n + NQ * c + r)))
                .collect();
            // Rotations are bounded by the backward-error check below instead.
            for (i, a) in acc.iter().enumerate().filter(|(i, _)| !rot.contains(i)) {
                assert!(
                    a.abs() < 1e-6,
                    "conv {conv}: |ü(0)[{i}]| = {:e}, tol 1e-6",
                    a.abs()
                );
            }
            // Backward error: residual against |K|·|U₀| row by row (the scale of round-off).
            let kabs = k.abs() * state.abs();
            for i in 0..n + nq {
                let tol = 1e-13 * kabs[i] + 1e-300;
                assert!(
                    resid[i].abs() <= tol.max(1e-12),
                    "conv {conv}: residual[{i}] = {:e} N, |K|·|U| = {:e}",
                    resid[i],
                    kabs[i]
                );
            }
            let weight = cars as f64 * model.vehicle.total_mass_kg() * 9.81;
            let contacts = sys.contacts(0.0).unwrap();
            let total: f64 = (0..4 * cars)
                .map(|i| sys.wheel_state(&contacts, i, false)[3])
                .sum();
            assert!(
                (total - weight).abs() < 1e-8 * weight,
                "conv {conv}: contact sum {total} N, weight {weight} N"
            );
        }
    }

    /// The level rail: the static state is the track's deflection under the vehicle's weight
    /// alone. The paper's car is statically determinate on its wheels (the body on two
    /// secondary springs, each bogie on two primary springs, all symmetric), so each wheel
    /// carries P = ((m_b + m_v/2)/2 + m_w)·g whatever the track does; a plain dense solve of
    /// K·u = −Σ P·nᵢ is the reference. With `structure_self_weight` the state adds K⁻¹·F_dead.
    #[test]
    fn static_state_is_the_track_deflection_under_the_vehicle_alone() {
        for x1 in [-10.0, 12.0] {
            let mut model = short_model();
            let sys = Coupled::<f64>::new(
                &model,
                &Damage::single(0.2, &[30, 31]),
                &[RailProfile::level()],
                x1,
                x1,
                model.simulation.speed_mps,
            )
            .unwrap();
            let tb = &sys.tb;
            let n = tb.n;
            let k = DMatrix::from_fn(n, n, |i, j| tb.k.get(i, j));
            let v = &model.vehicle;
            let p = ((v.bogie_mass_kg + v.body_mass_kg / 2.0) / 2.0 + v.wheel_mass_kg) * 9.81;
            let mut f = DVector::zeros(n);
            for c in sys.contacts(0.0).unwrap() {
                for r in 0..4 {
                    if let Some(d) = c.dofs[r] {
                        f[d] -= p * c.shape.n[r];
                    }
                }
            }
            let lu = k.clone().lu();
            let want = lu.solve(&f).unwrap();
            let scale = want.amax();
            assert!(scale > 1e-4, "x1 = {x1}: rail deflection {scale} m");
            for i in 0..n {
                assert!(
                    (sys.u[i] - want[i]).abs() <= 1e-9 * scale,
                    "x1 = {x1}: u0[{i}] = {:e}, plain solve {:e}",
                    sys.u[i],
                    want[i]
                );
            }
            // The old behaviour on request: the structure's own weight on top.
            model.simulation.structure_self_weight = true;
            let heavy = Coupled::<f64>::new(
                &model,
                &Damage::single(0.2, &[30, 31]),
                &[RailProfile::level()],
                x1,
                x1,
                model.simulation.speed_mps,
            )
            .unwrap();
            let dead = lu
                .solve(&DVector::from_column_slice(&tb.dead_load))
                .unwrap();
            let dscale = dead.amax();
            assert!(
                dscale > 5e-3,
                "dead-load sag {dscale} m (≈ 10 mm at midspan)"
            );
            for i in 0..n {
                let got = heavy.u[i] - sys.u[i];
                assert!(
                    (got - dead[i]).abs() <= 1e-9 * dscale,
                    "x1 = {x1}: self-weight part of u0[{i}] = {got:e}, plain solve {:e}",
                    dead[i]
                );
            }
        }
    }

    /// Undamped, average acceleration, no convective terms, contact points held still (so the
    /// matrices are constant): `½V̇ᵀMV̇ + ½VᵀKV − FᵀV` is a discrete invariant of the
    /// trapezoidal rule. Started from the static state with a body velocity kick.
    #[test]
    fn undamped_average_acceleration_conserves_energy_to_round_off() {
        for cars in [1, 2] {
            let mut model = short_model();
            let t = &mut model.track;
            t.pad_damping_nspm = 0.0;
            t.ballast_damping_nspm = 0.0;
            t.subballast_damping_nspm = 0.0;
            t.beam_pad_damping_nspm = 0.0;
            t.margin_before_m += 20.46 * (cars - 1) as f64;
            model.bridge.damping_ratio = 0.0;
            model.vehicle.primary_damping_nspm = 0.0;
            model.vehicle.secondary_damping_nspm = 0.0;
            model.simulation.convective_terms = false;
            model.train.cars = cars;
            let x1 = 3.0; // leading wheel on the bridge
            let mut sys = Coupled::<f64>::new(
                &model,
                &Damage::none(),
                &[RailProfile::level()],
                x1,
                x1,
                0.0,
            )
            .unwrap();
            let (k, m, f) = dense_system(&sys, 0.0, false);
            sys.qd[0][0] = 0.05;
            sys.qd[cars - 1][3] = -0.02;
            let energy = |sys: &Coupled| {
                let x = state(&sys.u, &sys.q);
                let xd = state(&sys.ud, &sys.qd);
                let kin = 0.5 * xd.dot(&(&m * &xd));
                let strain = 0.5 * x.dot(&(&k * &x));
                let work = f.dot(&x);
                (
                    kin + strain - work,
                    kin.abs() + strain.abs() + work.abs(),
                    kin,
                )
            };
            let (e0, scale, kin0) = energy(&sys);
            assert!(kin0 > 10.0, "kick gives kinetic energy {kin0} J");
            let mut min_kin = f64::INFINITY;
            for s in 1..=400 {
                sys.step().unwrap();
                let (e, _, kin) = energy(&sys);
                min_kin = min_kin.min(kin);
                let tol = 1e-10 * scale;
                assert!(
                    (e - e0).abs() <= tol,
                    "{cars} cars, step {s}: energy {e} J vs {e0} J, diff {:e}, tol {tol:e}",
                    (e - e0).abs()
                );
            }
            // The energy really moved between kinetic and potential (the test can fail).
            assert!(
                min_kin < 0.5 * kin0,
                "kinetic energy never dropped: {min_kin} vs {kin0}"
            );
        }
    }

    #[test]
    fn paper_pass_runs_with_weight_on_the_wheels_and_quiet_start() {
        let model = ModelParams::default();
        let rec = simulate_pass(&model, &Damage::none()).unwrap();
        let weight = model.vehicle.total_mass_kg() * 9.81;
        let sum0: f64 = (0..4).map(|i| rec.contact_force_n[i][0]).sum();
        assert!(
            (sum0 - weight).abs() < 1e-8 * weight,
            "contact forces at t = 0 sum to {sum0} N, weight {weight} N"
        );
        let peak = rec
            .front_bogie_acc_mps2
            .iter()
            .fold(0.0f64, |a, v| a.max(v.abs()));
        // Quiet start: the first steps carry the jolt of the moving-contact terms, which the
        // static state leaves out (module docs; TTB-2D has the same 0.094 m/s² at its first
        // step); after 2 m, until the leading wheel nears the bridge (8 m of the 10 m
        // approach), the front bogie only sees the sleeper-passing excitation (v/0.545 m =
        // 61 Hz) of the approach track.
        let sample_at = |m: f64| (m / model.simulation.speed_mps / model.simulation.dt_s) as usize;
        let max_abs = |v: &[f64]| v.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let jolt = max_abs(&rec.front_bogie_acc_mps2[..sample_at(2.0)]);
        let early = max_abs(&rec.front_bogie_acc_mps2[sample_at(2.0)..sample_at(8.0)]);
        assert!(jolt < 0.1, "front bogie |acc| in the first 2 m {jolt} m/s²");
        assert!(
            early < 0.06,
            "front bogie |acc| before the bridge {early} m/s²"
        );
        // The crossing, not the start, dominates the record.
        assert!(
            peak > 3.0 * early,
            "peak front bogie |acc| {peak} m/s², before the bridge {early} m/s²"
        );
        assert!(rec.warnings.is_empty());
    }
}

#[cfg(test)]
mod instruction_set_tests {
    use super::*;
    use crate::noise::irregularity::{TrackSpectrum, WavelengthBand, realise};
    use crate::noise::stream::{Purpose, stream};

    fn bits(r: &PassRecord) -> Vec<u64> {
        let mut out: Vec<u64> = Vec::new();
        for series in [
            &r.front_bogie_acc_mps2,
            &r.rear_bogie_acc_mps2,
            &r.body_acc_mps2,
            &r.midspan_disp_m,
            &r.midspan_acc_mps2,
            &r.contact_force_n[3],
            &r.wheel_acc_mps2[0],
        ] {
            out.extend(series.iter().map(|v| v.to_bits()));
        }
        for series in &r.trailing_bogie_acc_mps2 {
            out.extend(series.iter().map(|v| v.to_bits()));
        }
        out
    }

    /// The AVX2 and AVX-512 builds of the pass loop and the AVX2 build of the inverse
    /// columns (what `run_passes` and `inverse_columns` dispatch to on a CPU that has them)
    /// give the baseline (SSE2) build's results bit for bit: one pass and four lanes of a
    /// damaged 2-car train over rail profiles (every kernel of the step: the wheel system of
    /// 8 wheels, the profile terms), and the inverse columns on their own (both pass loops
    /// call the dispatched ones). Each build is run by name where the CPU has its
    /// instructions, and the dispatched one as well.
    #[test]
    fn simd_and_baseline_builds_agree_bit_for_bit() {
        let mut model = ModelParams::default();
        model.train.cars = 2;
        let (before, after) = model.required_margins_m(model.simulation.speed_mps);
        model.track.margin_before_m = model.track.margin_before_m.max(before.ceil());
        model.track.margin_after_m = model.track.margin_after_m.max(after.ceil());
        model.simulation.free_vibration_s = 0.2;
        let damage = Damage::single(0.15, &[30, 31]);
        let profiles: Vec<RailProfile> = (0..4)
            .map(|r| {
                realise(
                    &TrackSpectrum::Fra(4),
                    &WavelengthBand::default(),
                    -model.track.margin_before_m - 1.0,
                    model.span_m() + model.track.margin_after_m + 1.0,
                    1.0,
                    &mut stream(5, Purpose::TrackProfile, r),
                )
            })
            .collect();
        // Every build the CPU has, by name, lane by lane against the baseline build.
        fn check_builds<T: Lanes>(model: &ModelParams, damage: &Damage, profiles: &[RailProfile]) {
            let baseline = run_passes_impl::<T>(model, damage, profiles, None).unwrap();
            let mut builds = vec![(
                "dispatched",
                run_passes::<T>(model, damage, profiles, None).unwrap(),
            )];
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2 (checked above).
                    let a = unsafe { run_passes_avx2::<T>(model, damage, profiles, None) };
                    builds.push(("AVX2", a.unwrap()));
                }
                if std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                {
                    // SAFETY: the CPU has AVX-512F and AVX-512VL (checked above).
                    let a = unsafe { run_passes_avx512::<T>(model, damage, profiles, None) };
                    builds.push(("AVX-512", a.unwrap()));
                }
            }
            for (name, recs) in &builds {
                assert_eq!(recs.len(), baseline.len(), "{name}: one record per lane");
                for (l, (a, b)) in recs.iter().zip(&baseline).enumerate() {
                    assert_eq!(bits(a), bits(b), "{name}, {} lane(s), lane {l}", T::WIDTH);
                }
            }
        }
        check_builds::<f64>(&model, &damage, &profiles[..1]);
        check_builds::<F64x4>(&model, &damage, &profiles);
        let mut kfac = crate::model::track::TrackBridge::assemble(
            &model,
            &damage,
            model.track.margin_before_m,
            model.track.margin_after_m,
            (0.5, 1e-4),
        )
        .k;
        kfac.factor_in_place().unwrap();
        let dofs: Vec<usize> = (0..kfac.n()).step_by(37).collect();
        let a = kfac.inverse_columns(&dofs);
        let b = kfac.inverse_columns_impl(&dofs);
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
}

#[cfg(test)]
mod moving_force_tests {
    use super::*;

    /// A slowly crossing force: midspan deflection when the force is at midspan approaches the
    /// static P·L³/(48·EI) (simply supported beam, Roark Table 8.1 case 1e).
    #[test]
    fn slow_moving_force_gives_the_static_midspan_deflection() {
        let mut model = ModelParams::default();
        model.simulation.speed_mps = 0.5;
        model.simulation.dt_s = 0.01;
        model.simulation.free_vibration_s = 0.0;
        let p = 1.0e5;
        let rec = simulate_moving_force(&model, &Damage::none(), p).unwrap();
        assert!(rec.front_bogie_acc_mps2.is_empty() && rec.wheel_acc_mps2[0].is_empty());
        let l = model.span_m();
        let i = rec
            .front_bogie_x_m
            .iter()
            .position(|&x| x >= l / 2.0 - 1e-9)
            .unwrap();
        let b = &model.bridge;
        let expected = -p * l.powi(3) / (48.0 * b.youngs_modulus_pa * b.second_moment_m4);
        let got = rec.midspan_disp_m[i];
        // Dynamic amplification at v = 0.5 m/s is of order v·T₁/L ≈ 5e-3 (Frýba α parameter).
        assert!(
            (got - expected).abs() <= 0.01 * expected.abs(),
            "midspan {got} m, static {expected} m"
        );
        assert_eq!(rec.len(), rec.time_s.len());
        assert!((rec.front_bogie_x_m[rec.len() - 1] - l).abs() < 0.5 * 0.01 + 1e-9);
    }
}

#[cfg(test)]
mod failure_tests {
    use super::*;

    /// Newmark with β = 0.05, γ = ½ is only conditionally stable (ω·Δt ≤ 1/√(γ/2 − β) ≈ 2.2;
    /// Bathe §9.4); the track's stiff rotational DOFs are far beyond that at Δt = 1.25 ms, so
    /// the state overflows and the pass must stop with the step and time.
    #[test]
    fn unstable_integration_reports_the_non_finite_step_and_time() {
        let mut model = ModelParams::default();
        model.simulation.newmark_beta = 0.05;
        match simulate_pass(&model, &Damage::none()) {
            Err(SolverError::NonFinite { step, time_s }) => {
                assert!(step > 0);
                let expected = step as f64 * model.simulation.dt_s;
                assert!(
                    (time_s - expected).abs() < 1e-12,
                    "t {time_s} vs {expected}"
                );
            }
            other => panic!("expected NonFinite, got {:?}", other.map(|r| r.len())),
        }
    }

    #[test]
    fn too_short_track_after_the_bridge_is_a_clear_error() {
        let mut model = ModelParams::default();
        model.track.margin_after_m = 30.0;
        match simulate_pass(&model, &Damage::none()) {
            Err(SolverError::InvalidModel(msg)) => {
                assert!(msg.contains("track.margin_after_m"), "{msg}");
            }
            other => panic!("expected InvalidModel, got {:?}", other.map(|r| r.len())),
        }
    }
}

#[cfg(test)]
mod sprung_mass_tests {
    use super::*;

    /// A 1-DOF-like vehicle (all axles at one point, negligible wheel and bogie masses, stiff
    /// primary suspension) as the sprung-mass verification needs: the pass runs, and its
    /// static state has the body sagging by m·g/k_total on its suspension (in series with the
    /// stiff primary springs), relative to the wheel.
    #[test]
    fn one_dof_like_vehicle_runs_and_sags_by_mg_over_k() {
        let mut model = ModelParams::default();
        let v = &mut model.vehicle;
        v.bogie_spacing_m = 0.0;
        v.axle_spacing_m = 0.0;
        v.wheel_mass_kg = 1e-3;
        v.bogie_mass_kg = 1e-3;
        v.bogie_inertia_kgm2 = 1e-3;
        v.body_mass_kg = 5750.0;
        v.primary_stiffness_npm = 1e12;
        v.primary_damping_nspm = 0.0;
        v.secondary_stiffness_npm = 1.595e6 / 2.0;
        v.secondary_damping_nspm = 0.0;
        model.simulation.free_vibration_s = 0.1;
        let x1 = -model.simulation.approach_m;
        let sys = Coupled::<f64>::new(
            &model,
            &Damage::none(),
            &[RailProfile::level()],
            x1,
            x1,
            25.0,
        )
        .unwrap();
        let contacts = sys.contacts(0.0).unwrap();
        let zw = sys.wheel_state(&contacts, 0, false)[0];
        let m = model.vehicle.total_mass_kg();
        let sag = sys.q[0][0] - zw;
        let expected = -5750.0 * 9.81 / 1.595e6 - (m - 4e-3) * 9.81 / 4e12;
        assert!(
            (sag - expected).abs() < 1e-6 * expected.abs(),
            "body sag {sag} m, expected {expected} m"
        );
        let rec = simulate_pass(&model, &Damage::none()).unwrap();
        assert!(rec.body_acc_mps2.iter().all(|a| a.is_finite()));
    }
}

#[cfg(test)]
mod head_tests {
    use super::*;

    /// A pass stopped after `k` samples is the whole pass's first `k` samples bit for bit
    /// (a damaged pass over its dead-load sag: every kernel, the profile terms included),
    /// and a head longer than the pass is the whole pass.
    #[test]
    fn a_pass_stopped_early_is_the_head_of_the_whole_pass() {
        let model = ModelParams::default();
        let damage = Damage {
            dead_load_sag: true,
            ..Damage::single(0.2, &[22, 23])
        };
        let whole = simulate_pass(&model, &damage).unwrap();
        let k = 1000;
        assert!(
            whole.len() > k + 500,
            "the whole pass has {} samples",
            whole.len()
        );
        let head = simulate_pass_head(&model, &damage, k).unwrap();
        assert_eq!(head.len(), k);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for (name, a, b) in [
            (
                "front bogie",
                &head.front_bogie_acc_mps2,
                &whole.front_bogie_acc_mps2,
            ),
            (
                "rear bogie",
                &head.rear_bogie_acc_mps2,
                &whole.rear_bogie_acc_mps2,
            ),
            ("midspan", &head.midspan_disp_m, &whole.midspan_disp_m),
            (
                "contact 4",
                &head.contact_force_n[3],
                &whole.contact_force_n[3],
            ),
            ("profile", &head.wheel1_profile_m, &whole.wheel1_profile_m),
            ("time", &head.time_s, &whole.time_s),
        ] {
            assert_eq!(bits(a), bits(&b[..k]), "{name}");
        }
        let longer = simulate_pass_head(&model, &damage, whole.len() + 10).unwrap();
        assert_eq!(longer, whole);
    }
}
