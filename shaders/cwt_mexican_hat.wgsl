// Mexican-hat CWT on the GPU: a batch of signals correlated with a filter bank built on the
// CPU in f64 and uploaded in f32 (src/gpu/cwt.rs), so this kernel does only `+` and `*`
// (STYLE.md §E). Per scale s (CWT_CONVENTIONS.md, correlation form of src/wavelet/mod.rs):
//
//     W[b][s][n] = sum_j taps_s[j] * x_b[n + j - centre_s],   x_b = 0 outside 0..N
//
// evaluated for the samples n of a window w0 .. w0 + W.
//
// Entry points (bindings in group 0; the numbers are checked against src/gpu/cwt.rs by the
// naga test in src/gpu/shaders.rs):
// - `transform`: one workgroup per (tile of TILE samples, scale, signal); writes the map.
// - `peaks_final`: one workgroup per (row, realisation) reduces the partials to one peak.
// - `combine_partial`: the fused combination reduction (src/wavelet/combine.rs). One
//   workgroup per (tile, scale, realisation) computes the M = combine_signals maps of the
//   realisation's unit-noise signals for its tile (kept in registers, never stored), then
//   per row k of the table the max of |R_ref(k)[s][n - w0] + sum_m w_km * W_m[s][n]| (summed
//   in that order; ref(k) = NO_INDEX: no reference) and its argmax over the tile, one partial
//   per (realisation, k, scale, tile); `peaks_final` (weight_count = K) then reduces them.
// - `combine_stored`: the same reduction of maps already in `coefficients` (the FFT
//   transform of cwt_fft.wgsl wrote them there), read instead of correlated.
// Ties go to the smaller flat index s * W + (n - w0): the first in (scale, sample) order.
//
// Tiling: each thread owns OUTPUTS_PER_THREAD = 5 consecutive samples (register blocking:
// each step loads five taps and five new samples and does 25 multiply-adds; five is odd, so
// the threads' strided loads fall in distinct banks). The taps are walked in chunks of TAP_CHUNK held in workgroup memory
// with the signal segment they touch, so any filter length fits the workgroup storage.

struct Params {
    // Samples per signal, N.
    len: u32,
    // First sample of the window, w0.
    window_start: u32,
    // Samples in the window, W.
    window_len: u32,
    // Scales in this dispatch (the y extent of the grid).
    scale_count: u32,
    // First scale of this dispatch (transform only; the peaks cover every scale).
    scale_begin: u32,
    // Signals in this dispatch (the z extent of the grid).
    signal_count: u32,
    // Weights k of the fused reduction, K.
    weight_count: u32,
    // Tiles per window, ceil(W / TILE) (the x extent of the grid).
    tiles: u32,
    // combine_partial: signals per realisation M (at most MAX_COMBINE_SIGNALS).
    combine_signals: u32,
    // Padding to the uniform's 16-byte size.
    unused0: u32,
    unused1: u32,
    unused2: u32,
}

// One scale of the filter bank: x = offset of its first tap in `taps`, y = number of taps,
// z = index of the tap aligned with the output sample (the centre), w unused.
struct ScaleInfo {
    offset: u32,
    len: u32,
    centre: u32,
    unused: u32,
}

