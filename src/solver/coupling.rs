//! The moving wheel–rail coupling as a bordered (Schur-complement / Woodbury) update of the
//! factored banded track + bridge matrix, for a train of identical cars.
//!
//! With the wheels eliminated (`z_wi = nᵢᵀu`, `nᵢ` the Hermite vector of the rail element
//! under wheel i), one Newmark step (or the static solve) of the coupled system is
//!
//! ```text
//! [ B + Σᵢ nᵢ·wᵢᵀ   −Σᵢ nᵢ·pᵢᵀ ] [u]   [r_u]
//! [ −Σᵢ eᵢ·q̂ᵢᵀ          V      ] [q] = [r_q]
//! ```
//!
//! `B` the constant banded effective matrix (factored once), `V` the constant vehicle block
//! (block diagonal: one 6×6 block `V_c` per car, the same for every car), and per wheel the
//! moving vectors `wᵢ = c_w·nᵢ + c_w1·nᵢ′ + c_w2·nᵢ″`, `q̂ᵢ = c_q·nᵢ + c_q1·nᵢ′`, `pᵢ = c_p·eᵢ`
//! ([`CouplingCoef`]; `eᵢ` the wheel's attachment on its car's body/bogie DOFs). Writing
//! `u = u₀ + Z·s` with `u₀ = B⁻¹r_u`, `Z = B⁻¹N` and `s = Pᵀq − Wᵀu` leaves
//!
//! ```text
//! (I + WᵀZ)·s − Pᵀq = −Wᵀu₀,      V·q = r_q + E·Q̂ᵀu₀ + E·Q̂ᵀZ·s.
//! ```
//!
//! Each car's `q_c = V_c⁻¹·(r_q,c + Σ_{i∈c} eᵢ·(q̂ᵢᵀu₀ + (Q̂ᵀZ·s)ᵢ))` is eliminated with the
//! constant `V_c⁻¹` (inverted once per pass), which leaves a dense system of one unknown per
//! wheel (4 for one car):
//!
//! ```text
//! (I + WᵀZ − H·Q̂ᵀZ)·s = −Wᵀu₀ + Pᵀ·V⁻¹·(r_q + E·Q̂ᵀu₀),   Hᵢₖ = c_p·eᵢᵀ·V_c⁻¹·eₖ (i, k on car c).
//! ```
//!
//! **Choice of the fast path.** `nᵢ` combines the four rail unit vectors of its element, so
//! `Z` and the entries `WᵀZ`, `Q̂ᵀZ` are gathers from the columns `B⁻¹e_j` of the rail DOFs the
//! wheels visit. Those columns (≈ 680 for the paper pass) are computed once per pass
//! ([`InverseColumns`], four right-hand sides at a time); each step is then one banded solve for
//! `u₀` ([`crate::linalg::twochain`]), a gather of ≤ 16×16 entries per pair of wheels, a
//! (4·cars)² LU and ≤ 16 column AXPYs per wheel — no extra banded solve per step. Rejected: a
//! second banded solve per step for `Z·s` (a latency-bound sweep, slower than 16 vectorised
//! AXPYs) and a Woodbury update with `Z = B⁻¹N` solved per step (4 extra solves). Measured
//! split of a paper pass (perf, loaded 2-core machine): banded solve 35 %, `M`/`C` product
//! 19 %, this update 16–18 %, setup (columns, factorisations, static state) ≈ 15 %. Of the
//! update, 80 % was the full-length `u += Z·s` sweep (48 columns for 3 cars); the columns are
//! now cut to their numerical support ([`InverseColumns`], 25–40 % of the DOFs), and the
//! gather skips wheels outside a column's support: a 3-car pass 169 → 124 ms on-CPU, the
//! paper pass 52 → 45 ms (BENCHMARKS.md). Tried and rejected: caching each wheel pair's 4×4
//! block of gathered entries until one of the two wheels changes element (bit-identical, but
//! with every wheel changing element every ≈ 6 steps a third of the blocks are re-gathered
//! each step, and the key comparisons ate the rest: a 3-car pass 1.05–1.08× slower on-CPU, the
//! paper pass unchanged).

