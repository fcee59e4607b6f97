//! A banded SPD solve split into two independent substitution chains.
//!
//! A banded triangular solve is latency-bound: row `i` needs row `i − 1`'s result, so one
//! right-hand side runs at one dependent multiply–subtract per row whatever the SIMD width.
//! Splitting the DOFs at the middle of the band by a separator `S` of `kd` DOFs (one level of
//! nested dissection; George 1973, *SIAM J. Numer. Anal.* 10, 345) gives two halves `A`
//! (numbered left to right) and `B` (numbered right to left) that do not touch each other:
//!
//! ```text
//! P·K·Pᵀ = [ K_AA   0     K_AS ]        L = [ L_A   0    0  ]
//!          [ 0      K_BB  K_BS ]            [ 0     L_B  0  ]
//!          [ K_SA   K_SB  K_SS ]            [ L_SA  L_SB L_S ]
//! ```
//!
//! `K_AA`, `K_BB` are banded (kd) and factored as [`BandedSym`]; `K_SA` touches only the last
//! `kd` DOFs of `A` (and `K_SB` the last of `B` in its reversed numbering), so `L_SA`, `L_SB`
//! are `kd × kd` blocks, and `L_S·D_S·L_Sᵀ = K_SS − L_SA·D_A·L_SAᵀ − L_SB·D_B·L_SBᵀ` is a small
//! dense LDLᵀ. The forward and backward sweeps of `A` and `B` run interleaved in one loop:
//! two independent dependency chains of length ≈ n/2 instead of one of length n.
//!
//! **Solve layout.** Both sweeps are written as dot products, `y_p = b_p − Σ L[p][j]·y_j`
//! forward and `x_p = z_p − Σ L[j][p]·x_j` backward (the transposed rows stored separately),
//! on copies of `A` and `B` padded with `kd` zeros either side, so every row is the same
//! fixed-length product (compile-time length for `kd = 6`, the track + bridge band) with
//! no edge cases; the newest value enters last, so a row waits on its predecessor for one
//! multiply and one subtract only. It replaced a column-oriented backward sweep and a
//! run-time-length forward one; together with the single-index [`super::banded::BandPair`]
//! the paper pass went from 50.4–54.9 ms to 38.9–39.7 ms (`newmark/paper_pass_1core`, two
//! runs on the idle 2-core machine, both builds measured back to back; BENCHMARKS.md).
//! (`m ≤ nb` by construction, so the forward loop's tail runs `B` alone.)
//!
//! **Packed chains.** The two chains do the same operations on different numbers, so they
//! are stored side by side: entry `p` of the solve buffer is `[y_A[p], y_B[p]]` and the
//! factors of the common rows `0..m` are packed the same way, so one row of both chains is
//! one pass over `kd` pairs (two-wide vector operations for one pass on SSE2) instead of two
//! interleaved scalar rows. Each lane does exactly the arithmetic of its chain in the same
//! order: the solution is bit for bit that of the unpacked solve. The sweeps over the common
//! rows also keep the last `kd` results in registers (`forward_pairs`, `backward_pairs`),
//! so that a row waits on the previous one for a multiply and a subtract only, not for a
//! store and its reload. Measured (perf): the solve was about a fifth of a 3-car pass
//! before and is 18 % after (with the rest of the step also faster; BENCHMARKS.md, issue 9).

// Index loops mirror the matrix formulas in the docs.
#![allow(clippy::needless_range_loop)]

use super::LinalgError;
use super::banded::BandedSym;
use super::lanes::Lanes;

/// A factored SPD banded matrix, solvable with two interleaved chains (module docs).
#[derive(Debug, Clone)]
pub struct TwoChain {
    n: usize,
    kd: usize,
    /// Number of DOFs of `A` (original indices `0..m`).
    m: usize,
    /// Number of DOFs of `B` (original indices `m + kd..n`, numbered from `n − 1` down).
    nb: usize,
    /// The factors of `A` and `B` in the solve layout.
    ca: Chain,
    cb: Chain,
    /// `ca.fwd` and `cb.fwd` packed for the rows `0..m` both chains have ([`pack`]).
    fwd2: Vec<[f64; 2]>,
    /// `ca.bwd` and `cb.bwd` packed likewise.
    bwd2: Vec<[f64; 2]>,
    /// `L_SA[s][t]` for the last `kd` DOFs of `A` (`t` ↔ original `m − kd + t`).
    lsa: Vec<f64>,
    /// `L_SB[s][t]` for the last `kd` DOFs of `B` (`t` ↔ B position `nb − kd + t`).
    lsb: Vec<f64>,
    /// Dense unit-lower `L_S` (row-major `kd × kd`) with `1/D_S` on its diagonal.
    ls: Vec<f64>,
}

