//! **The fused combination reduction**: the whole Monte Carlo reduction of a study in one
//! call of the backend ([`super::CwtBackend::combination_peaks`]), so that noise maps never
//! leave the backend (device memory on the GPU, cache-sized tiles on the CPU).
//!
//! A batch holds B realisations, each with M unit-noise signals x_{b,0..M} (M = 2 for common
//! random numbers: the baseline's and the tested pass's noise). A [`Combinations`] table,
//! built once per speed/location group and kept resident by the backend, holds reference
//! maps R_0..R_C (S × W over the window: the clean difference maps) and K rows, each a
//! reference (or none) and M weights. For every realisation b and row k:
//!
//! ```text
//! V_{b,k}(s, t) = ((R_{ref(k)}(s, t) + w_{k,0}·W(x_{b,0})(s, t)) + w_{k,1}·W(x_{b,1})(s, t)) + …
//! peak_{b,k}    = max over (s, t) in scales × window of |V_{b,k}(s, t)|, with its argmax
//! ```
//!
//! summed in exactly that order in f64 (no fused multiply–add; a missing reference is 0), the
//! arithmetic of [`crate::detect::indicator::peak_of_combination`], so a study's rows do not
//! change when it switches to this call. Ties go to the first element in (scale, sample)
//! row-major order on every backend. For CRN a row is a (damage case, noise level ε):
//! reference R_d, weights (ε·r_h, −ε·r_d).
//!
//! [`transform_then_reduce`] is the plain definition (every map transformed, then every
//! element visited): the oracle the fast paths are tested against, and the default of the
//! seam. The CPU backend's fast path ([`reduce_maps`]) visits the maps block by block and
//! skips every block whose upper bound
//!
//! ```text
//! max_block |V| ≤ (max_block |R| + Σ_m |w_m|·max_block |W_m|)·(1 + 1e-12)
//! ```
//!
//! (the factor covers the rounding of the M + 1 additions and products, |error| ≤ (M + 2)·u)
//! is below a value V already attains (the running maximum, or the value at the reference's
//! and the maps' own peaks, evaluated first): such a block can hold neither the maximum nor
//! a tie of it, so the result is the plain definition's bit for bit.

use std::ops::Range;
use std::sync::Arc;

use super::{CwtBackend, CwtError, CwtPlan, Peak};

/// Elements per block of the bounded scan: 128 f64 = 1 KiB per map, so a block of every
/// map and reference stays in L1 while each row of the table is reduced against it, and
/// short enough that the bound of a block is tight.
pub const BLOCK: usize = 128;

/// Relative slack of a block's bound: above the rounding of M + 1 operations in f64
/// ((M + 2)·2⁻⁵³ ≈ 1e-15 for small M), far below any difference that matters.
const BOUND_SLACK: f64 = 1.0 + 1e-12;

/// The reference maps and weight rows of a fused combination reduction (module docs).
///
/// Built once per group (a speed's damage cases) and reused for every batch; backends keep
/// the references resident and recognise them by the identity of the shared
/// [`Self::references`] allocation.
#[derive(Debug, Clone)]
pub struct Combinations {
    signals: usize,
    map_len: usize,
    references: Arc<[f64]>,
    reference_of: Vec<Option<usize>>,
    weights: Vec<f64>,
    /// Per reference, max |R| over each block of [`BLOCK`] elements.
    block_max: Vec<f64>,
    /// Per reference, the flat index of its first maximum of |R|.
    peak_at: Vec<usize>,
}

