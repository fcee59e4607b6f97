//! Newmark-β time integration constants and the plain (constant-matrix) banded integrator.
//!
//! Newmark (1959): with `u`, `v`, `a` the displacement, velocity and acceleration,
//!
//! ```text
//! u_{n+1} = u_n + Δt·v_n + Δt²·((½ − β)·a_n + β·a_{n+1})
//! v_{n+1} = v_n + Δt·((1 − γ)·a_n + γ·a_{n+1})
//! ```
//!
//! Substituted into `M·a_{n+1} + C·v_{n+1} + K·u_{n+1} = F_{n+1}` this gives the effective
//! system (Bathe, *Finite Element Procedures*, 1996, Table 9.3)
//!
//! ```text
//! (K + a₀·M + a₁·C)·u_{n+1} = F_{n+1} + M·(a₀·u_n + a₂·v_n + a₃·a_n) + C·(a₁·u_n + a₄·v_n + a₅·a_n)
//! a₀ = 1/(β·Δt²), a₁ = γ/(β·Δt), a₂ = 1/(β·Δt), a₃ = 1/(2β) − 1, a₄ = γ/β − 1, a₅ = Δt/2·(γ/β − 2)
//! a_{n+1} = a₀·(u_{n+1} − u_n) − a₂·v_n − a₃·a_n,   v_{n+1} = v_n + Δt·(1 − γ)·a_n + Δt·γ·a_{n+1}
//! ```
//!
//! For constant `Δt` the effective matrix is constant, so it is factored once per pass.
//! Average acceleration (γ = ½, β = ¼) is unconditionally stable and, undamped, conserves
//! the energy `½·vᵀMv + ½·uᵀKu − Fᵀu` exactly for constant `F`.

// Index loops mirror the matrix formulas in the docs; iterator rewrites would obscure them.
#![allow(clippy::needless_range_loop)]

use super::SolverError;
use crate::linalg::{BandedSym, Lanes};

/// The Newmark parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewmarkBeta {
    pub beta: f64,
    pub gamma: f64,
}

/// The integration constants `a₀ … a₇` of one time step (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewmarkConstants {
    pub dt: f64,
    pub a0: f64,
    pub a1: f64,
    pub a2: f64,
    pub a3: f64,
    pub a4: f64,
    pub a5: f64,
    /// Δt·(1 − γ).
    pub a6: f64,
    /// Δt·γ.
    pub a7: f64,
}

impl NewmarkBeta {
    /// Average acceleration (trapezoidal rule): γ = ½, β = ¼ (Newmark 1959).
    pub const AVERAGE_ACCELERATION: Self = Self {
        beta: 0.25,
        gamma: 0.5,
    };

    /// The constants for time step `dt`.
    ///
    /// # Errors
    /// [`SolverError::InvalidModel`] for a non-positive `dt` or `β`, or a negative `γ`.
    pub fn constants(&self, dt: f64) -> Result<NewmarkConstants, SolverError> {
        let (b, g) = (self.beta, self.gamma);
        if !(dt > 0.0 && dt.is_finite() && b > 0.0 && b.is_finite() && g >= 0.0 && g.is_finite()) {
            return Err(SolverError::InvalidModel(format!(
                "Newmark needs dt > 0, beta > 0, gamma >= 0; got dt = {dt}, beta = {b}, gamma = {g}"
            )));
        }
        Ok(NewmarkConstants {
            dt,
            a0: 1.0 / (b * dt * dt),
            a1: g / (b * dt),
            a2: 1.0 / (b * dt),
            a3: 1.0 / (2.0 * b) - 1.0,
            a4: g / b - 1.0,
            a5: dt / 2.0 * (g / b - 2.0),
            a6: dt * (1.0 - g),
            a7: dt * g,
        })
    }
}

impl NewmarkConstants {
    /// `pm = a₀·u + a₂·v + a₃·a` and `pc = a₁·u + a₄·v + a₅·a`: the vectors the mass and
    /// damping matrices multiply on the right-hand side.
    #[inline]
    pub fn predictors<T: Lanes>(&self, u: &[T], v: &[T], a: &[T], pm: &mut [T], pc: &mut [T]) {
        for i in 0..u.len() {
            pm[i] = u[i] * self.a0 + v[i] * self.a2 + a[i] * self.a3;
            pc[i] = u[i] * self.a1 + v[i] * self.a4 + a[i] * self.a5;
        }
    }

    /// `[a₀·u + a₂·v + a₃·a, a₁·u + a₄·v + a₅·a]`: one DOF's pair of predictors
    /// ([`Self::predictors`]), as [`crate::linalg::banded::BandPair::mul_add`] takes them.
    #[inline(always)]
    pub fn predictor_pair<T: Lanes>(&self, u: T, v: T, a: T) -> [T; 2] {
        [
            u * self.a0 + v * self.a2 + a * self.a3,
            u * self.a1 + v * self.a4 + a * self.a5,
        ]
    }

