// The CWT by FFT on the GPU: the maps of the fused combination reduction (src/gpu/cwt.rs,
// "Two transforms") for filters too long for the direct kernel of cwt_mexican_hat.wgsl to
// win. The same correlation as there,
//
//     W[b][s][n] = sum_j taps_s[j] * x_b[n + j - centre_s],   x_b = 0 outside the reach,
//
// is the circular convolution (g_s * x_b)[n] with g_s[m] = taps_s[centre_s - m] (indices
// mod P), exact for the window's samples whenever P >= the reach's length: every sample a
// window coefficient reads lies in the reach, so no product wraps around. Two real signals
// a, b of a realisation ride in one complex signal z = a + i b; the host computes
// Z = FFT_P(z) in f64 (one forward FFT per pair) and G_s = FFT_P(g_s) / P (the inverse's
// 1/P folded in) and the twiddles e^(+2 pi i k / P), all rounded once to f32. Per
// (scale, pair, realisation) one workgroup forms Z * G_s in workgroup memory (in
// bit-reversed order), runs the inverse FFT there (radix 2, decimation in time, log2 P
// stages), and writes the window's samples: the real part is a's map row, the imaginary
// part b's (g_s is real, so (a + i b) * g_s = a * g_s + i (b * g_s)). The maps stay in
// device memory: `combine_stored` of cwt_mexican_hat.wgsl reduces them.
//
// LOG2_SIZE is set by the host per FFT size (src/gpu/shaders.rs, `fft_module`).

struct FftParams {
    // P = 2^LOG2_SIZE (the host checks that it matches).
    size: u32,
    // First sample of the window in the reach, w0.
    window_start: u32,
    // Samples in the window, W.
    window_len: u32,
    // Scales S (the x extent of the grid).
    scale_count: u32,
    // Signals per realisation M; pairs = ceil(M / 2) (the y extent of the grid).
    signals: u32,
    // Realisations in this dispatch (the z extent of the grid).
    realisations: u32,
    unused0: u32,
    unused1: u32,
}

@group(0) @binding(0) var<uniform> fft: FftParams;
// Z of pair p of realisation r at [(r * pairs + p) * P + k].
@group(0) @binding(1) var<storage, read> spectra: array<vec2<f32>>;
// G_s at [s * P + k].
@group(0) @binding(2) var<storage, read> wavelets: array<vec2<f32>>;
// e^(+2 pi i k / P), k = 0 .. P/2 - 1.
@group(0) @binding(3) var<storage, read> twiddles: array<vec2<f32>>;
// The maps, in the transform's layout: row ((r * M + m) * S + s), W samples each.
@group(0) @binding(4) var<storage, read_write> maps: array<f32>;

const LOG2_SIZE: u32 = 11u;
const SIZE: u32 = 1u << LOG2_SIZE;
// Threads per workgroup; set by the host (pipeline constant), a power of two.
override FFT_THREADS: u32 = 256u;

var<workgroup> buf: array<vec2<f32>, SIZE>;

fn cmul(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * b.x - a.y * b.y, a.x * b.y + a.y * b.x);
}

@compute @workgroup_size(FFT_THREADS)
fn fft_maps(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let scale = wg.x;
    let pair = wg.y;
    let realisation = wg.z;
    let pairs = (fft.signals + 1u) / 2u;
    let z = (realisation * pairs + pair) * SIZE;
    let g = scale * SIZE;
    // Z * G_s, stored at the bit-reversed index (the input order of an in-place
    // decimation-in-time FFT).
    for (var k = lid; k < SIZE; k += FFT_THREADS) {
        buf[reverseBits(k) >> (32u - LOG2_SIZE)] = cmul(spectra[z + k], wavelets[g + k]);
    }
    workgroupBarrier();
    for (var stage = 1u; stage <= LOG2_SIZE; stage++) {
        let half = 1u << (stage - 1u);
        let stride = SIZE >> stage;
        for (var t = lid; t < SIZE / 2u; t += FFT_THREADS) {
            let j = t & (half - 1u);
            let i0 = ((t >> (stage - 1u)) << stage) + j;
            let i1 = i0 + half;
            let a = buf[i0];
            let b = cmul(buf[i1], twiddles[j * stride]);
            buf[i0] = a + b;
            buf[i1] = a - b;
        }
        workgroupBarrier();
    }
    let first = 2u * pair;
    let row_a = ((realisation * fft.signals + first) * fft.scale_count + scale) * fft.window_len;
    let row_b = row_a + fft.scale_count * fft.window_len;
    let has_b = first + 1u < fft.signals;
    for (var i = lid; i < fft.window_len; i += FFT_THREADS) {
        let v = buf[fft.window_start + i];
        maps[row_a + i] = v.x;
        if (has_b) {
            maps[row_b + i] = v.y;
        }
    }
}