impl Combinations {
    /// `signals` unit-noise signals per realisation, maps of `map_len` = S × W elements,
    /// `references` stacked (count × `map_len`), and one row per combination: the index of
    /// its reference (`None`: zeros) and its `signals` weights.
    ///
    /// # Errors
    /// No signal or no row, `references` not a multiple of `map_len`, a reference index out
    /// of range, a row without exactly `signals` weights, a non-finite weight or reference.
    pub fn try_new(
        signals: usize,
        map_len: usize,
        references: Arc<[f64]>,
        rows: &[(Option<usize>, Vec<f64>)],
    ) -> Result<Self, CwtError> {
        let mismatch = |what, expected, got| CwtError::LengthMismatch {
            what,
            expected,
            got,
        };
        if signals == 0 {
            return Err(mismatch("signals per realisation (at least one)", 1, 0));
        }
        if rows.is_empty() {
            return Err(mismatch("combination rows (at least one)", 1, 0));
        }
        if map_len == 0 || !references.len().is_multiple_of(map_len) {
            return Err(mismatch(
                "reference stack (a multiple of scales × window)",
                map_len * (references.len() / map_len.max(1) + 1),
                references.len(),
            ));
        }
        let count = references.len() / map_len;
        if let Some(i) = references.iter().position(|v| !v.is_finite()) {
            return Err(CwtError::NonFinite {
                signal: i / map_len,
                sample: i % map_len,
                value: references[i],
            });
        }
        let mut reference_of = Vec::with_capacity(rows.len());
        let mut weights = Vec::with_capacity(rows.len() * signals);
        for (k, (r, w)) in rows.iter().enumerate() {
            if let Some(r) = *r
                && r >= count
            {
                return Err(mismatch(
                    "a row's reference index (below the count)",
                    count,
                    r,
                ));
            }
            if w.len() != signals {
                return Err(mismatch(
                    "a row's weights (one per signal)",
                    signals,
                    w.len(),
                ));
            }
            if let Some(m) = w.iter().position(|v| !v.is_finite()) {
                return Err(CwtError::NonFinite {
                    signal: k,
                    sample: m,
                    value: w[m],
                });
            }
            reference_of.push(*r);
            weights.extend_from_slice(w);
        }
        let blocks = map_len.div_ceil(BLOCK);
        let mut block_max = Vec::with_capacity(count * blocks);
        let mut peak_at = Vec::with_capacity(count);
        for r in references.chunks_exact(map_len) {
            let (mut best, mut at) = (f64::NEG_INFINITY, 0);
            for (j, b) in r.chunks(BLOCK).enumerate() {
                let m = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                block_max.push(m);
                if m > best {
                    best = m;
                    at = j * BLOCK + b.iter().position(|v| v.abs() == m).unwrap_or(0);
                }
            }
            peak_at.push(at);
        }
        Ok(Self {
            signals,
            map_len,
            references,
            reference_of,
            weights,
            block_max,
            peak_at,
        })
    }

    /// M, the unit-noise signals per realisation.
    pub fn signals(&self) -> usize {
        self.signals
    }
    /// S × W, the elements of one map.
    pub fn map_len(&self) -> usize {
        self.map_len
    }
    /// K, the combinations (rows); the output holds K peaks per realisation.
    pub fn rows(&self) -> usize {
        self.reference_of.len()
    }
    /// The stacked reference maps (count × S × W), shared: a backend keeps a clone to
    /// recognise the same stack in the next call ([`Arc::ptr_eq`]).
    pub fn references(&self) -> &Arc<[f64]> {
        &self.references
    }
    /// The reference of row `k` (`None`: zeros).
    pub fn reference_of(&self, k: usize) -> Option<usize> {
        self.reference_of[k]
    }
    /// The M weights of row `k`.
    pub fn weights(&self, k: usize) -> &[f64] {
        &self.weights[k * self.signals..(k + 1) * self.signals]
    }
    /// Reference `r`, S × W.
    pub fn reference(&self, r: usize) -> &[f64] {
        &self.references[r * self.map_len..(r + 1) * self.map_len]
    }
}

/// The plain definition (module docs): transforms every signal of the batch with
/// `backend.transform` (f64 maps over `window`), then visits every element of every
/// combination in (scale, sample) order. `signals` is B × M × N; `out` B × K, realisation
/// major. The oracle of every fast path, and the default of
/// [`CwtBackend::combination_peaks_unchecked`].
///
/// # Errors
/// As [`CwtBackend::transform`].
pub fn transform_then_reduce<B: CwtBackend + ?Sized>(
    backend: &B,
    plan: &CwtPlan,
    signals: &[f64],
    window: Range<usize>,
    table: &Combinations,
    out: &mut [Peak],
) -> Result<(), CwtError> {
    let (m, l, k_count) = (table.signals(), table.map_len(), table.rows());
    let realisations = out.len() / k_count;
    let mut maps = vec![0.0; m * l];
    let n = plan.len();
    for b in 0..realisations {
        backend.transform(
            plan,
            &signals[b * m * n..(b + 1) * m * n],
            window.clone(),
            &mut maps,
        )?;
        for k in 0..k_count {
            let reference = table.reference_of(k).map(|r| table.reference(r));
            let weights = table.weights(k);
            let mut best = Peak {
                value: f64::NEG_INFINITY,
                scale_index: 0,
                sample: window.start,
            };
            for i in 0..l {
                let mut v = reference.map_or(0.0, |r| r[i]);
                for (j, &w) in weights.iter().enumerate() {
                    v += w * maps[j * l + i];
                }
                if v.abs() > best.value {
                    best = Peak {
                        value: v.abs(),
                        scale_index: i / window.len(),
                        sample: window.start + i % window.len(),
                    };
                }
            }
            out[b * k_count + k] = best;
        }
    }
    Ok(())
}