    /// The step's new acceleration and velocity from the new displacement `u_new` and the
    /// old `u`, `v`, `a`: `a' = a₀·(u_new − u) − a₂·v − a₃·a`, `v' = v + (a₆·a + a₇·a')`.
    #[inline(always)]
    fn advance<T: Lanes>(&self, u_new: T, u: T, v: T, a: T) -> (T, T) {
        let a_new = (u_new - u) * self.a0 - v * self.a2 - a * self.a3;
        (a_new, v + (a * self.a6 + a_new * self.a7))
    }

    /// Given the new displacement `u_new`, updates `u`, `v`, `a` in place to step n+1.
    #[inline]
    pub fn update<T: Lanes>(&self, u_new: &[T], u: &mut [T], v: &mut [T], a: &mut [T]) {
        for i in 0..u.len() {
            let (a_new, v_new) = self.advance(u_new[i], u[i], v[i], a[i]);
            v[i] = v_new;
            a[i] = a_new;
            u[i] = u_new[i];
        }
    }

    /// [`Self::update`] and, in the same sweep, the next step's predictors of the new state
    /// into `p` ([`Self::predictor_pair`]): one pass over the DOF vectors instead of two,
    /// with the same arithmetic as `update` followed by `predictors`.
    ///
    /// # Panics
    /// If the lengths differ.
    #[inline(always)]
    pub fn update_and_predict<T: Lanes>(
        &self,
        u_new: &[T],
        u: &mut [T],
        v: &mut [T],
        a: &mut [T],
        p: &mut [[T; 2]],
    ) {
        let n = u.len();
        assert!(u_new.len() == n && v.len() == n && a.len() == n && p.len() == n);
        for ((((un, ui), vi), ai), pi) in u_new.iter().zip(u).zip(v).zip(a).zip(p) {
            let (a_new, v_new) = self.advance(*un, *ui, *vi, *ai);
            *pi = self.predictor_pair(*un, v_new, a_new);
            (*ui, *vi, *ai) = (*un, v_new, a_new);
        }
    }
}

/// A linear system `M·ü + C·u̇ + K·u = F(t)` with constant banded matrices, integrated with
/// Newmark-β and its effective matrix factored once.
#[derive(Debug, Clone)]
pub struct BandedNewmark {
    m: BandedSym,
    c: BandedSym,
    keff: BandedSym,
    k: NewmarkConstants,
    /// Displacement, velocity, acceleration at the current step.
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    pm: Vec<f64>,
    pc: Vec<f64>,
    rhs: Vec<f64>,
    tmp: Vec<f64>,
}

impl BandedNewmark {
    /// Factors `K + a₀·M + a₁·C`; the state starts at rest (`u = v = a = 0`).
    ///
    /// # Errors
    /// Bad Newmark constants or a non-positive-definite effective matrix.
    pub fn new(
        m: BandedSym,
        c: BandedSym,
        k: &BandedSym,
        scheme: NewmarkBeta,
        dt: f64,
    ) -> Result<Self, SolverError> {
        let nk = scheme.constants(dt)?;
        let mut keff = k.clone();
        keff.add_scaled(nk.a0, &m);
        keff.add_scaled(nk.a1, &c);
        keff.factor_in_place()?;
        let n = m.n();
        Ok(Self {
            m,
            c,
            keff,
            k: nk,
            u: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            pm: vec![0.0; n],
            pc: vec![0.0; n],
            rhs: vec![0.0; n],
            tmp: vec![0.0; n],
        })
    }