// Index loops mirror the matrix formulas in the docs; iterator rewrites would obscure them.
#![allow(clippy::needless_range_loop)]

use crate::linalg::{BandedSym, Lanes};
use crate::model::track::LinePoint;
use crate::model::vehicle::NQ;

/// Coefficients of the moving vectors (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CouplingCoef {
    pub cw: f64,
    pub cw1: f64,
    pub cw2: f64,
    pub cq: f64,
    pub cq1: f64,
    pub cp: f64,
}

/// Selected columns `B⁻¹e_j` of a factored banded matrix, each cut to its numerical support.
///
/// **Support.** The columns of a track on an elastic foundation decay exponentially away from
/// the wheel (and from the bridge, which carries the rail over its whole length), so most of a
/// column is many orders of magnitude below its peak. Every entry whose magnitude is at most
/// [`SUPPORT_CUTOFF`] times the column's largest is stored as an exact zero, and the column
/// keeps the index range between its first and last entry above the cut-off
/// ([`InverseColumns::support`]); the per-step update `u += Z·s` sweeps that range only. The
/// cut-off, 2⁻⁶⁰ ≈ 8.7·10⁻¹⁹, perturbs `B⁻¹` by far less than the round-off of the banded
/// solve itself (≈ 10⁻¹⁶ relative): a pass changes at round-off level, not physically
/// (`tests::truncated_columns_change_a_pass_by_round_off_only`). Measured (perf, paper pass
/// and a 3-car train): the full-length update was 80 % of this module's time.
#[derive(Debug, Clone)]
pub struct InverseColumns {
    n: usize,
    slot: Vec<u32>,
    data: Vec<f64>,
    /// Per slot, the half-open index range outside which the column is exactly zero.
    support: Vec<(u32, u32)>,
}

const NO_SLOT: u32 = u32::MAX;

/// Relative magnitude at or below which an inverse-column entry is set to zero (type docs).
pub const SUPPORT_CUTOFF: f64 = 1.0 / (1u64 << 60) as f64;

impl InverseColumns {
    /// Solves `B·x = e_j` for every `j` in `dofs` (duplicates ignored) and cuts each column
    /// to its support at [`SUPPORT_CUTOFF`] (type docs).
    ///
    /// # Panics
    /// If `b` is not factored or a DOF is out of range.
    pub fn new(b: &BandedSym, dofs: &[usize]) -> Self {
        Self::with_cutoff(b, dofs, SUPPORT_CUTOFF)
    }

    /// As [`InverseColumns::new`], cut at `cutoff` × each column's peak; `0` keeps every
    /// non-zero entry (the exact columns, for the static state, solved once per pass, whose
    /// residual is checked row by row against round-off).
    ///
    /// # Panics
    /// If `b` is not factored or a DOF is out of range.
    pub fn with_cutoff(b: &BandedSym, dofs: &[usize], cutoff: f64) -> Self {
        let n = b.n();
        let mut slot = vec![NO_SLOT; n];
        let mut order = Vec::new();
        for &d in dofs {
            if slot[d] == NO_SLOT {
                slot[d] = order.len() as u32;
                order.push(d);
            }
        }
        let mut data = b.inverse_columns(&order);
        let support = data
            .chunks_mut(n.max(1))
            .take(order.len())
            .map(|col| {
                let peak = col.iter().fold(0.0f64, |m, g| m.max(g.abs()));
                let cut = peak * cutoff;
                let lo = col.iter().position(|g| g.abs() > cut).unwrap_or(0);
                let hi = col
                    .iter()
                    .rposition(|g| g.abs() > cut)
                    .map_or(lo, |k| k + 1);
                col[..lo].iter_mut().for_each(|g| *g = 0.0);
                col[hi..].iter_mut().for_each(|g| *g = 0.0);
                (lo as u32, hi as u32)
            })
            .collect();
        Self {
            n,
            slot,
            data,
            support,
        }
    }