/// Working memory of [`reduce_maps`], reused across realisations.
#[derive(Debug, Default)]
pub struct ReduceScratch {
    /// Per map, max |W_m| over each block.
    map_block_max: Vec<f64>,
    /// Per row and block, max |V| over the block (−∞ where the block was skipped).
    block_best: Vec<f64>,
    /// Per row, the running maximum of |V|.
    top: Vec<f64>,
    /// Per row, a value V attains (the lower bound that lets blocks be skipped).
    floor: Vec<f64>,
    /// Blocks skipped so far (all rows and calls): how a test sees the bound at work.
    skipped: usize,
}

impl ReduceScratch {
    /// Blocks of rows that [`reduce_maps`] skipped so far with this scratch.
    pub fn skipped(&self) -> usize {
        self.skipped
    }
}

/// The CPU's fused reduction of one realisation: `maps` are its M transforms (M × S × W,
/// f64), `out` its K peaks; the bounded block scan of the module docs, then the argmax
/// located in the first block that holds the maximum. Equal to [`transform_then_reduce`]
/// bit for bit. Runs the AVX-512 or AVX2 build of the same loops when the CPU has them
/// (the arithmetic is the same: no fused multiply–add is formed).
///
/// # Panics
/// If `maps` is not M × S × W or `out` not K long (programmer error).
pub fn reduce_maps(
    table: &Combinations,
    maps: &[f64],
    width: usize,
    window_start: usize,
    scratch: &mut ReduceScratch,
    out: &mut [Peak],
) {
    assert_eq!(
        maps.len(),
        table.signals * table.map_len,
        "reduce_maps: maps vs M × S × W"
    );
    assert_eq!(out.len(), table.rows(), "reduce_maps: output vs rows");
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F (checked just above).
            unsafe { reduce_avx512(table, maps, width, window_start, scratch, out) };
            return;
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { reduce_avx2(table, maps, width, window_start, scratch, out) };
            return;
        }
    }
    reduce_impl(table, maps, width, window_start, scratch, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn reduce_avx512(
    table: &Combinations,
    maps: &[f64],
    width: usize,
    window_start: usize,
    scratch: &mut ReduceScratch,
    out: &mut [Peak],
) {
    reduce_impl(table, maps, width, window_start, scratch, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn reduce_avx2(
    table: &Combinations,
    maps: &[f64],
    width: usize,
    window_start: usize,
    scratch: &mut ReduceScratch,
    out: &mut [Peak],
) {
    reduce_impl(table, maps, width, window_start, scratch, out);
}

/// |((r + w₀·W₀) + w₁·W₁) + …| at element `i` of a block (`r` the block's reference).
#[inline(always)]
fn value(r: &[f64], weights: &[f64], maps: &[f64], l: usize, start: usize, i: usize) -> f64 {
    let mut v = r[i];
    for (m, &w) in weights.iter().enumerate() {
        v += w * maps[m * l + start + i];
    }
    v.abs()
}

#[inline(always)]
fn reduce_impl(
    table: &Combinations,
    maps: &[f64],
    width: usize,
    window_start: usize,
    scratch: &mut ReduceScratch,
    out: &mut [Peak],
) {
    let (m_count, l, k_count) = (table.signals, table.map_len, table.rows());
    let blocks = l.div_ceil(BLOCK);
    let ReduceScratch {
        map_block_max,
        block_best,
        top,
        floor,
        skipped,
    } = scratch;
    // Block maxima of the maps and each map's own peak: candidates for the floor.
    map_block_max.clear();
    let mut candidates = Vec::with_capacity(m_count + 1);
    for map in maps.chunks_exact(l) {
        let (mut best, mut at) = (f64::NEG_INFINITY, 0);
        for (j, b) in map.chunks(BLOCK).enumerate() {
            let v = max_abs(b);
            map_block_max.push(v);
            if v > best {
                best = v;
                at = j * BLOCK + b.iter().position(|x| x.abs() == v).unwrap_or(0);
            }
        }
        candidates.push(at);
    }
    let zeros = [0.0f64; BLOCK];
    floor.clear();
    for k in 0..k_count {
        let reference = table.reference_of[k].map(|r| table.reference(r));
        let weights = table.weights(k);
        let at = |i: usize| match reference {
            Some(r) => value(r, weights, maps, l, 0, i),
            None => value(&zeros, weights, maps, l, i - i % BLOCK, i % BLOCK),
        };
        let mut f = candidates.iter().map(|&i| at(i)).fold(0.0, f64::max);
        if let Some(r) = table.reference_of[k] {
            f = f.max(at(table.peak_at[r]));
        }
        floor.push(f);
    }
    // Pass 1: every block's maximum, blocks that cannot reach the maximum skipped.
    top.clear();
    top.resize(k_count, f64::NEG_INFINITY);
    block_best.clear();
    block_best.resize(k_count * blocks, f64::NEG_INFINITY);
    for j in 0..blocks {
        let start = j * BLOCK;
        let end = (start + BLOCK).min(l);
        for k in 0..k_count {
            let weights = table.weights(k);
            let reference = table.reference_of[k];
            let mut bound = reference.map_or(0.0, |r| table.block_max[r * blocks + j]);
            for (m, &w) in weights.iter().enumerate() {
                bound += w.abs() * map_block_max[m * blocks + j];
            }
            if bound * BOUND_SLACK < floor[k].max(top[k]) {
                *skipped += 1;
                continue;
            }
            let r = match reference {
                Some(r) => &table.reference(r)[start..end],
                None => &zeros[..end - start],
            };
            let map = |m: usize| &maps[m * l + start..m * l + end];
            let v = match m_count {
                1 => max_abs1(r, weights[0], map(0)),
                2 => max_abs2(r, weights[0], map(0), weights[1], map(1)),
                _ => max_abs_n(r, weights, maps, l, start),
            };
            block_best[k * blocks + j] = v;
            top[k] = keep_max(top[k], v);
        }
    }
    // Pass 2: the argmax, the first element of the first block that holds the maximum.
    for (k, o) in out.iter_mut().enumerate() {
        let t = top[k];
        let j = block_best[k * blocks..(k + 1) * blocks]
            .iter()
            .position(|&v| v == t)
            .unwrap_or(0);
        let (start, end) = (j * BLOCK, ((j + 1) * BLOCK).min(l));
        let r = match table.reference_of[k] {
            Some(r) => &table.reference(r)[start..end],
            None => &zeros[..end - start],
        };
        let weights = table.weights(k);
        let i = start
            + (0..end - start)
                .position(|i| value(r, weights, maps, l, start, i) == t)
                .unwrap_or(0);
        *o = Peak {
            value: t,
            scale_index: i / width,
            sample: window_start + i % width,
        };
    }
}

/// `if x > m { x } else { m }`: a running max that ignores a NaN `x`, one instruction.
#[inline(always)]
fn keep_max(m: f64, x: f64) -> f64 {
    if x > m { x } else { m }
}

/// Lanes of the block loops: 8 f64 (one AVX-512 register, two AVX2 ones); max is exact, so
/// the lane split does not change the result.
const LANES: usize = 8;

#[inline(always)]
fn fold_lanes(lanes: [f64; LANES], tail: f64) -> f64 {
    lanes.iter().fold(tail, |m, &x| keep_max(m, x))
}

/// max |x| over a block.
#[inline(always)]
fn max_abs(x: &[f64]) -> f64 {
    let mut lanes = [f64::NEG_INFINITY; LANES];
    let q = x.chunks_exact(LANES);
    let tail = q
        .remainder()
        .iter()
        .fold(f64::NEG_INFINITY, |m, v| keep_max(m, v.abs()));
    for c in q {
        for l in 0..LANES {
            lanes[l] = keep_max(lanes[l], c[l].abs());
        }
    }
    fold_lanes(lanes, tail)
}

/// max |r + c·a| over a block.
#[inline(always)]
fn max_abs1(r: &[f64], c: f64, a: &[f64]) -> f64 {
    let a = &a[..r.len()];
    let mut lanes = [f64::NEG_INFINITY; LANES];
    let (rq, aq) = (r.chunks_exact(LANES), a.chunks_exact(LANES));
    let mut tail = f64::NEG_INFINITY;
    for (x, y) in rq.remainder().iter().zip(aq.remainder()) {
        tail = keep_max(tail, (x + c * y).abs());
    }
    for (x, y) in rq.zip(aq) {
        for l in 0..LANES {
            lanes[l] = keep_max(lanes[l], (x[l] + c * y[l]).abs());
        }
    }
    fold_lanes(lanes, tail)
}

/// max |(r + c₁·a) + c₂·b| over a block.
#[inline(always)]
fn max_abs2(r: &[f64], c1: f64, a: &[f64], c2: f64, b: &[f64]) -> f64 {
    let n = r.len();
    let (a, b) = (&a[..n], &b[..n]);
    let mut lanes = [f64::NEG_INFINITY; LANES];
    let (rq, aq, bq) = (
        r.chunks_exact(LANES),
        a.chunks_exact(LANES),
        b.chunks_exact(LANES),
    );
    let mut tail = f64::NEG_INFINITY;
    for ((x, y), z) in rq
        .remainder()
        .iter()
        .zip(aq.remainder())
        .zip(bq.remainder())
    {
        tail = keep_max(tail, (x + c1 * y + c2 * z).abs());
    }
    for ((x, y), z) in rq.zip(aq).zip(bq) {
        for l in 0..LANES {
            lanes[l] = keep_max(lanes[l], (x[l] + c1 * y[l] + c2 * z[l]).abs());
        }
    }
    fold_lanes(lanes, tail)
}

/// max |((r + w₀·W₀) + w₁·W₁) + …| over the block at `start` of M maps of `l` elements.
#[inline(always)]
fn max_abs_n(r: &[f64], weights: &[f64], maps: &[f64], l: usize, start: usize) -> f64 {
    let mut best = f64::NEG_INFINITY;
    for (i, &x) in r.iter().enumerate() {
        let mut v = x;
        for (m, &w) in weights.iter().enumerate() {
            v += w * maps[m * l + start + i];
        }
        best = keep_max(best, v.abs());
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_checked() {
        let refs: Arc<[f64]> = vec![0.0; 6].into();
        assert!(Combinations::try_new(2, 3, refs.clone(), &[(Some(1), vec![1.0, 2.0])]).is_ok());
        for (m, l, rows) in [
            (0, 3, vec![(None, vec![])]),
            (2, 3, vec![]),
            (2, 4, vec![(None, vec![1.0, 1.0])]),
            (2, 3, vec![(Some(2), vec![1.0, 1.0])]),
            (2, 3, vec![(None, vec![1.0])]),
            (2, 3, vec![(None, vec![1.0, f64::NAN])]),
        ] {
            assert!(
                Combinations::try_new(m, l, refs.clone(), &rows).is_err(),
                "{m} {l} {rows:?}"
            );
        }
    }

    /// Seeded values in [−1, 1) (an LCG; no `rand` here).
    fn values(n: usize, seed: u64) -> Vec<f64> {
        let mut st = seed | 1;
        (0..n)
            .map(|_| {
                st = st
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                (st >> 11) as f64 / (1u64 << 52) as f64 - 1.0
            })
            .collect()
    }

    #[test]
    fn skipped_blocks_change_nothing_and_are_skipped() {
        // A study's shape in miniature: a reference with a peak well above the noise terms,
        // at a block past the first, so the bound lets most blocks go unvisited; rows of
        // small and large weights, and equal maxima in two blocks (the first must win).
        let (width, scales) = (97, 7);
        let l = width * scales;
        let mut refs = values(2 * l, 3);
        refs.iter_mut().for_each(|v| *v *= 0.01);
        refs[300] = 4.0;
        refs[l + 200] = 2.0;
        refs[l + 500] = -2.0;
        let maps = values(2 * l, 4);
        let rows: Vec<_> = [0.0, 0.01, 0.1, 3.0]
            .iter()
            .flat_map(|&e| {
                [
                    (Some(0), vec![e, -e]),
                    (Some(1), vec![0.0, e]),
                    (None, vec![e, e]),
                ]
            })
            .collect();
        let t = Combinations::try_new(2, l, refs.clone().into(), &rows).unwrap();
        let mut scratch = ReduceScratch::default();
        let mut out = vec![
            Peak {
                value: f64::NAN,
                scale_index: 0,
                sample: 0
            };
            rows.len()
        ];
        reduce_maps(&t, &maps, width, 11, &mut scratch, &mut out);
        for (k, (reference, w)) in rows.iter().enumerate() {
            let (mut best, mut at) = (f64::NEG_INFINITY, 0);
            for i in 0..l {
                let mut v = reference.map_or(0.0, |r| refs[r * l + i]);
                v += w[0] * maps[i];
                v += w[1] * maps[l + i];
                if v.abs() > best {
                    (best, at) = (v.abs(), i);
                }
            }
            let want = Peak {
                value: best,
                scale_index: at / width,
                sample: 11 + at % width,
            };
            assert_eq!(out[k], want, "row {k}: {reference:?} {w:?}");
        }
        // Row 4 (ε = 0.01, reference 1): the tie of ±2.0 at 200 and 500 goes to 200.
        let flat = |p: &Peak| p.scale_index * width + p.sample - 11;
        assert_eq!(
            flat(&out[4]),
            200,
            "tie: first in (scale, sample) order wins"
        );
        let blocks = l.div_ceil(BLOCK) * rows.len();
        assert!(
            scratch.skipped() * 3 > blocks,
            "only {} of {blocks} blocks skipped",
            scratch.skipped()
        );
    }
}