    /// Advances one step under the load `f_next = F(t_{n+1})`.
    ///
    /// # Panics
    /// If `f_next.len()` differs from the order.
    pub fn step(&mut self, f_next: &[f64]) {
        self.k
            .predictors(&self.u, &self.v, &self.a, &mut self.pm, &mut self.pc);
        self.m.mul_vec(&self.pm, &mut self.rhs);
        self.c.mul_vec(&self.pc, &mut self.tmp);
        for i in 0..self.rhs.len() {
            self.rhs[i] += self.tmp[i] + f_next[i];
        }
        self.keff.solve_in_place(&mut self.rhs);
        self.k
            .update(&self.rhs, &mut self.u, &mut self.v, &mut self.a);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Newmark average acceleration on an SDOF oscillator `m·ü + c·u̇ + k·u = F₀·sin(Ωt)`
    /// from rest vs the exact solution (Chopra, *Dynamics of Structures*, Eq. 3.2.2 + free
    /// damped response fitting u(0) = u̇(0) = 0). The scheme is second order, so the error at
    /// ω·Δt = 2π/1000 over ten periods is ≈ 2e-5 of the peak.
    #[test]
    fn newmark_matches_exact_damped_sdof_forced_response() {
        let (m, k, zeta): (f64, f64, f64) = (2.0, 800.0, 0.03);
        let wn = (k / m).sqrt();
        let c = 2.0 * zeta * m * wn;
        let (f0, w) = (5.0, 0.6 * wn);
        let dt = 2.0 * std::f64::consts::PI / wn / 1000.0;
        let mut bm = BandedSym::zeros(1, 0);
        bm.add(0, 0, m);
        let mut bc = BandedSym::zeros(1, 0);
        bc.add(0, 0, c);
        let mut bk = BandedSym::zeros(1, 0);
        bk.add(0, 0, k);
        let mut nm = BandedNewmark::new(bm, bc, &bk, NewmarkBeta::AVERAGE_ACCELERATION, dt)
            .expect("SDOF factors");
        // Exact: particular u_p = C sin Ωt + D cos Ωt, homogeneous e^{−ζωt}(A cos ω_d t + B sin ω_d t).
        let r: f64 = w / wn;
        let den = (1.0 - r * r).powi(2) + (2.0 * zeta * r).powi(2);
        let ust = f0 / k;
        let cc = ust * (1.0 - r * r) / den;
        let dd = ust * (-2.0 * zeta * r) / den;
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let aa = -dd;
        let bb = (zeta * wn * aa - cc * w) / wd;
        let exact = |t: f64| {
            (-zeta * wn * t).exp() * (aa * (wd * t).cos() + bb * (wd * t).sin())
                + cc * (w * t).sin()
                + dd * (w * t).cos()
        };
        let steps = 4000;
        let mut worst: f64 = 0.0;
        let mut peak: f64 = 0.0;
        for s in 1..=steps {
            let t = s as f64 * dt;
            nm.step(&[f0 * (w * t).sin()]);
            let e = exact(t);
            worst = worst.max((nm.u[0] - e).abs());
            peak = peak.max(e.abs());
        }
        let tol = 3e-5 * peak;
        assert!(
            worst <= tol,
            "max |u − u_exact| = {worst:e}, peak {peak:e}, tol {tol:e}"
        );
    }

    /// Undamped free vibration with average acceleration: no amplitude decay, and the known
    /// period elongation ΔT/T = (ω·Δt)²/12 (Chopra Eq. 5.5.1 family; Bathe §9.4).
    #[test]
    fn average_acceleration_has_no_decay_and_known_period_elongation() {
        let (m, k) = (1.0, (2.0 * std::f64::consts::PI).powi(2)); // T = 1 s
        let dt = 0.05; // ω·Δt = 0.314
        let mut bm = BandedSym::zeros(1, 0);
        bm.add(0, 0, m);
        let bc = BandedSym::zeros(1, 0);
        let mut bk = BandedSym::zeros(1, 0);
        bk.add(0, 0, k);
        let mut nm =
            BandedNewmark::new(bm, bc, &bk, NewmarkBeta::AVERAGE_ACCELERATION, dt).unwrap();
        nm.u[0] = 1.0;
        nm.a[0] = -k;
        let mut crossings = Vec::new();
        let mut prev = nm.u[0];
        let mut t_prev = 0.0;
        for s in 1..=2000 {
            nm.step(&[0.0]);
            let t = s as f64 * dt;
            let e = 0.5 * m * nm.v[0].powi(2) + 0.5 * k * nm.u[0].powi(2);
            assert!(
                (e - 0.5 * k).abs() <= 1e-12 * 0.5 * k,
                "step {s}: energy {e} vs {}",
                0.5 * k
            );
            if prev < 0.0 && nm.u[0] >= 0.0 {
                crossings.push(t_prev + dt * (-prev) / (nm.u[0] - prev));
            }
            prev = nm.u[0];
            t_prev = t;
        }
        let periods = (crossings.len() - 1) as f64;
        let period = (crossings[crossings.len() - 1] - crossings[0]) / periods;
        let wdt = 2.0 * std::f64::consts::PI * dt;
        // Exact discrete period of the trapezoidal rule: ω̃Δt = 2·atan(ωΔt/2).
        let expected = 2.0 * std::f64::consts::PI * dt / (2.0 * (wdt / 2.0).atan());
        assert!(
            (period - expected).abs() < 1e-4,
            "period {period}, expected {expected} (≈ 1 + (ωΔt)²/12 = {})",
            1.0 + wdt * wdt / 12.0
        );
    }
}