    /// The half-open range of indices outside which column `j` is exactly zero.
    ///
    /// # Panics
    /// If `j` was not precomputed.
    #[inline]
    pub fn support(&self, j: usize) -> std::ops::Range<usize> {
        let s = self.slot[j];
        assert!(s != NO_SLOT, "inverse column of DOF {j} not precomputed");
        let (lo, hi) = self.support[s as usize];
        lo as usize..hi as usize
    }

    /// Column `B⁻¹e_j`.
    ///
    /// # Panics
    /// If `j` was not precomputed (a caller bug: the visited range is computed up front).
    #[inline]
    pub fn col(&self, j: usize) -> &[f64] {
        let s = self.slot[j];
        assert!(s != NO_SLOT, "inverse column of DOF {j} not precomputed");
        let s = s as usize;
        &self.data[s * self.n..(s + 1) * self.n]
    }

    /// Entry `(B⁻¹)[i][j]`.
    #[inline]
    pub fn entry(&self, i: usize, j: usize) -> f64 {
        self.col(j)[i]
    }
}

/// The per-wheel sparse vectors of one step.
#[derive(Debug, Clone, Copy)]
struct Sparse4 {
    dofs: [Option<usize>; 4],
    n: [f64; 4],
    w: [f64; 4],
    q: [f64; 4],
}

fn dot4<T: Lanes>(v: &[f64; 4], dofs: &[Option<usize>; 4], x: &[T]) -> T {
    let mut s = T::default();
    for r in 0..4 {
        if let Some(d) = dofs[r] {
            s += x[d] * v[r];
        }
    }
    s
}

/// The constant parts of the bordered solve for one pass: the coefficients, the cars' common
/// `V_c⁻¹`, the wheel attachments and `Hᵢₖ = c_p·eᵢᵀ·V_c⁻¹·eₖ` (module docs), with scratch.
#[derive(Debug, Clone)]
pub struct Bordered<T: Lanes = f64> {
    coef: CouplingCoef,
    attach: [[f64; NQ]; 4],
    vinv: [[f64; NQ]; NQ],
    h: [[f64; 4]; 4],
    sparse: Vec<Sparse4>,
    gq: Vec<f64>,
    a: Vec<f64>,
    b: Vec<T>,
}

impl<T: Lanes> Bordered<T> {
    /// The solve for cars with vehicle block `vmat`, wheel attachments `attach` (wheel i of a
    /// car on its body/bogie DOFs) and coefficients `coef`.
    ///
    /// A body/bogie DOF with no stiffness, damping, mass or attachment at all (the pitch of a
    /// car whose axles or bogies coincide, e.g. a 1-DOF-like sprung mass in a static solve)
    /// has an all-zero row and column in `vmat`: it is held at zero.
    ///
    /// # Panics
    /// If `vmat` is otherwise singular (cannot happen for positive masses and stiffnesses).
    pub fn new(coef: CouplingCoef, attach: &[[f64; NQ]; 4], vmat: &[[f64; NQ]; NQ]) -> Self {
        let mut v = *vmat;
        for k in 0..NQ {
            let free = (0..NQ).all(|j| v[k][j] == 0.0 && v[j][k] == 0.0)
                && attach.iter().all(|e| e[k] == 0.0);
            if free {
                v[k][k] = 1.0;
            }
        }
        let vinv = invert(v);
        let mut h = [[0.0; 4]; 4];
        for i in 0..4 {
            for k in 0..4 {
                let mut acc = 0.0;
                for a in 0..NQ {
                    for b in 0..NQ {
                        acc += attach[i][a] * vinv[a][b] * attach[k][b];
                    }
                }
                h[i][k] = coef.cp * acc;
            }
        }
        Self {
            coef,
            attach: *attach,
            vinv,
            h,
            sparse: Vec::new(),
            gq: Vec::new(),
            a: Vec::new(),
            b: Vec::new(),
        }
    }

