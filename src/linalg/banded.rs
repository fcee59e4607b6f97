//! Symmetric banded matrices: storage, matrix–vector product and an in-place LDLᵀ
//! factorisation with forward/backward substitution.
//!
//! Storage: the lower band, row-major. Row `i` holds `A[i][i−kd] … A[i][i]` in
//! `data[i·(kd+1) .. (i+1)·(kd+1)]`, so entry `A[i][j]` (j ≤ i, i − j ≤ kd) lives at
//! `data[i·(kd+1) + kd − (i − j)]`; slots before column 0 in the first rows stay zero.
//!
//! Factorisation (Golub & Van Loan, *Matrix Computations*, 4th ed., Alg. 4.1.2 restricted to
//! the band; no pivoting, so the matrix must be symmetric positive definite):
//! `A = L·D·Lᵀ`, `L` unit lower triangular with the same band, `D` diagonal,
//!
//! ```text
//! L[i][j] = (A[i][j] − Σ_{k<j} L[i][k]·D[k]·L[j][k]) / D[j],   D[i] = A[i][i] − Σ_{k<i} L[i][k]²·D[k].
//! ```
//!
//! After `factor_in_place` the strictly lower band holds `L` and the diagonal slot holds
//! `1/D[i]` (stored inverted so that a solve multiplies instead of divides). A solve costs
//! `2·n·kd` multiply–adds plus `n` multiplies.

// Index loops mirror the matrix formulas in the docs; iterator rewrites would obscure them.
#![allow(clippy::needless_range_loop)]

use super::LinalgError;
use super::lanes::Lanes;

/// A symmetric matrix of order `n` with half-bandwidth `kd`, lower band stored row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct BandedSym {
    n: usize,
    kd: usize,
    data: Vec<f64>,
    factored: bool,
}

impl BandedSym {
    /// A zero matrix of order `n` and half-bandwidth `kd`.
    pub fn zeros(n: usize, kd: usize) -> Self {
        Self {
            n,
            kd,
            data: vec![0.0; n * (kd + 1)],
            factored: false,
        }
    }

    /// Order of the matrix.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Half-bandwidth.
    pub fn kd(&self) -> usize {
        self.kd
    }

    /// The raw lower-band storage (module docs; after factoring: `L` and `1/D`).
    pub fn raw(&self) -> &[f64] {
        &self.data
    }

    #[inline]
    fn idx(&self, i: usize, j: usize) -> usize {
        debug_assert!(j <= i && i - j <= self.kd && i < self.n);
        i * (self.kd + 1) + self.kd - (i - j)
    }