impl TwoChain {
    /// Factors `k` (unfactored, SPD).
    ///
    /// # Errors
    /// [`LinalgError::NotPositiveDefinite`] (pivot indices are those of the split ordering),
    /// or [`LinalgError::TooSmallToSplit`] if `n < 4·(kd + 1)`.
    pub fn new(k: &BandedSym) -> Result<Self, LinalgError> {
        let (n, kd) = (k.n(), k.kd());
        if n < 4 * (kd + 1) {
            return Err(LinalgError::TooSmallToSplit { n, kd });
        }
        let m = (n - kd) / 2;
        let nb = n - m - kd;
        let bidx = |p: usize| n - 1 - p;
        let mut la = BandedSym::zeros(m, kd);
        for i in 0..m {
            for j in i.saturating_sub(kd)..=i {
                la.add(i, j, k.get(i, j));
            }
        }
        let mut lb = BandedSym::zeros(nb, kd);
        for p in 0..nb {
            for q in p.saturating_sub(kd)..=p {
                lb.add(p, q, k.get(bidx(p), bidx(q)));
            }
        }
        la.factor_in_place()?;
        lb.factor_in_place()?;
        // x_s = L⁻¹·k_s restricted to the trailing kd rows (zeros before them).
        let trailing = |l: &BandedSym, len: usize, a: &[f64]| -> Vec<f64> {
            let base = len - kd;
            let mut x = a.to_vec();
            for t in 0..kd {
                let i = base + t;
                let mut s = x[t];
                for u in 0..t {
                    let j = base + u;
                    if i - j <= kd {
                        s -= l.get(i, j) * x[u];
                    }
                }
                x[t] = s;
            }
            x
        };
        let mut xa = vec![vec![0.0; kd]; kd];
        let mut xb = vec![vec![0.0; kd]; kd];
        for s in 0..kd {
            let si = m + s;
            let a: Vec<f64> = (0..kd).map(|t| k.get(si, m - kd + t)).collect();
            xa[s] = trailing(&la, m, &a);
            let b: Vec<f64> = (0..kd).map(|t| k.get(si, bidx(nb - kd + t))).collect();
            xb[s] = trailing(&lb, nb, &b);
        }
        // 1/D of the trailing rows (stored inverted on the diagonal).
        let dinv_a: Vec<f64> = (0..kd).map(|t| la.get(m - kd + t, m - kd + t)).collect();
        let dinv_b: Vec<f64> = (0..kd).map(|t| lb.get(nb - kd + t, nb - kd + t)).collect();
        let mut lsa = vec![0.0; kd * kd];
        let mut lsb = vec![0.0; kd * kd];
        let mut schur = vec![0.0; kd * kd];
        for s in 0..kd {
            for t in 0..kd {
                lsa[s * kd + t] = xa[s][t] * dinv_a[t];
                lsb[s * kd + t] = xb[s][t] * dinv_b[t];
            }
            for r in 0..kd {
                let mut v = k.get(m + s, m + r);
                for t in 0..kd {
                    v -= xa[s][t] * xa[r][t] * dinv_a[t] + xb[s][t] * xb[r][t] * dinv_b[t];
                }
                schur[s * kd + r] = v;
            }
        }
        // Dense LDLᵀ of the Schur complement.
        let mut ls = vec![0.0; kd * kd];
        let mut d = vec![0.0; kd];
        for i in 0..kd {
            for j in 0..i {
                let mut v = schur[i * kd + j];
                for q in 0..j {
                    v -= ls[i * kd + q] * d[q] * ls[j * kd + q];
                }
                ls[i * kd + j] = v / d[j];
            }
            let mut v = schur[i * kd + i];
            for q in 0..i {
                v -= ls[i * kd + q].powi(2) * d[q];
            }
            if !(v.is_finite() && v > 0.0) {
                return Err(LinalgError::NotPositiveDefinite {
                    pivot: m + nb + i,
                    value: v,
                });
            }
            d[i] = v;
            ls[i * kd + i] = 1.0 / v;
        }
        let (ca, cb) = (Chain::new(&la), Chain::new(&lb));
        let fwd2 = pack(&ca.fwd, &cb.fwd[..m * kd]);
        let bwd2 = pack(&ca.bwd, &cb.bwd[..m * kd]);
        Ok(Self {
            n,
            kd,
            m,
            nb,
            ca,
            cb,
            fwd2,
            bwd2,
            lsa,
            lsb,
            ls,
        })
    }