    /// Solves the bordered system of the module docs for the wheels at `contacts` (4 per car,
    /// car by car) with the cars' right-hand sides `rq`. On entry `u` holds `u₀ = B⁻¹r_u`; on
    /// exit it holds `u`; `q` receives each car's body/bogie DOFs.
    ///
    /// # Panics
    /// If a wheel's DOF has no precomputed inverse column, the slices disagree in length, or
    /// the wheel system is singular (not for a validated model).
    #[inline(always)]
    pub fn solve(
        &mut self,
        contacts: &[LinePoint],
        cols: &InverseColumns,
        u: &mut [T],
        rq: &[[T; NQ]],
        q: &mut [[T; NQ]],
    ) {
        let coef = self.coef;
        let m = contacts.len();
        assert!(m == 4 * rq.len() && rq.len() == q.len(), "4 wheels per car");
        self.sparse.clear();
        self.sparse.extend(contacts.iter().map(|c| {
            let h = &c.shape;
            Sparse4 {
                dofs: c.dofs,
                n: h.n,
                w: std::array::from_fn(|r| {
                    coef.cw * h.n[r] + coef.cw1 * h.d1[r] + coef.cw2 * h.d2[r]
                }),
                q: std::array::from_fn(|r| coef.cq * h.n[r] + coef.cq1 * h.d1[r]),
            }
        }));
        let sp = &self.sparse;
        self.gq.clear();
        self.gq.resize(m * m, 0.0);
        self.a.clear();
        self.a.resize(m * m, 0.0);
        self.b.clear();
        self.b.resize(m, T::default());
        // WᵀZ into a, Q̂ᵀZ into gq (row-major m×m).
        for j in 0..m {
            for bb in 0..4 {
                let Some(db) = sp[j].dofs[bb] else { continue };
                let nb = sp[j].n[bb];
                if nb == 0.0 {
                    continue;
                }
                let col = cols.col(db);
                let support = cols.support(db);
                for i in 0..m {
                    // Wheels whose DOFs all lie outside the column's support gather zeros.
                    if !sp[i].dofs.iter().flatten().any(|d| support.contains(d)) {
                        continue;
                    }
                    let (mut sw, mut sq) = (0.0, 0.0);
                    for r in 0..4 {
                        if let Some(da) = sp[i].dofs[r] {
                            sw += sp[i].w[r] * col[da];
                            sq += sp[i].q[r] * col[da];
                        }
                    }
                    self.a[i * m + j] += sw * nb;
                    self.gq[i * m + j] += sq * nb;
                }
            }
        }
        // Per car: y_c = V_c⁻¹·(r_q,c + E·Q̂ᵀu₀); rows of the wheel system.
        for (car, (rqc, qc)) in rq.iter().zip(q.iter_mut()).enumerate() {
            let w0 = 4 * car;
            let mut rhs_q = *rqc;
            for i in 0..4 {
                let qu0 = dot4(&sp[w0 + i].q, &sp[w0 + i].dofs, u);
                for k in 0..NQ {
                    rhs_q[k] += qu0 * self.attach[i][k];
                }
            }
            let y = matvec(&self.vinv, &rhs_q);
            *qc = y;
            for i in 0..4 {
                let row = w0 + i;
                self.b[row] =
                    dot_nq(&self.attach[i], &y) * coef.cp - dot4(&sp[row].w, &sp[row].dofs, u);
                for j in 0..m {
                    let mut hq = 0.0;
                    for k in 0..4 {
                        hq += self.h[i][k] * self.gq[(w0 + k) * m + j];
                    }
                    self.a[row * m + j] -= hq;
                }
                self.a[row * m + row] += 1.0;
            }
        }
        lu_solve_in_place(&mut self.a, &mut self.b, m);
        let s = &self.b;
        // q_c += V_c⁻¹·E·(Q̂ᵀZ·s).
        for (car, qc) in q.iter_mut().enumerate() {
            let mut f = [T::default(); NQ];
            for i in 0..4 {
                let row = 4 * car + i;
                let mut gs = T::default();
                for j in 0..m {
                    gs += s[j] * self.gq[row * m + j];
                }
                for k in 0..NQ {
                    f[k] += gs * self.attach[i][k];
                }
            }
            let dq = matvec(&self.vinv, &f);
            for k in 0..NQ {
                qc[k] += dq[k];
            }
        }
        // u += Σⱼ sⱼ·Zⱼ = Σⱼ Σ_b sⱼ·nⱼ[b]·B⁻¹e_b, four columns per sweep over the union of
        // their supports (the four DOFs of one wheel's element have nearly the same support;
        // outside a column's own support its entries are exact zeros).
        let mut terms: Vec<(T, &[f64], std::ops::Range<usize>)> = Vec::with_capacity(4 * m);
        for j in 0..m {
            for bb in 0..4 {
                let Some(db) = sp[j].dofs[bb] else { continue };
                let nb = sp[j].n[bb];
                if nb != 0.0 {
                    terms.push((s[j] * nb, cols.col(db), cols.support(db)));
                }
            }
        }
        for group in terms.chunks(4) {
            match group {
                [(c0, g0, r0), (c1, g1, r1), (c2, g2, r2), (c3, g3, r3)] => {
                    let lo = r0.start.min(r1.start).min(r2.start).min(r3.start);
                    let hi = r0.end.max(r1.end).max(r2.end).max(r3.end);
                    let (c0, c1, c2, c3) = (*c0, *c1, *c2, *c3);
                    let (g0, g1, g2, g3) = (&g0[lo..hi], &g1[lo..hi], &g2[lo..hi], &g3[lo..hi]);
                    for (k, ui) in u[lo..hi].iter_mut().enumerate() {
                        *ui += c0 * g0[k] + c1 * g1[k] + c2 * g2[k] + c3 * g3[k];
                    }
                }
                _ => {
                    for (c, g, r) in group {
                        for (ui, gi) in u[r.clone()].iter_mut().zip(&g[r.clone()]) {
                            *ui += *c * *gi;
                        }
                    }
                }
            }
        }
    }
}