    /// Entry `A[i][j]` (either triangle; zero outside the band).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        if i - j > self.kd {
            0.0
        } else {
            self.data[self.idx(i, j)]
        }
    }

    /// Adds `v` to `A[i][j]` and (by symmetry) `A[j][i]`.
    ///
    /// # Panics
    /// If `|i − j| > kd` or an index is out of range (a numbering bug in the caller).
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        assert!(
            i < self.n && i - j <= self.kd,
            "entry ({i}, {j}) outside band kd = {} of order {}",
            self.kd,
            self.n
        );
        let k = self.idx(i, j);
        self.data[k] += v;
    }

    /// `self += s·other` (same order and bandwidth).
    ///
    /// # Panics
    /// If the shapes differ.
    pub fn add_scaled(&mut self, s: f64, other: &BandedSym) {
        assert_eq!((self.n, self.kd), (other.n, other.kd), "band shapes differ");
        for (a, b) in self.data.iter_mut().zip(&other.data) {
            *a += s * b;
        }
    }

    /// `y = A·x` (unfactored matrix).
    ///
    /// # Panics
    /// If the lengths differ from `n` or the matrix is factored.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        assert!(!self.factored, "mul_vec on a factored matrix");
        assert_eq!(x.len(), self.n);
        assert_eq!(y.len(), self.n);
        let w = self.kd + 1;
        y.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..self.n {
            let row = &self.data[i * w..(i + 1) * w];
            let j0 = i.saturating_sub(self.kd);
            let off = self.kd - (i - j0);
            let mut acc = row[self.kd] * x[i];
            let xi = x[i];
            for (t, j) in (j0..i).enumerate() {
                let a = row[off + t];
                acc += a * x[j];
                y[j] += a * xi;
            }
            y[i] += acc;
        }
    }

    /// Factors `A = L·D·Lᵀ` in place (see the module docs).
    ///
    /// # Errors
    /// [`LinalgError::NotPositiveDefinite`] when a pivot `D[i]` is not positive (relative to
    /// the diagonal entry it came from) or not finite.
    pub fn factor_in_place(&mut self) -> Result<(), LinalgError> {
        assert!(!self.factored, "matrix already factored");
        let n = self.n;
        let kd = self.kd;
        let w = kd + 1;
        // d[i] = D[i] (kept separately while factoring; stored inverted at the end).
        let mut d = vec![0.0; n];
        let mut ld = vec![0.0; kd]; // L[i][k]·D[k] for the current row
        for i in 0..n {
            let j0 = i.saturating_sub(kd);
            let off_i = kd - (i - j0);
            for j in j0..i {
                // L[i][j] = (A[i][j] − Σ_{k=max(j0, j−kd)}^{j−1} L[i][k]·D[k]·L[j][k]) / D[j]
                let k0 = j0.max(j.saturating_sub(kd));
                let mut s = self.data[i * w + off_i + (j - j0)];
                let off_j = kd - (j - k0);
                for k in k0..j {
                    s -= ld[k - j0] * self.data[j * w + off_j + (k - k0)];
                }
                ld[j - j0] = s; // L[i][j]·D[j]
                self.data[i * w + off_i + (j - j0)] = s / d[j];
            }
            let mut dii = self.data[i * w + kd];
            let a_ii = dii;
            for j in j0..i {
                dii -= ld[j - j0] * self.data[i * w + off_i + (j - j0)];
            }
            if !(dii.is_finite() && dii > a_ii.abs() * 1e-14 && dii > 0.0) {
                return Err(LinalgError::NotPositiveDefinite {
                    pivot: i,
                    value: dii,
                });
            }
            d[i] = dii;
            self.data[i * w + kd] = 1.0 / dii;
        }
        self.factored = true;
        Ok(())
    }

    /// Solves `A·x = b` in place (`b` becomes `x`) with the factors.
    ///
    /// # Panics
    /// If the matrix is not factored or `b.len() != n`.
    pub fn solve_in_place<T: Lanes>(&self, b: &mut [T]) {
        assert!(self.factored, "solve_in_place before factor_in_place");
        assert_eq!(b.len(), self.n);
        let n = self.n;
        let kd = self.kd;
        let w = kd + 1;
        // Forward: L·y = b.
        for i in 0..n {
            let j0 = i.saturating_sub(kd);
            let off = kd - (i - j0);
            let row = &self.data[i * w + off..i * w + kd];
            let mut s = b[i];
            for (l, y) in row.iter().zip(&b[j0..i]) {
                s -= *y * *l;
            }
            b[i] = s;
        }
        // Diagonal: z = D⁻¹·y.
        for i in 0..n {
            b[i] *= self.data[i * w + kd];
        }
        // Backward: Lᵀ·x = z, column-oriented over the stored rows.
        for i in (0..n).rev() {
            let xi = b[i];
            let j0 = i.saturating_sub(kd);
            let off = kd - (i - j0);
            let row = &self.data[i * w + off..i * w + kd];
            for (l, x) in row.iter().zip(&mut b[j0..i]) {
                *x -= xi * *l;
            }
        }
    }
}