// A candidate peak: |value| and its flat index s * W + (n - w0).
struct Candidate {
    value: f32,
    index: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> signals: array<f32>;
@group(0) @binding(2) var<storage, read> taps: array<f32>;
@group(0) @binding(3) var<storage, read> scale_info: array<ScaleInfo>;
@group(0) @binding(4) var<storage, read_write> coefficients: array<f32>;
@group(0) @binding(5) var<storage, read> reference: array<f32>;
@group(0) @binding(6) var<storage, read> weights: array<f32>;
@group(0) @binding(7) var<storage, read_write> partials: array<Candidate>;
@group(0) @binding(8) var<storage, read_write> peaks: array<Candidate>;
// combine_partial: per row k the index of its reference map in `reference` (NO_INDEX: none);
// `reference` then holds the stack of maps and `weights` the K × M weights.
@group(0) @binding(9) var<storage, read> row_reference: array<u32>;

// Threads per workgroup; set by the host from the adapter's limits (pipeline constant).
override WORKGROUP_SIZE: u32 = 64u;
// Consecutive output samples per thread (the five accumulators below).
const OUTPUTS_PER_THREAD: u32 = 5u;
// Taps per chunk held in workgroup memory (a multiple of OUTPUTS_PER_THREAD).
const TAP_CHUNK: u32 = 260u;
// Output samples per workgroup.
override TILE: u32 = WORKGROUP_SIZE * OUTPUTS_PER_THREAD;
// Sentinel index of "no candidate yet": loses every comparison against a real one.
const NO_INDEX: u32 = 0xffffffffu;
// Signals per realisation combine_partial holds in registers.
const MAX_COMBINE_SIGNALS: u32 = 4u;

var<workgroup> segment: array<f32, TILE + TAP_CHUNK - 1u>;
var<workgroup> tap_chunk: array<f32, TAP_CHUNK>;
var<workgroup> best_value: array<f32, WORKGROUP_SIZE>;
var<workgroup> best_index: array<u32, WORKGROUP_SIZE>;

// The five coefficients of one thread: samples first .. first + 4.
struct Five {
    c0: f32,
    c1: f32,
    c2: f32,
    c3: f32,
    c4: f32,
}

// Computes W[signal][scale][first + r], r = 0..4, for first = tile_start + 5 * lid.
// Every thread of the workgroup must call it (it synchronises on workgroup memory).
fn correlate(signal: u32, scale: u32, tile_start: u32, lid: u32) -> Five {
    let info = scale_info[scale];
    let signal_base = signal * params.len;
    let base = lid * OUTPUTS_PER_THREAD;
    var acc = Five(0.0, 0.0, 0.0, 0.0, 0.0);
    for (var j0 = 0u; j0 < info.len; j0 += TAP_CHUNK) {
        let count = min(TAP_CHUNK, info.len - j0);
        // Signal samples x[tile_start + j0 - centre + i], i = 0 .. seg_len - 1,
        // zero outside the signal (i32 arithmetic: the start may be negative).
        let seg_start = i32(tile_start) + i32(j0) - i32(info.centre);
        // Zero taps pad the chunk to a multiple of OUTPUTS_PER_THREAD (the unrolled loop).
        let padded = (count + OUTPUTS_PER_THREAD - 1u) / OUTPUTS_PER_THREAD * OUTPUTS_PER_THREAD;
        let seg_len = TILE + padded - 1u;
        for (var i = lid; i < seg_len; i += WORKGROUP_SIZE) {
            let at = seg_start + i32(i);
            var v = 0.0;
            if (at >= 0 && at < i32(params.len)) {
                v = signals[signal_base + u32(at)];
            }
            segment[i] = v;
        }
        for (var i = lid; i < padded; i += WORKGROUP_SIZE) {
            var t = 0.0;
            if (i < count) {
                t = taps[info.offset + j0 + i];
            }
            tap_chunk[i] = t;
        }
        workgroupBarrier();
        // Five taps per step against segment[base + j .. base + j + 8]: 25 multiply-adds
        // for ten workgroup-memory loads; x0..x3 carry over to the next step.
        var x0 = segment[base];
        var x1 = segment[base + 1u];
        var x2 = segment[base + 2u];
        var x3 = segment[base + 3u];
        var part = Five(0.0, 0.0, 0.0, 0.0, 0.0);
        for (var j = 0u; j < padded; j += OUTPUTS_PER_THREAD) {
            let x4 = segment[base + j + 4u];
            let x5 = segment[base + j + 5u];
            let x6 = segment[base + j + 6u];
            let x7 = segment[base + j + 7u];
            let x8 = segment[base + j + 8u];
            let t0 = tap_chunk[j];
            let t1 = tap_chunk[j + 1u];
            let t2 = tap_chunk[j + 2u];
            let t3 = tap_chunk[j + 3u];
            let t4 = tap_chunk[j + 4u];
            part.c0 += t0 * x0 + t1 * x1 + t2 * x2 + t3 * x3 + t4 * x4;
            part.c1 += t0 * x1 + t1 * x2 + t2 * x3 + t3 * x4 + t4 * x5;
            part.c2 += t0 * x2 + t1 * x3 + t2 * x4 + t3 * x5 + t4 * x6;
            part.c3 += t0 * x3 + t1 * x4 + t2 * x5 + t3 * x6 + t4 * x7;
            part.c4 += t0 * x4 + t1 * x5 + t2 * x6 + t3 * x7 + t4 * x8;
            x0 = x5;
            x1 = x6;
            x2 = x7;
            x3 = x8;
        }
        // Chunked (two-level) summation: each chunk's sum is formed apart, then added.
        acc.c0 += part.c0;
        acc.c1 += part.c1;
        acc.c2 += part.c2;
        acc.c3 += part.c3;
        acc.c4 += part.c4;
        workgroupBarrier();
    }
    return acc;
}

fn five_at(v: Five, r: u32) -> f32 {
    switch r {
        case 0u: { return v.c0; }
        case 1u: { return v.c1; }
        case 2u: { return v.c2; }
        case 3u: { return v.c3; }
        default: { return v.c4; }
    }
}

// Whether candidate a beats candidate b: larger value, or equal value and smaller index.
fn beats(a_value: f32, a_index: u32, b_value: f32, b_index: u32) -> bool {
    return a_value > b_value || (a_value == b_value && a_index < b_index);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn transform(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let tile_start = params.window_start + wg.x * TILE;
    let scale_local = wg.y;
    let signal = wg.z;
    let w = correlate(signal, params.scale_begin + scale_local, tile_start, lid);
    let row = (signal * params.scale_count + scale_local) * params.window_len;
    let window_end = params.window_start + params.window_len;
    for (var r = 0u; r < OUTPUTS_PER_THREAD; r++) {
        let n = tile_start + lid * OUTPUTS_PER_THREAD + r;
        if (n < window_end) {
            coefficients[row + n - params.window_start] = five_at(w, r);
        }
    }
}

// `reduce_workgroup(ids: Ids)`, which reduces best_value/best_index over the workgroup into
// element 0 (ties to the smaller index; every thread calls it, in uniform control flow,
// after writing its own slot), and the entry points' `Ids` come from one of two files the
// host appends (src/gpu/shaders.rs): reduce_shared.wgsl (a tree in workgroup memory) or,
// where the adapter has subgroup operations, reduce_subgroups.wgsl.

@compute @workgroup_size(WORKGROUP_SIZE)
fn peaks_final(
    @builtin(workgroup_id) wg: vec3<u32>,
    ids: Ids,
) {
    let lid = ids.lid;
    let k = wg.x;
    let signal = wg.y;
    let partial_count = params.scale_count * params.tiles;
    let first = (signal * params.weight_count + k) * partial_count;
    var value = -1.0;
    var index = NO_INDEX;
    for (var p = lid; p < partial_count; p += WORKGROUP_SIZE) {
        let c = partials[first + p];
        if (beats(c.value, c.index, value, index)) {
            value = c.value;
            index = c.index;
        }
    }
    best_value[lid] = value;
    best_index[lid] = index;
    reduce_workgroup(ids);
    if (lid == 0u) {
        peaks[signal * params.weight_count + k] = Candidate(best_value[0], best_index[0]);
    }
}

// One tile's M maps of this invocation (combine_partial correlates them, combine_stored
// reads them), for combine_rows. A private variable, not a function argument: an array
// passed by value is copied through memory on lavapipe (2.2x the direct kernel's time,
// BENCHMARKS.md).
var<private> tile_maps: array<Five, MAX_COMBINE_SIGNALS>;

// The rows of the table against one tile's M maps (tile_maps; combine_partial and
// combine_stored): per row k the max of |R_ref(k)[s][n - w0] + sum_m w_km * W_m[s][n]| and
// its argmax over the tile, one partial per (realisation, k, scale, tile). Every thread
// calls it.
fn combine_rows(
    m_count: u32,
    tile: u32,
    scale: u32,
    realisation: u32,
    ids: Ids,
) {
    let lid = ids.lid;
    let tile_start = params.window_start + tile * TILE;
    let window_end = params.window_start + params.window_len;
    let map_len = params.scale_count * params.window_len;
    let partial_count = params.scale_count * params.tiles;
    for (var k = 0u; k < params.weight_count; k++) {
        let ref_index = row_reference[k];
        var value = -1.0;
        var index = NO_INDEX;
        for (var r = 0u; r < OUTPUTS_PER_THREAD; r++) {
            let n = tile_start + lid * OUTPUTS_PER_THREAD + r;
            if (n < window_end) {
                let flat = scale * params.window_len + (n - params.window_start);
                var v = 0.0;
                if (ref_index != NO_INDEX) {
                    v = reference[ref_index * map_len + flat];
                }
                for (var m = 0u; m < m_count; m++) {
                    v = v + weights[k * m_count + m] * five_at(tile_maps[m], r);
                }
                let a = abs(v);
                if (beats(a, flat, value, index)) {
                    value = a;
                    index = flat;
                }
            }
        }
        best_value[lid] = value;
        best_index[lid] = index;
        reduce_workgroup(ids);
        if (lid == 0u) {
            let slot = (realisation * params.weight_count + k) * partial_count
                + scale * params.tiles + tile;
            partials[slot] = Candidate(best_value[0], best_index[0]);
        }
    }
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn combine_partial(
    @builtin(workgroup_id) wg: vec3<u32>,
    ids: Ids,
) {
    let tile = wg.x;
    let scale = wg.y;
    let realisation = wg.z;
    let tile_start = params.window_start + tile * TILE;
    let m_count = min(params.combine_signals, MAX_COMBINE_SIGNALS);
    for (var m = 0u; m < m_count; m++) {
        tile_maps[m] = correlate(realisation * m_count + m, scale, tile_start, ids.lid);
    }
    combine_rows(m_count, tile, scale, realisation, ids);
}

// combine_partial with the M maps read from `coefficients` (the FFT kernel's output of
// cwt_fft.wgsl, in the transform's layout: row (realisation * M + m) * S + scale) instead
// of correlated here: the same reduction of the same rows.
@compute @workgroup_size(WORKGROUP_SIZE)
fn combine_stored(
    @builtin(workgroup_id) wg: vec3<u32>,
    ids: Ids,
) {
    let tile = wg.x;
    let scale = wg.y;
    let realisation = wg.z;
    let first = params.window_start + tile * TILE + ids.lid * OUTPUTS_PER_THREAD;
    let window_end = params.window_start + params.window_len;
    let m_count = min(params.combine_signals, MAX_COMBINE_SIGNALS);
    for (var m = 0u; m < m_count; m++) {
        let row = ((realisation * m_count + m) * params.scale_count + scale) * params.window_len;
        var c = array<f32, OUTPUTS_PER_THREAD>(0.0, 0.0, 0.0, 0.0, 0.0);
        for (var r = 0u; r < OUTPUTS_PER_THREAD; r++) {
            let n = first + r;
            if (n < window_end) {
                c[r] = coefficients[row + n - params.window_start];
            }
        }
        tile_maps[m] = Five(c[0], c[1], c[2], c[3], c[4]);
    }
    combine_rows(m_count, tile, scale, realisation, ids);
}