    /// Order of the matrix.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Solves `K·x = b` in place.
    ///
    /// # Panics
    /// If `b.len() != n`.
    pub fn solve_in_place<T: Lanes>(&self, b: &mut [T]) {
        let mut scratch = Vec::new();
        self.solve_in_place_with(b, &mut scratch);
    }

    /// [`Self::solve_in_place`] with a caller-kept scratch buffer (no allocation once warm):
    /// `A` and `B` (the latter in its reversed numbering) are copied into it side by side,
    /// `A` in lane 0 and `B` in lane 1 of each entry, with `kd` zeros either side, so that
    /// every row of both chains is the same fixed-length dot product (module docs, "Solve
    /// layout" and "Packed chains").
    ///
    /// # Panics
    /// If `b.len() != n`.
    #[inline(always)]
    pub fn solve_in_place_with<T: Lanes>(&self, b: &mut [T], scratch: &mut Vec<[T; 2]>) {
        match self.kd {
            6 => self.solve_impl::<6, T>(b, scratch),
            _ => self.solve_impl::<0, T>(b, scratch),
        }
    }

    /// The solve with the half-bandwidth fixed at compile time (`K = kd`), or read at run
    /// time (`K = 0`): the same arithmetic in the same order either way.
    #[inline(always)]
    fn solve_impl<const K: usize, T: Lanes>(&self, b: &mut [T], scratch: &mut Vec<[T; 2]>) {
        assert_eq!(b.len(), self.n);
        let (kd, m, nb) = (self.kd, self.m, self.nb);
        let k = if K > 0 { K } else { kd };
        debug_assert_eq!(k, kd);
        let (head, rest) = b.split_at_mut(m);
        let (sep, tail) = rest.split_at_mut(kd);
        let zero = [T::default(); 2];
        // Lane 0 (A) stays zero past its `m` rows: B's extra rows run on lane 1 alone.
        if K > 0 {
            // The packed sweeps read the right-hand side from `head` and `tail` and write
            // every row of both chains, so only the zero padding either side, lane 0 past
            // `m` and B's extra rows are set here (no full clear, no copy of `b` in).
            scratch.resize(nb + 2 * kd, zero);
            scratch[..kd].fill(zero);
            scratch[kd + nb..].fill(zero);
            for (i, yp) in scratch[kd + m..kd + nb].iter_mut().enumerate() {
                *yp = [T::default(), tail[nb - 1 - (m + i)]];
            }
        } else {
            scratch.clear();
            scratch.resize(nb + 2 * kd, zero);
            for (yp, h) in scratch[kd..kd + m].iter_mut().zip(head.iter()) {
                yp[0] = *h;
            }
            for (yp, t) in scratch[kd..kd + nb].iter_mut().zip(tail.iter().rev()) {
                yp[1] = *t;
            }
        }
        let y = &mut scratch[..nb + 2 * kd];
        // Forward sweeps: both chains in one packed row, then B's last row(s) alone.
        if K > 0 {
            forward_pairs::<K, T>(&self.fwd2, y, m, |p| [head[p], tail[nb - 1 - p]]);
        } else {
            for p in 0..m {
                forward_pair::<K, T>(k, &self.fwd2, y, p);
            }
        }
        for p in m..nb {
            forward_row::<K, T>(k, &self.cb.fwd, y, p);
        }
        // Separator: y_S = L_S⁻¹·(b_S − L_SA·y_A − L_SB·y_B).
        for s in 0..kd {
            let mut v = sep[s];
            for t in 0..kd {
                v -= y[m + t][0] * self.lsa[s * kd + t];
                v -= y[nb + t][1] * self.lsb[s * kd + t];
            }
            for q in 0..s {
                v -= sep[q] * self.ls[s * kd + q];
            }
            sep[s] = v;
        }
        // Diagonal. With `K > 0` only the rows from `lo` on, which the separator's coupling
        // corrects below (the last `kd` of each chain) and B's extra rows; the packed backward
        // sweep scales the rows before `lo` as it reads them (the same products).
        let lo = if K > 0 { m - kd } else { 0 };
        for (yp, d) in y[kd + lo..kd + m].iter_mut().zip(&self.ca.dinv[lo..]) {
            yp[0] *= *d;
        }
        for (yp, d) in y[kd + lo..kd + nb].iter_mut().zip(&self.cb.dinv[lo..]) {
            yp[1] *= *d;
        }
        for s in 0..kd {
            sep[s] *= self.ls[s * kd + s];
        }
        // Backward: separator, then its coupling into the two trailing blocks.
        for s in (0..kd).rev() {
            let xs = sep[s];
            for q in 0..s {
                sep[q] -= xs * self.ls[s * kd + q];
            }
        }
        for s in 0..kd {
            let xs = sep[s];
            for t in 0..kd {
                y[m + t][0] -= xs * self.lsa[s * kd + t];
                y[nb + t][1] -= xs * self.lsb[s * kd + t];
            }
        }
        // Backward sweeps: B's last row(s) alone, then both chains packed.
        for p in (m..nb).rev() {
            backward_row::<K, T>(k, &self.cb.bwd, y, p);
        }
        if K > 0 {
            // Rows 0..m straight into `head` and `tail`; B's extra rows from the buffer.
            let (da, db) = (&self.ca.dinv, &self.cb.dinv);
            let z = |p: usize| {
                let v = y[p + K];
                if p < lo {
                    [v[0] * da[p], v[1] * db[p]]
                } else {
                    v
                }
            };
            backward_pairs::<K, T>(&self.bwd2, y, m, z, |p, v| {
                head[p] = v[0];
                tail[nb - 1 - p] = v[1];
            });
            for (i, yp) in y[kd + m..kd + nb].iter().enumerate() {
                tail[nb - 1 - (m + i)] = yp[1];
            }
        } else {
            for p in (0..m).rev() {
                backward_pair::<K, T>(k, &self.bwd2, y, p);
            }
            for (h, yp) in head.iter_mut().zip(&y[kd..kd + m]) {
                *h = yp[0];
            }
            for (t, yp) in tail.iter_mut().zip(y[kd..kd + nb].iter().rev()) {
                *t = yp[1];
            }
        }
    }
}