impl BandedSym {
    /// `B⁻¹·e_j` for every `j` in `dofs`, returned column after column (`dofs.len()·n`).
    ///
    /// Four right-hand sides are solved together, interleaved row by row, so that the
    /// substitutions run four independent chains (SIMD-friendly) instead of one
    /// latency-bound chain; the forward sweep starts at the first non-zero row. For the
    /// track + bridge band (`kd = 6`) the sweeps keep their last `kd` rows in registers
    /// (`inverse_group`).
    ///
    /// # Panics
    /// If the matrix is not factored or a DOF is out of range.
    pub fn inverse_columns(&self, dofs: &[usize]) -> Vec<f64> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked above).
            return unsafe { self.inverse_columns_avx2(dofs) };
        }
        self.inverse_columns_impl(dofs)
    }

    /// [`Self::inverse_columns`] compiled for AVX2 (the same arithmetic: [`crate::linalg`],
    /// "Instruction sets"). Only called where the CPU has AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn inverse_columns_avx2(&self, dofs: &[usize]) -> Vec<f64> {
        self.inverse_columns_impl(dofs)
    }

    /// [`Self::inverse_columns`] for the instruction set of its caller.
    #[inline(always)]
    pub(crate) fn inverse_columns_impl(&self, dofs: &[usize]) -> Vec<f64> {
        assert!(self.factored, "inverse_columns before factor_in_place");
        const W: usize = 4;
        let n = self.n;
        let kd = self.kd;
        let w = kd + 1;
        let mut out = vec![0.0; dofs.len() * n];
        if kd == 6 && n > kd {
            let mut y = vec![[0.0f64; W]; n + kd];
            for (group, cols) in dofs.chunks(W).zip(out.chunks_mut(W * n)) {
                self.inverse_group::<6>(group, &mut y, cols);
            }
            return out;
        }
        let mut y = vec![[0.0f64; W]; n];
        for (g, group) in dofs.chunks(W).enumerate() {
            y.iter_mut().for_each(|r| *r = [0.0; W]);
            for (c, &d) in group.iter().enumerate() {
                assert!(d < n, "DOF {d} out of range {n}");
                y[d][c] = 1.0;
            }
            let start = group.iter().copied().min().unwrap_or(0);
            for i in start..n {
                let j0 = i.saturating_sub(kd);
                let off = kd - (i - j0);
                let row = &self.data[i * w + off..i * w + kd];
                let mut s = y[i];
                for (l, yj) in row.iter().zip(&y[j0..i]) {
                    for c in 0..W {
                        s[c] -= l * yj[c];
                    }
                }
                y[i] = s;
            }
            for i in 0..n {
                let dinv = self.data[i * w + kd];
                for c in 0..W {
                    y[i][c] *= dinv;
                }
            }
            for i in (0..n).rev() {
                let xi = y[i];
                let j0 = i.saturating_sub(kd);
                let off = kd - (i - j0);
                let row = &self.data[i * w + off..i * w + kd];
                for (l, yj) in row.iter().zip(y[j0..i].iter_mut()) {
                    for c in 0..W {
                        yj[c] -= l * xi[c];
                    }
                }
            }
            for c in 0..group.len() {
                let col = &mut out[(g * W + c) * n..(g * W + c + 1) * n];
                for (o, r) in col.iter_mut().zip(&y) {
                    *o = r[c];
                }
            }
        }
        out
    }
}