fn dot_nq<T: Lanes>(a: &[f64; NQ], b: &[T; NQ]) -> T {
    let mut s = T::default();
    for k in 0..NQ {
        s += b[k] * a[k];
    }
    s
}

fn matvec<T: Lanes>(m: &[[f64; NQ]; NQ], x: &[T; NQ]) -> [T; NQ] {
    std::array::from_fn(|i| dot_nq(&m[i], x))
}

/// The inverse of a small dense matrix by Gauss–Jordan elimination with partial pivoting.
///
/// # Panics
/// If the matrix is singular.
fn invert(mut a: [[f64; NQ]; NQ]) -> [[f64; NQ]; NQ] {
    let mut inv = [[0.0; NQ]; NQ];
    for (i, row) in inv.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for c in 0..NQ {
        let p = (c..NQ)
            .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
            .expect("non-empty");
        assert!(a[p][c] != 0.0, "singular vehicle block");
        a.swap(c, p);
        inv.swap(c, p);
        let d = a[c][c];
        for k in 0..NQ {
            a[c][k] /= d;
            inv[c][k] /= d;
        }
        for r in 0..NQ {
            if r != c {
                let f = a[r][c];
                if f != 0.0 {
                    for k in 0..NQ {
                        a[r][k] -= f * a[c][k];
                        inv[r][k] -= f * inv[c][k];
                    }
                }
            }
        }
    }
    inv
}