/// The factors of `A` and `B` side by side for their common rows `0..m` (lane 0 `A`,
/// lane 1 `B`), in the layout of [`Chain`].
fn pack(a: &[f64], b: &[f64]) -> Vec<[f64; 2]> {
    a.iter().zip(b).map(|(&x, &y)| [x, y]).collect()
}

/// One chain's factor in the solve layout (module docs): `fwd` row `p` holds
/// `L[p][p−kd] … L[p][p−1]` (zeros before column 0), `bwd` row `p` holds
/// `L[p+1][p] … L[p+kd][p]` (zeros past the last row), `dinv[p] = 1/D[p]`.
#[derive(Debug, Clone)]
struct Chain {
    fwd: Vec<f64>,
    bwd: Vec<f64>,
    dinv: Vec<f64>,
}

impl Chain {
    fn new(l: &BandedSym) -> Self {
        let (len, kd) = (l.n(), l.kd());
        let w = kd + 1;
        let d = l.raw();
        let mut fwd = vec![0.0; len * kd];
        let mut bwd = vec![0.0; len * kd];
        for p in 0..len {
            fwd[p * kd..(p + 1) * kd].copy_from_slice(&d[p * w..p * w + kd]);
            for t in 0..kd {
                let i = p + 1 + t;
                if i < len {
                    // A[i][p] lives at data[i·w + kd − (i − p)] (banded.rs storage).
                    bwd[p * kd + t] = d[i * w + kd - (1 + t)];
                }
            }
        }
        let dinv = (0..len).map(|p| d[p * w + kd]).collect();
        Self { fwd, bwd, dinv }
    }
}