impl BandedSym {
    /// Up to four columns `B⁻¹e_d` (`d` in `group`) into `out` (column after column), with
    /// `K = kd` known at compile time and `y` a scratch of `n + K` rows. The same arithmetic
    /// in the same order as the general loop of [`Self::inverse_columns`], so the same bits:
    ///
    /// - rows are full width `K` over `y` padded with `K` zero rows in front (row `i` at
    ///   `y[i + K]`); the stored slots before column 0 are zeros, so the extra terms subtract
    ///   `0·0 = +0`, which leaves every sum unchanged;
    /// - the forward sweep `s = y_i − Σₜ L[i][i−K+t]·y_{i−K+t}` keeps the last `K` results in
    ///   registers (no store-to-load wait on the newest), and writes row `i − K`, which no later
    ///   row reads any more, already scaled by `1/D` (the diagonal step, fused);
    /// - the backward sweep `y_j −= L[i][j]·x_i` (rows `i` from the last down) keeps the `K`
    ///   rows still being updated in registers and writes each `x_i` straight into its
    ///   column, which saves the copy out.
    #[inline(always)]
    fn inverse_group<const K: usize>(&self, group: &[usize], y: &mut [[f64; 4]], out: &mut [f64]) {
        let (n, w) = (self.n, K + 1);
        debug_assert!(self.kd == K && n > K && y.len() == n + K);
        y.iter_mut().for_each(|r| *r = [0.0; 4]);
        for (c, &d) in group.iter().enumerate() {
            assert!(d < n, "DOF {d} out of range {n}");
            y[d + K][c] = 1.0;
        }
        let start = group.iter().copied().min().unwrap_or(0);
        let dinv = |i: usize| self.data[i * w + K];
        // Forward, L·z' = e, then z = D⁻¹·z'. Rows before `start` are zero.
        let mut win = [[0.0f64; 4]; K];
        for i in start..n {
            let row = &self.data[i * w..i * w + K];
            let mut s = y[i + K];
            for t in 0..K {
                for c in 0..4 {
                    s[c] -= row[t] * win[t][c];
                }
            }
            if i >= K {
                let d = dinv(i - K);
                y[i] = scale4(win[0], d);
            }
            for t in 0..K - 1 {
                win[t] = win[t + 1];
            }
            win[K - 1] = s;
        }
        for (t, v) in win.iter().enumerate() {
            // The window holds rows n − K + t (rows below `start` are zero).
            if let Some(r) = (n + t).checked_sub(K) {
                let d = dinv(r);
                y[r + K] = scale4(*v, d);
            }
        }
        // Backward, Lᵀ·x = z: `cur` is row i (final), win[t] row i − K + t.
        let mut cur = y[n - 1 + K];
        let mut win: [[f64; 4]; K] = std::array::from_fn(|t| y[n - 1 + t]);
        for i in (0..n).rev() {
            let xi = cur;
            for (c, col) in out.chunks_exact_mut(n).take(group.len()).enumerate() {
                col[i] = xi[c];
            }
            let row = &self.data[i * w..i * w + K];
            for t in 0..K {
                for c in 0..4 {
                    win[t][c] -= row[t] * xi[c];
                }
            }
            cur = win[K - 1];
            for t in (1..K).rev() {
                win[t] = win[t - 1];
            }
            // Row i − K − 1 enters (padded index i − 1; nothing is left once i = 0).
            win[0] = if i > 0 { y[i - 1] } else { [0.0; 4] };
        }
    }
}

/// `v·d` lane by lane.
#[inline(always)]
fn scale4(v: [f64; 4], d: f64) -> [f64; 4] {
    [v[0] * d, v[1] * d, v[2] * d, v[3] * d]
}

