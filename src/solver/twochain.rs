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

// Index loops mirror the matrix formulas in the docs.
#![allow(clippy::needless_range_loop)]

use super::SolverError;
use super::banded::BandedSym;

/// A factored SPD banded matrix, solvable with two interleaved chains (module docs).
#[derive(Debug, Clone)]
pub struct TwoChain {
    n: usize,
    kd: usize,
    /// Number of DOFs of `A` (original indices `0..m`).
    m: usize,
    /// Number of DOFs of `B` (original indices `m + kd..n`, numbered from `n − 1` down).
    nb: usize,
    la: BandedSym,
    lb: BandedSym,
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
    /// [`SolverError::NotPositiveDefinite`] (pivot indices are those of the split ordering),
    /// or [`SolverError::InvalidModel`] if `n < 4·(kd + 1)`, too small to split.
    pub fn new(k: &BandedSym) -> Result<Self, SolverError> {
        let (n, kd) = (k.n(), k.kd());
        if n < 4 * (kd + 1) {
            return Err(SolverError::InvalidModel(format!(
                "two-chain split needs n >= 4(kd+1), got n = {n}, kd = {kd}"
            )));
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
                return Err(SolverError::NotPositiveDefinite {
                    pivot: m + nb + i,
                    value: v,
                });
            }
            d[i] = v;
            ls[i * kd + i] = 1.0 / v;
        }
        Ok(Self {
            n,
            kd,
            m,
            nb,
            la,
            lb,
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
    pub fn solve_in_place(&self, b: &mut [f64]) {
        let mut scratch = Vec::new();
        self.solve_in_place_with(b, &mut scratch);
    }

    /// [`Self::solve_in_place`] with a caller-kept scratch buffer (no allocation once warm):
    /// `B` is copied into it in its reversed numbering so both chains run on contiguous rows.
    ///
    /// # Panics
    /// If `b.len() != n`.
    pub fn solve_in_place_with(&self, b: &mut [f64], scratch: &mut Vec<f64>) {
        assert_eq!(b.len(), self.n);
        let (kd, m, nb) = (self.kd, self.m, self.nb);
        let w = kd + 1;
        let da = self.la.raw();
        let db = self.lb.raw();
        let (head, rest) = b.split_at_mut(m);
        let (sep, tail) = rest.split_at_mut(kd);
        scratch.clear();
        scratch.extend(tail.iter().rev());
        let yb = &mut scratch[..];
        let top = m.max(nb);
        // Forward sweeps, interleaved.
        for p in 0..top {
            let j0 = p.saturating_sub(kd);
            let off = kd - (p - j0);
            if p < m {
                let row = &da[p * w + off..p * w + kd];
                let mut s = head[p];
                for (l, y) in row.iter().zip(&head[j0..p]) {
                    s -= l * y;
                }
                head[p] = s;
            }
            if p < nb {
                let row = &db[p * w + off..p * w + kd];
                let mut s = yb[p];
                for (l, y) in row.iter().zip(&yb[j0..p]) {
                    s -= l * y;
                }
                yb[p] = s;
            }
        }
        // Separator: y_S = L_S⁻¹·(b_S − L_SA·y_A − L_SB·y_B).
        for s in 0..kd {
            let mut v = sep[s];
            for t in 0..kd {
                v -= self.lsa[s * kd + t] * head[m - kd + t];
                v -= self.lsb[s * kd + t] * yb[nb - kd + t];
            }
            for q in 0..s {
                v -= self.ls[s * kd + q] * sep[q];
            }
            sep[s] = v;
        }
        // Diagonal.
        for p in 0..m {
            head[p] *= da[p * w + kd];
        }
        for p in 0..nb {
            yb[p] *= db[p * w + kd];
        }
        for s in 0..kd {
            sep[s] *= self.ls[s * kd + s];
        }
        // Backward: separator, then its coupling into the two trailing blocks.
        for s in (0..kd).rev() {
            let xs = sep[s];
            for q in 0..s {
                sep[q] -= self.ls[s * kd + q] * xs;
            }
        }
        for s in 0..kd {
            let xs = sep[s];
            for t in 0..kd {
                head[m - kd + t] -= self.lsa[s * kd + t] * xs;
                yb[nb - kd + t] -= self.lsb[s * kd + t] * xs;
            }
        }
        // Backward sweeps, interleaved.
        for p in (0..top).rev() {
            let j0 = p.saturating_sub(kd);
            let off = kd - (p - j0);
            if p < m {
                let xi = head[p];
                let row = &da[p * w + off..p * w + kd];
                for (l, x) in row.iter().zip(&mut head[j0..p]) {
                    *x -= l * xi;
                }
            }
            if p < nb {
                let xi = yb[p];
                let row = &db[p * w + off..p * w + kd];
                for (l, x) in row.iter().zip(&mut yb[j0..p]) {
                    *x -= l * xi;
                }
            }
        }
        for (t, y) in tail.iter_mut().zip(yb.iter().rev()) {
            *t = *y;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::banded::tests::random_spd;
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

    #[test]
    fn too_small_to_split_is_an_error() {
        let (b, _) = random_spd(7, 2, 1);
        assert!(matches!(
            TwoChain::new(&b),
            Err(SolverError::InvalidModel(_))
        ));
    }
}