/// `y[kd+p] ← y[kd+p] − Σₜ fwd[p][t]·y[p+t]` on lane 1 (chain `B`) of a packed buffer
/// padded with `kd` zeros either side; the newest value `y[kd+p−1]` is subtracted last so that
/// the dependency from one row to the next is one multiply and one subtract.
#[inline(always)]
fn forward_row<const K: usize, T: Lanes>(k: usize, fwd: &[f64], y: &mut [[T; 2]], p: usize) {
    if k == 0 {
        return;
    }
    let l = &fwd[p * k..p * k + k];
    let win = &y[p..p + k];
    let mut s = T::default();
    for t in 0..k - 1 {
        s += win[t][1] * l[t];
    }
    let v = (y[p + k][1] - s) - win[k - 1][1] * l[k - 1];
    y[p + k][1] = v;
}

/// [`forward_row`] for both chains at once: lane `c` of every value meets lane `c` of the
/// packed factor, in the same order as the one-chain row (so each lane is bit for bit its
/// chain's), and the compiler can issue the two chains' products as one vector operation.
#[inline(always)]
fn forward_pair<const K: usize, T: Lanes>(k: usize, fwd: &[[f64; 2]], y: &mut [[T; 2]], p: usize) {
    if k == 0 {
        return;
    }
    let l = &fwd[p * k..p * k + k];
    let win = &y[p..p + k];
    let mut s = [T::default(); 2];
    for t in 0..k - 1 {
        for c in 0..2 {
            s[c] += win[t][c] * l[t][c];
        }
    }
    y[p + k] = row_end(y[p + k], s, win[k - 1], l[k - 1]);
}

/// The end of a packed row, lane by lane: `(b − s) − x·l` with the newest value `x` last.
#[inline(always)]
fn row_end<T: Lanes>(b: [T; 2], s: [T; 2], x: [T; 2], l: [f64; 2]) -> [T; 2] {
    [(b[0] - s[0]) - x[0] * l[0], (b[1] - s[1]) - x[1] * l[1]]
}

/// [`forward_pair`] for the rows `0..rows` with the half-bandwidth `K > 0` known at compile
/// time, the last `K` results kept in registers: row `p + 1` then waits on row `p` for one
/// multiply and one subtract, not also for a store and a reload of the value just written
/// (store-to-load forwarding adds about five cycles to each row of the dependency chain).
/// The same arithmetic in the same order as the row-by-row loop; row `p`'s right-hand side
/// is `b(p)` (the buffer's row `p` is written, never read).
#[inline(always)]
fn forward_pairs<const K: usize, T: Lanes>(
    fwd: &[[f64; 2]],
    y: &mut [[T; 2]],
    rows: usize,
    b: impl Fn(usize) -> [T; 2],
) {
    // win[t] = y[p + t]: the K values before row p's.
    let mut win: [[T; 2]; K] = std::array::from_fn(|t| y[t]);
    for (p, l) in fwd.chunks_exact(K).take(rows).enumerate() {
        let mut s = [T::default(); 2];
        for t in 0..K - 1 {
            for c in 0..2 {
                s[c] += win[t][c] * l[t][c];
            }
        }
        let v = row_end(b(p), s, win[K - 1], l[K - 1]);
        y[p + K] = v;
        for t in 0..K - 1 {
            win[t] = win[t + 1];
        }
        win[K - 1] = v;
    }
}

/// [`backward_pair`] for the rows `rows − 1` down to `0` with `K > 0` known at compile time,
/// the `K` results after row `p` kept in registers (see [`forward_pairs`]); row `p` reads
/// `z(p)` (its value after the forward sweep and the diagonal) and its result goes to
/// `out(p, ·)`, not back into the buffer, whose rows from `rows` on seed the window.
#[inline(always)]
fn backward_pairs<const K: usize, T: Lanes>(
    bwd: &[[f64; 2]],
    y: &[[T; 2]],
    rows: usize,
    z: impl Fn(usize) -> [T; 2],
    mut out: impl FnMut(usize, [T; 2]),
) {
    // win[t] = y[p + K + 1 + t]: the K values after row p's, for p = rows − 1 first.
    let mut win: [[T; 2]; K] = std::array::from_fn(|t| y[rows + K + t]);
    for (p, u) in bwd.chunks_exact(K).take(rows).enumerate().rev() {
        let mut s = [T::default(); 2];
        for t in 1..K {
            for c in 0..2 {
                s[c] += win[t][c] * u[t][c];
            }
        }
        let v = row_end(z(p), s, win[0], u[0]);
        out(p, v);
        for t in (1..K).rev() {
            win[t] = win[t - 1];
        }
        win[0] = v;
    }
}