/// Two symmetric banded matrices of the same shape (a mass and a damping matrix), stored as
/// compressed rows of the union of their non-zeros (both triangles; one index and one
/// `[M, C]` pair per entry), for the fused product
/// `y = M·x_m + C·x_c` of a Newmark right-hand side.
///
/// Measured (perf, paper pass): the track + bridge band (kd = 6) is about half empty, and a
/// row-compressed product beats both the symmetric band product (whose
/// scatter serialises) and diagonal (DIA) storage (13 sweeps through memory). Each `y[i]` sums
/// its terms in a fixed order, so the result is deterministic.
///
/// The inputs are *padded*: `kd` zeros, the `n` values, `kd` zeros ([`Self::padded_len`]);
/// stored column indices point into the padded vector. The two inputs come interleaved,
/// entry `j` being `[x_m[j], x_c[j]]`, so that an entry's two products read one pair of
/// values and one pair of coefficients (fewer loads than four separate streams; measured:
/// the product was a third of the banded time step).
///
/// **Row pairs (one pass).** A row's sum is one dependent chain of additions, one per entry
/// (the product was latency-bound: perf put its time on the instruction after each add).
/// For a single right-hand side the rows are therefore also stored in pairs, rows `2b` and
/// `2b + 1` entry by entry side by side, so that one loop runs two independent chains. The
/// shorter row of a pair is filled up with entries `0` at column `0`, a padding slot whose
/// value is always zero: each adds `+0` to a sum that started at `+0`, which leaves it
/// unchanged bit for bit, so both layouts give the same result. Lanes ([`Lanes`] wider than
/// one) already run independent chains and keep the plain compressed rows.
#[derive(Debug, Clone)]
pub struct BandPair {
    n: usize,
    kd: usize,
    row_start: Vec<u32>,
    /// Column indices (into a padded vector) of the union of both non-zero patterns.
    col: Vec<u32>,
    /// `[M, C]` entries at `col` (one of them may be zero).
    val: Vec<[f64; 2]>,
    /// Start of row pair `b` (rows `2b`, `2b + 1`) in `pair_col` and `pair_val`.
    pair_start: Vec<u32>,
    /// Per entry of a row pair, the column of each of its two rows.
    pair_col: Vec<[u32; 2]>,
    /// Per entry of a row pair, the `[M, C]` entry of each of its two rows.
    pair_val: Vec<[[f64; 2]; 2]>,
}

impl BandPair {
    /// Copies the non-zeros of `m` and `c` (same order and half-bandwidth).
    ///
    /// # Panics
    /// If the shapes differ or a matrix is factored.
    pub fn new(m: &BandedSym, c: &BandedSym) -> Self {
        assert_eq!((m.n, m.kd), (c.n, c.kd), "band shapes differ");
        assert!(
            !m.factored && !c.factored,
            "BandPair from a factored matrix"
        );
        let (n, kd) = (m.n, m.kd);
        let mut row_start = Vec::with_capacity(n + 1);
        let (mut col, mut val) = (Vec::new(), Vec::new());
        for i in 0..n {
            row_start.push(col.len() as u32);
            for j in i.saturating_sub(kd)..(i + kd + 1).min(n) {
                let (vm, vc) = (m.get(i, j), c.get(i, j));
                if vm != 0.0 || vc != 0.0 {
                    col.push((j + kd) as u32);
                    val.push([vm, vc]);
                }
            }
        }
        row_start.push(col.len() as u32);
        let mut pair = Self {
            n,
            kd,
            row_start,
            col,
            val,
            pair_start: Vec::with_capacity(n / 2 + 1),
            pair_col: Vec::new(),
            pair_val: Vec::new(),
        };
        pair.pair_rows();
        pair
    }

    /// The row pairs of the type docs from the compressed rows.
    fn pair_rows(&mut self) {
        let row = |i: usize| self.row_start[i] as usize..self.row_start[i + 1] as usize;
        for b in 0..self.n / 2 {
            self.pair_start.push(self.pair_col.len() as u32);
            let (r0, r1) = (row(2 * b), row(2 * b + 1));
            for k in 0..r0.len().max(r1.len()) {
                // Past its end a row reads the zero padding slot 0 with zero coefficients.
                let entry = |r: &std::ops::Range<usize>| {
                    r.clone()
                        .nth(k)
                        .map_or((0, [0.0; 2]), |e| (self.col[e], self.val[e]))
                };
                let ((c0, v0), (c1, v1)) = (entry(&r0), entry(&r1));
                self.pair_col.push([c0, c1]);
                self.pair_val.push([v0, v1]);
            }
        }
        self.pair_start.push(self.pair_col.len() as u32);
    }

    /// Length of a padded input vector: `n + 2·kd`.
    pub fn padded_len(&self) -> usize {
        self.n + 2 * self.kd
    }

    /// Offset of entry 0 inside a padded vector: `kd`.
    pub fn pad(&self) -> usize {
        self.kd
    }