/// Gaussian elimination with partial pivoting of the row-major `m×m` system `a·x = b`; `b`
/// receives `x`.
fn lu_solve_in_place<T: Lanes>(a: &mut [f64], b: &mut [T], m: usize) {
    for c in 0..m {
        let p = (c..m)
            .max_by(|&i, &j| a[i * m + c].abs().total_cmp(&a[j * m + c].abs()))
            .expect("non-empty");
        if p != c {
            for k in 0..m {
                a.swap(c * m + k, p * m + k);
            }
            b.swap(c, p);
        }
        let d = a[c * m + c];
        for r in c + 1..m {
            let f = a[r * m + c] / d;
            if f != 0.0 {
                for k in c..m {
                    a[r * m + k] -= f * a[c * m + k];
                }
                let bc = b[c];
                b[r] -= bc * f;
            }
        }
    }
    for r in (0..m).rev() {
        let mut s = b[r];
        for k in r + 1..m {
            s -= b[k] * a[r * m + k];
        }
        // Division by the pivot as a product with its inverse would change the rounding:
        // divide lane by lane.
        b[r] = T::from_fn(|l| s.lane(l) / a[r * m + r]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::banded::tests::random_spd;
    use crate::model::element::Hermite;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The bordered update against a dense LU of the full (n + 6·cars)² non-symmetric coupled
    /// matrix, on seeded random banded SPD `B`, random wheel elements and coefficients, for
    /// one and for three cars.
    #[test]
    fn bordered_update_matches_dense_solve_of_the_coupled_matrix() {
        let sizes = [
            (12usize, 3usize, 1usize),
            (60, 5, 1),
            (300, 8, 1),
            (60, 5, 3),
            (300, 8, 3),
            (1200, 6, 3),
        ];
        let mut truncated = false;
        for (case, &(nodes, kd, cars)) in sizes.iter().enumerate() {
            let mut rng = ChaCha8Rng::seed_from_u64(40 + case as u64);
            // Node k has DOFs (2k, 2k+1): a beam-like numbering.
            let n = 2 * nodes;
            let nq = NQ * cars;
            let (mut b, band_dense) = random_spd(n, kd, 90 + case as u64);
            let mut dense = DMatrix::<f64>::zeros(n + nq, n + nq);
            dense.view_mut((0, 0), (n, n)).copy_from(&band_dense);
            let le = 0.3;
            let contacts: Vec<LinePoint> = (0..4 * cars)
                .map(|_| {
                    let e = rng.random_range(0..nodes - 1);
                    let d = |k: usize| Some(k);
                    LinePoint {
                        dofs: [d(2 * e), d(2 * e + 1), d(2 * e + 2), d(2 * e + 3)],
                        element: e,
                        shape: Hermite::at(rng.random_range(0.0..1.0), le),
                    }
                })
                .collect();
            let coef = CouplingCoef {
                cw: rng.random_range(0.5..2.0),
                cw1: rng.random_range(-0.3..0.3),
                cw2: rng.random_range(-0.1..0.1),
                cq: rng.random_range(0.5..2.0),
                cq1: rng.random_range(-0.3..0.3),
                cp: rng.random_range(0.5..2.0),
            };
            let attach: [[f64; NQ]; 4] =
                std::array::from_fn(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)));
            let mut vmat = [[0.0; NQ]; NQ];
            for k in 0..NQ {
                for l in 0..NQ {
                    vmat[k][l] = rng.random_range(-0.5..0.5);
                }
                vmat[k][k] += 6.0;
            }
            // Dense coupled matrix: wheel i belongs to car i / 4.
            for (i, c) in contacts.iter().enumerate() {
                let h = &c.shape;
                let (car, e) = (i / 4, &attach[i % 4]);
                let w: Vec<f64> = (0..4)
                    .map(|r| coef.cw * h.n[r] + coef.cw1 * h.d1[r] + coef.cw2 * h.d2[r])
                    .collect();
                let qh: Vec<f64> = (0..4)
                    .map(|r| coef.cq * h.n[r] + coef.cq1 * h.d1[r])
                    .collect();
                for r in 0..4 {
                    let dr = c.dofs[r].unwrap();
                    for s in 0..4 {
                        let ds = c.dofs[s].unwrap();
                        dense[(dr, ds)] += h.n[r] * w[s];
                    }
                    for k in 0..NQ {
                        let qk = n + NQ * car + k;
                        dense[(dr, qk)] -= h.n[r] * coef.cp * e[k];
                        dense[(qk, dr)] -= e[k] * qh[r];
                    }
                }
            }
            for car in 0..cars {
                for k in 0..NQ {
                    for l in 0..NQ {
                        dense[(n + NQ * car + k, n + NQ * car + l)] += vmat[k][l];
                    }
                }
            }
            let ru: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let rq: Vec<[f64; NQ]> = (0..cars)
                .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
                .collect();
            let mut full_rhs = DVector::zeros(n + nq);
            full_rhs.rows_mut(0, n).copy_from_slice(&ru);
            for (car, r) in rq.iter().enumerate() {
                full_rhs.rows_mut(n + NQ * car, NQ).copy_from_slice(r);
            }
            let expected = dense.clone().lu().solve(&full_rhs).expect("dense solve");

            b.factor_in_place().unwrap();
            let dofs: Vec<usize> = contacts
                .iter()
                .flat_map(|c| c.dofs.map(|d| d.unwrap()))
                .collect();
            let cols = InverseColumns::new(&b, &dofs);
            truncated |= dofs.iter().any(|&d| cols.support(d).len() < n);
            let mut u = ru.clone();
            b.solve_in_place(&mut u);
            let mut q = vec![[0.0; NQ]; cars];
            Bordered::new(coef, &attach, &vmat).solve(&contacts, &cols, &mut u, &rq, &mut q);
            let scale = expected.amax();
            let tol = f64::EPSILON * 64.0 * (n + nq) as f64 * scale;
            for i in 0..n + nq {
                let got = if i < n {
                    u[i]
                } else {
                    q[(i - n) / NQ][(i - n) % NQ]
                };
                assert!(
                    (got - expected[i]).abs() <= tol,
                    "case {case} (n={n}, kd={kd}, cars {cars}) index {i}: got {got}, expected {}, \
                     tol {tol:e}",
                    expected[i]
                );
            }
        }
        assert!(truncated, "no case exercised a column cut to its support");
    }

    /// The columns cut to their support against a dense inverse: inside the support they are
    /// the inverse's columns to round-off, outside it exact zeros where the inverse is at most
    /// the cut-off times the column's peak; the support ends are above the cut-off.
    #[test]
    fn inverse_columns_keep_the_inverse_down_to_the_cut_off() {
        let (n, kd) = (900, 6);
        let (mut b, dense) = random_spd(n, kd, 77);
        let inv = dense.try_inverse().expect("SPD");
        b.factor_in_place().unwrap();
        let dofs = [0usize, 1, 450, 451, 898, 899];
        let cols = InverseColumns::new(&b, &dofs);
        let mut cut_somewhere = false;
        for &j in &dofs {
            let exact = inv.column(j);
            let peak = exact.amax();
            let r = cols.support(j);
            cut_somewhere |= r.len() < n;
            let g = cols.col(j);
            assert!(g[r.start].abs() > SUPPORT_CUTOFF * peak * 0.99);
            assert!(g[r.end - 1].abs() > SUPPORT_CUTOFF * peak * 0.99);
            for i in 0..n {
                if r.contains(&i) {
                    // Absolute round-off of the solve, relative to the column's peak.
                    assert!(
                        (g[i] - exact[i]).abs() <= 1e-13 * peak,
                        "column {j} row {i}"
                    );
                } else {
                    assert_eq!(g[i], 0.0, "column {j} row {i} outside the support");
                    assert!(exact[i].abs() <= SUPPORT_CUTOFF * peak * 1.01 + 1e-15 * peak);
                }
            }
        }
        assert!(
            cut_somewhere,
            "the test matrix's inverse should decay below the cut-off"
        );
    }
}