/// `x[p] ← z[p] − Σₜ bwd[p][t]·x[p+1+t]` on lane 1 (chain `B`) of a packed buffer (offset
/// `kd`); the newest value `x[p+1]` is subtracted last.
#[inline(always)]
fn backward_row<const K: usize, T: Lanes>(k: usize, bwd: &[f64], y: &mut [[T; 2]], p: usize) {
    if k == 0 {
        return;
    }
    let u = &bwd[p * k..p * k + k];
    let win = &y[p + k + 1..p + 2 * k + 1];
    let mut s = T::default();
    for t in 1..k {
        s += win[t][1] * u[t];
    }
    let v = (y[p + k][1] - s) - win[0][1] * u[0];
    y[p + k][1] = v;
}

/// [`backward_row`] for both chains at once (see [`forward_pair`]).
#[inline(always)]
fn backward_pair<const K: usize, T: Lanes>(k: usize, bwd: &[[f64; 2]], y: &mut [[T; 2]], p: usize) {
    if k == 0 {
        return;
    }
    let u = &bwd[p * k..p * k + k];
    let win = &y[p + k + 1..p + 2 * k + 1];
    let mut s = [T::default(); 2];
    for t in 1..k {
        for c in 0..2 {
            s[c] += win[t][c] * u[t][c];
        }
    }
    y[p + k] = row_end(y[p + k], s, win[0], u[0]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::banded::tests::random_spd;
    use nalgebra::DVector;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn two_chain_solve_matches_dense_lu() {
        for (case, &(n, kd)) in [(8usize, 1usize), (29, 6), (30, 6), (501, 6), (1200, 8)]
            .iter()
            .enumerate()
        {
            let (b, dense) = random_spd(n, kd, 500 + case as u64);
            let tc = TwoChain::new(&b).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(77 + case as u64);
            let rhs: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let expected = dense.lu().solve(&DVector::from_vec(rhs.clone())).unwrap();
            let mut x = rhs;
            tc.solve_in_place(&mut x);
            let tol = f64::EPSILON * 16.0 * n as f64 * expected.amax();
            for i in 0..n {
                assert!(
                    (x[i] - expected[i]).abs() <= tol,
                    "n={n} kd={kd} x[{i}]: got {} expected {} tol {tol:e}",
                    x[i],
                    expected[i]
                );
            }
        }
    }

    /// Four lanes solved together through a scratch buffer left dirty (NaN, then a larger
    /// solve's values) equal each lane solved alone, bit for bit: the packed sweeps write
    /// every row they later read.
    #[test]
    fn lanes_through_a_dirty_scratch_equal_single_solves() {
        use crate::linalg::lanes::{F64x4, Lanes};
        let mut scratch = vec![[F64x4::splat(f64::NAN); 2]; 700];
        for (case, n) in [501usize, 30, 29, 31].into_iter().enumerate() {
            let (b, _) = random_spd(n, 6, 900 + case as u64);
            let tc = TwoChain::new(&b).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(5 + case as u64);
            let rhs: Vec<[f64; 4]> = (0..n)
                .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
                .collect();
            let mut x: Vec<F64x4> = rhs.iter().map(|r| F64x4(*r)).collect();
            tc.solve_in_place_with(&mut x, &mut scratch);
            for lane in 0..4 {
                let mut one: Vec<f64> = rhs.iter().map(|r| r[lane]).collect();
                tc.solve_in_place(&mut one);
                for i in 0..n {
                    assert_eq!(
                        x[i].lane(lane).to_bits(),
                        one[i].to_bits(),
                        "n={n} lane {lane} row {i}"
                    );
                }
            }
        }
    }

    #[test]
    fn too_small_to_split_is_an_error() {
        let (b, _) = random_spd(7, 2, 1);
        assert!(matches!(
            TwoChain::new(&b),
            Err(LinalgError::TooSmallToSplit { .. })
        ));
    }
}