    /// `y = M·x_m + C·x_c` with padded, interleaved `x[j] = [x_m[j], x_c[j]]` (docs of
    /// [`BandPair`]). Each `y[i]` adds `x_m[j]·M[i][j] + x_c[j]·C[i][j]` over the row's
    /// entries in increasing `j`: in row pairs for one lane, in compressed rows for more.
    ///
    /// # Panics
    /// If the lengths are wrong.
    #[inline(always)]
    pub fn mul_add<T: Lanes>(&self, x: &[[T; 2]], y: &mut [T]) {
        assert_eq!(x.len(), self.padded_len());
        assert_eq!(y.len(), self.n);
        if T::WIDTH > 1 {
            self.mul_add_rows(x, y, 0);
            return;
        }
        let rows = y.chunks_exact_mut(2).zip(self.pair_start.windows(2));
        for (yb, r) in rows {
            let (a, b) = (r[0] as usize, r[1] as usize);
            let (mut s0, mut s1) = (T::default(), T::default());
            for (j, v) in self.pair_col[a..b].iter().zip(&self.pair_val[a..b]) {
                // SAFETY: stored columns are `j + kd` with `j < n`, or the padding slot 0,
                // all below `n + 2·kd = padded_len()`, and `x.len() == padded_len()` (above).
                let (x0, x1) = unsafe {
                    (
                        x.get_unchecked(j[0] as usize),
                        x.get_unchecked(j[1] as usize),
                    )
                };
                s0 += x0[0] * v[0][0] + x0[1] * v[0][1];
                s1 += x1[0] * v[1][0] + x1[1] * v[1][1];
            }
            yb[0] = s0;
            yb[1] = s1;
        }
        if self.n % 2 == 1 {
            self.mul_add_rows(x, y, self.n - 1);
        }
    }

    /// The compressed rows from `first` on (`x`, `y` checked by [`Self::mul_add`]).
    #[inline(always)]
    fn mul_add_rows<T: Lanes>(&self, x: &[[T; 2]], y: &mut [T], first: usize) {
        let rows = self.row_start[first..].windows(2);
        for (yi, r) in y[first..].iter_mut().zip(rows) {
            let (a, b) = (r[0] as usize, r[1] as usize);
            let mut s = T::default();
            for (&j, v) in self.col[a..b].iter().zip(&self.val[a..b]) {
                // SAFETY: `new` stores column indices `j + kd` with `j < n`, all below
                // `n + 2·kd = padded_len()`, and `mul_add` asserts `x.len() == padded_len()`.
                let xj = unsafe { x.get_unchecked(j as usize) };
                s += xj[0] * v[0] + xj[1] * v[1];
            }
            *yi = s;
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A seeded random symmetric banded matrix made SPD by diagonal dominance.
    pub(crate) fn random_spd(n: usize, kd: usize, seed: u64) -> (BandedSym, DMatrix<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut b = BandedSym::zeros(n, kd);
        let mut dense = DMatrix::zeros(n, n);
        for i in 0..n {
            for j in i.saturating_sub(kd)..i {
                let v: f64 = rng.random_range(-1.0..1.0);
                b.add(i, j, v);
                dense[(i, j)] = v;
                dense[(j, i)] = v;
            }
        }
        for i in 0..n {
            let row_sum: f64 = (0..n).map(|j| dense[(i, j)].abs()).sum();
            let v = row_sum + rng.random_range(0.1..2.0);
            b.add(i, i, v);
            dense[(i, i)] = v;
        }
        (b, dense)
    }

    #[test]
    fn banded_ldlt_matches_dense_lu() {
        for (case, &(n, kd)) in [
            (1usize, 0usize),
            (5, 1),
            (40, 3),
            (200, 9),
            (700, 12),
            (13, 20),
        ]
        .iter()
        .enumerate()
        {
            let kd = kd.min(n.saturating_sub(1));
            let (mut b, dense) = random_spd(n, kd, 100 + case as u64);
            let mut rng = ChaCha8Rng::seed_from_u64(7 + case as u64);
            let rhs: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            // Matrix–vector product against dense.
            let mut y = vec![0.0; n];
            b.mul_vec(&rhs, &mut y);
            let yd = &dense * DVector::from_vec(rhs.clone());
            let scale = dense.iter().map(|v| v.abs()).fold(0.0, f64::max);
            for i in 0..n {
                let tol = f64::EPSILON * 8.0 * (kd as f64 + 1.0) * scale;
                assert!(
                    (y[i] - yd[i]).abs() <= tol,
                    "n={n} kd={kd} mul_vec[{i}]: got {} expected {} tol {tol:e}",
                    y[i],
                    yd[i]
                );
            }
            let expected = dense
                .clone()
                .lu()
                .solve(&DVector::from_vec(rhs.clone()))
                .unwrap();
            b.factor_in_place().unwrap();
            let mut x = rhs.clone();
            b.solve_in_place(&mut x);
            let xnorm = expected.amax();
            for i in 0..n {
                let tol = f64::EPSILON * 16.0 * n as f64 * xnorm;
                assert!(
                    (x[i] - expected[i]).abs() <= tol,
                    "n={n} kd={kd} x[{i}]: got {} expected {} diff {:e} tol {tol:e}",
                    x[i],
                    expected[i],
                    (x[i] - expected[i]).abs()
                );
            }
        }
    }

    #[test]
    fn inverse_columns_and_band_pair_match_dense() {
        for (case, &(n, kd)) in [(9usize, 2usize), (131, 6), (400, 8)].iter().enumerate() {
            let (m, dm) = random_spd(n, kd, 300 + case as u64);
            let (c, dc) = random_spd(n, kd, 400 + case as u64);
            let pair = BandPair::new(&m, &c);
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let xm: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let xc: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut x = vec![[0.0; 2]; pair.padded_len()];
            for (i, p) in x[pair.pad()..pair.pad() + n].iter_mut().enumerate() {
                *p = [xm[i], xc[i]];
            }
            let mut y = vec![0.0; n];
            pair.mul_add(&x, &mut y);
            // The row pairs and the compressed rows agree bit for bit.
            let mut rows = vec![0.0; n];
            pair.mul_add_rows(&x, &mut rows, 0);
            assert_eq!(
                y.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                rows.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                "n={n}: row pairs vs compressed rows"
            );
            let yd = &dm * DVector::from_vec(xm) + &dc * DVector::from_vec(xc);
            for i in 0..n {
                let tol = 1e-12 * (1.0 + yd[i].abs()) * (kd as f64 + 1.0);
                assert!(
                    (y[i] - yd[i]).abs() <= tol,
                    "n={n} y[{i}] {} vs {}",
                    y[i],
                    yd[i]
                );
            }
            let inv = dm.clone().try_inverse().expect("SPD inverts");
            let mut f = m.clone();
            f.factor_in_place().unwrap();
            let dofs: Vec<usize> = (0..n).rev().step_by(3).collect();
            let cols = f.inverse_columns(&dofs);
            let amax = inv.amax();
            for (k, &d) in dofs.iter().enumerate() {
                for i in 0..n {
                    let tol = f64::EPSILON * 16.0 * n as f64 * amax;
                    let got = cols[k * n + i];
                    assert!(
                        (got - inv[(i, d)]).abs() <= tol,
                        "n={n} column {d} row {i}: got {got} expected {} tol {tol:e}",
                        inv[(i, d)]
                    );
                }
            }
        }
    }

    #[test]
    fn indefinite_matrix_is_rejected_with_its_pivot() {
        let mut b = BandedSym::zeros(3, 1);
        b.add(0, 0, 1.0);
        b.add(1, 0, 2.0);
        b.add(1, 1, 1.0); // D[1] = 1 − 4 = −3
        b.add(2, 2, 1.0);
        match b.factor_in_place() {
            Err(LinalgError::NotPositiveDefinite { pivot, value }) => {
                assert_eq!(pivot, 1);
                assert!((value + 3.0).abs() < 1e-12, "value {value}");
            }
            other => panic!("expected NotPositiveDefinite, got {other:?}"),
        }
    }
}
