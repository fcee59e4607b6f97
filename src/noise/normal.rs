//! The Box–Muller transform's arithmetic, written out: our own `ln` and sine and cosine of a
//! fraction of a turn, vectorised over blocks of pairs.
//!
//! Every standard normal of a study is `√(−2 ln u₁)·(cos 2πu₂, sin 2πu₂)` ([`super::stream`]).
//! Through the platform's libm that cost ≈ 34 ns a pair, most of a Monte Carlo realisation's
//! noise (one `log` and one `sincos` call per pair, never vectorised), and the last bits
//! depended on the libm (glibc, musl and macOS need not round alike). The functions here are
//! plain IEEE-754 arithmetic (additions, multiplications, one division, one square root, bit
//! manipulation), so
//!
//! - the normals are the same bits on every platform and in every instruction set: the
//!   block loop is compiled for the baseline x86-64, AVX2 and AVX-512 and chosen at run time,
//!   and Rust never contracts `a·b + c` into a fused multiply–add nor reassociates, so the
//!   builds do the same operations in the same order (tested: `builds_agree_bit_for_bit`);
//! - a block of pairs is computed in vector registers: ≈ 7.6 ns a pair with the words, about
//!   half of it ChaCha8 (`cargo bench --bench noise`; BENCHMARKS.md, "Standard normals").
//!
//! (The `libm` crate, used elsewhere for `erfc`, is the same kind of portable arithmetic but
//! one value per call; no maintained crate offers vectorised, reproducible `ln`/`sincos` on
//! stable Rust.)
//!
//! **`ln x`** (x a positive normal number; u₁ ∈ [2⁻⁵³, 1]). x = 2ᵉ·m with m ∈ [√½, √2) taken
//! from the bits, f = m − 1 (exact), s = f/(2 + f), and ln(1 + f) = 2 atanh s =
//! 2s + s·R(s²) with R(z) = Σₖ 2zᵏ/(2k + 1), k = 1…10 (|s| ≤ 0.1716, so the first omitted
//! term is below 10⁻¹⁸ relative). As in fdlibm's `e_log.c` (Sun Microsystems 1993), 2s is
//! written f − (f²/2 − s·f²/2) so that the exact f carries the leading bits, and ln 2 is
//! split into a head of 32 significant bits (e·head is exact) and its tail:
//! `ln x = e·ln2_hi − ((f²/2 − (s·(f²/2 + R) + e·ln2_lo)) − f)`.
//! Tested against the platform's `ln` (≤ 1 ulp over 10⁶ arguments) and 50-digit values
//! (`tests/data/golden/normal_functions.json`, mpmath).
//!
//! **sin 2πu, cos 2πu** (u ∈ [0, 1], a multiple of 2⁻⁵³ as u₂ is). The argument is reduced in
//! turns, exactly: k = round(4u) and x = u − k/4 ∈ [−⅛, ⅛] (both are multiples of 2⁻⁵³ and
//! |x| < 2⁻³, so the difference is exact), then sin 2πx = x·Σⱼ (−1)ʲ(2π)²ʲ⁺¹x²ʲ/(2j + 1)! and
//! cos 2πx = 1 + Σⱼ (−1)ʲ(2π)²ʲx²ʲ/(2j)!, j ≤ 8 (Taylor; |2πx| ≤ π/4, the first omitted term
//! below 10⁻¹⁸), and the quadrant k mod 4 swaps and negates them. There is no rounding of
//! 2π·u (the libm path rounded it, an absolute error up to ≈ 7·10⁻¹⁶ in the angle), so
//! sin 2π·½ is 0 here where libm gave 1.2·10⁻¹⁶.
//! Tested against the platform's sine and cosine of the reduced angle (≤ 2 ulp) and the
//! 50-digit values.
//!
//! The coefficients are the Taylor coefficients rounded to the nearest f64 (computed with
//! mpmath at 50 digits; `tests/data/golden/make_normal_functions.py` prints them again).

/// 2⁻⁵³: turns the top 53 bits of a word into a multiple of the f64 spacing on [0, 1).
const TWO_POW_M53: f64 = 1.0 / (1u64 << 53) as f64;
/// 2⁵², whose f64 bit pattern ORed with an integer below 2⁵² is 2⁵² + that integer.
const TWO_52: f64 = 4_503_599_627_370_496.0;
const TWO_52_BITS: u64 = 0x4330_0000_0000_0000;
/// 1.5·2⁵²: added and subtracted, rounds a number of magnitude below 2⁵¹ to an integer
/// (nearest, ties to even).
const ROUND: f64 = 6_755_399_441_055_744.0;

/// ln 2 split: the head with its low 21 mantissa bits zero (so e·`LN2_HI` is exact for
/// |e| < 2¹¹), and ln 2 − head.
const LN2_HI: f64 = 6.931_471_803_691_238e-1; // 0x3fe62e42fee00000
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10; // 0x3dea39ef35793c76

/// R(z) = Σₖ 2zᵏ/(2k + 1): the coefficients 2/(2k + 1), k = 1…10, each rounded once.
const LN_R: [f64; 10] = [
    2.0 / 3.0,
    2.0 / 5.0,
    2.0 / 7.0,
    2.0 / 9.0,
    2.0 / 11.0,
    2.0 / 13.0,
    2.0 / 15.0,
    2.0 / 17.0,
    2.0 / 19.0,
    2.0 / 21.0,
];

/// (−1)ʲ(2π)²ʲ⁺¹/(2j + 1)!, j = 0…8 (the first is 2π rounded: `TAU`).
const SIN_TURNS: [f64; 9] = [
    std::f64::consts::TAU,
    -41.341_702_240_399_76,
    81.605_249_276_075_06,
    -76.705_859_753_061_39,
    42.058_693_944_897_655,
    -15.094_642_576_822_99,
    3.819_952_584_848_282,
    -0.718_122_301_778_500_6,
    0.104_229_162_208_139_84,
];

/// (−1)ʲ(2π)²ʲ/(2j)!, j = 1…8.
const COS_TURNS: [f64; 8] = [
    -19.739_208_802_178_716,
    64.939_394_022_668_3,
    -85.456_817_206_693_73,
    60.244_641_371_876_66,
    -26.426_256_783_374_4,
    7.903_536_371_318_469,
    -1.714_390_711_088_672,
    0.282_005_968_455_791_23,
];

/// `v as f64` for `v ≤ 2⁵³` (exact), in operations that vectorise without AVX-512DQ: the
/// high and low 32 bits each through the 2⁵² bit pattern.
#[inline(always)]
fn exact_f64(v: u64) -> f64 {
    let hi = f64::from_bits(TWO_52_BITS | (v >> 32)) - TWO_52;
    let lo = f64::from_bits(TWO_52_BITS | (v & 0xFFFF_FFFF)) - TWO_52;
    hi * 4_294_967_296.0 + lo
}

/// Horner's rule, the highest coefficient first: `c[0] + z·(c[1] + z·(…))`.
#[inline(always)]
fn horner<const N: usize>(c: &[f64; N], z: f64) -> f64 {
    let mut p = c[N - 1];
    for &ck in c[..N - 1].iter().rev() {
        p = ck + z * p;
    }
    p
}

/// The natural logarithm of a positive normal number `x` (module docs).
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    debug_assert!(x.is_normal() && x > 0.0, "ln of {x}");
    let bits = x.to_bits();
    let m = f64::from_bits((bits & 0x000F_FFFF_FFFF_FFFF) | 0x3FF0_0000_0000_0000);
    let e = f64::from_bits(TWO_52_BITS | (bits >> 52)) - (TWO_52 + 1023.0);
    let big = m > std::f64::consts::SQRT_2;
    let m = if big { m * 0.5 } else { m };
    let e = if big { e + 1.0 } else { e };
    let f = m - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    let r = z * horner(&LN_R, z);
    let hfsq = 0.5 * f * f;
    e * LN2_HI - ((hfsq - (s * (hfsq + r) + e * LN2_LO)) - f)
}

/// `(sin 2πu, cos 2πu)` for `u ∈ [0, 1]` a multiple of 2⁻⁵³ (module docs).
#[inline(always)]
pub fn sin_cos_turns(u: f64) -> (f64, f64) {
    let k = (4.0 * u + ROUND) - ROUND;
    let x = u - 0.25 * k;
    let y = x * x;
    let s = x * horner(&SIN_TURNS, y);
    let c = 1.0 + y * horner(&COS_TURNS, y);
    // k ∈ {0, …, 4}; the quadrant is k mod 4.
    let k = if k >= 4.0 { k - 4.0 } else { k };
    let odd = k == 1.0 || k == 3.0;
    let (a, b) = if odd { (c, s) } else { (s, c) };
    let sin = if k >= 2.0 { -a } else { a };
    let cos = if k == 1.0 || k == 2.0 { -b } else { b };
    (sin, cos)
}

/// One Box–Muller pair from two 64-bit words ([`super::stream`]'s definition):
/// u₁ = (⌊w₁/2¹¹⌋ + 1)·2⁻⁵³ ∈ (0, 1], u₂ = ⌊w₂/2¹¹⌋·2⁻⁵³ ∈ [0, 1),
/// `(√(−2 ln u₁)·cos 2πu₂, √(−2 ln u₁)·sin 2πu₂)`.
#[inline(always)]
pub fn pair(w1: u64, w2: u64) -> (f64, f64) {
    let u1 = exact_f64((w1 >> 11) + 1) * TWO_POW_M53;
    let u2 = exact_f64(w2 >> 11) * TWO_POW_M53;
    let r = (-2.0 * ln(u1)).sqrt();
    let (s, c) = sin_cos_turns(u2);
    (r * c, r * s)
}

/// `out[2i], out[2i + 1]` = [`pair`]`(words[2i], words[2i + 1])`, compiled for the widest
/// instruction set the CPU has (module docs): the same bits every way.
///
/// # Panics
/// If the lengths differ or are odd.
pub fn pairs(words: &[u64], out: &mut [f64]) {
    assert!(
        words.len() == out.len() && words.len().is_multiple_of(2),
        "pairs: {} words for {} normals",
        words.len(),
        out.len()
    );
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512vl")
    {
        // SAFETY: the CPU has AVX-512F and AVX-512VL (checked above), hence AVX2.
        return unsafe { pairs_avx512(words, out) };
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked above).
        return unsafe { pairs_avx2(words, out) };
    }
    pairs_impl(words, out)
}

/// [`pairs_impl`] compiled for AVX-512 (F and VL). Only called where the CPU has them.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
fn pairs_avx512(words: &[u64], out: &mut [f64]) {
    pairs_impl(words, out)
}

/// [`pairs_impl`] compiled for AVX2. Only called where the CPU has it.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn pairs_avx2(words: &[u64], out: &mut [f64]) {
    pairs_impl(words, out)
}

/// Pairs per block: the words de-interleaved into vectors of u₁ and u₂ words, the transform
/// computed lane by lane (the compiler turns the block into vector operations), the results
/// interleaved back.
const BLOCK: usize = 8;

/// [`pairs`] for the instruction set of its caller.
#[inline(always)]
pub(crate) fn pairs_impl(words: &[u64], out: &mut [f64]) {
    let mut blocks = words
        .chunks_exact(2 * BLOCK)
        .zip(out.chunks_exact_mut(2 * BLOCK));
    for (w, o) in &mut blocks {
        let w1: [u64; BLOCK] = std::array::from_fn(|i| w[2 * i]);
        let w2: [u64; BLOCK] = std::array::from_fn(|i| w[2 * i + 1]);
        let mut n0 = [0.0; BLOCK];
        let mut n1 = [0.0; BLOCK];
        for i in 0..BLOCK {
            (n0[i], n1[i]) = pair(w1[i], w2[i]);
        }
        for i in 0..BLOCK {
            o[2 * i] = n0[i];
            o[2 * i + 1] = n1[i];
        }
    }
    let done = words.len() / (2 * BLOCK) * (2 * BLOCK);
    for (w, o) in words[done..]
        .chunks_exact(2)
        .zip(out[done..].chunks_exact_mut(2))
    {
        (o[0], o[1]) = pair(w[0], w[1]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Distance in units in the last place: the f64s between `a` and `b` on the number line
    /// (+0 and −0 are the same point).
    fn ulps(a: f64, b: f64) -> u64 {
        let ordered = |x: f64| {
            let bits = x.to_bits() as i64;
            if bits < 0 { -(bits & i64::MAX) } else { bits }
        };
        ordered(a).abs_diff(ordered(b))
    }

    fn golden() -> serde_json::Value {
        let text = include_str!("../../tests/data/golden/normal_functions.json");
        serde_json::from_str(text).expect("golden file is JSON")
    }

    fn f64_of(v: &serde_json::Value) -> f64 {
        let hex = v.as_str().expect("hex string").trim_start_matches("0x");
        f64::from_bits(u64::from_str_radix(hex, 16).expect("hex bits"))
    }

    /// ln within 1 ulp of the 50-digit value rounded once, at the transform's own arguments
    /// (u₁ = k/2⁵³ with the ends, the m = √2 split and the small u₁ of the normal's tail)
    /// and across exponents.
    #[test]
    fn ln_is_within_one_ulp_of_fifty_digit_values() {
        let doc = golden();
        let cases = doc["ln"].as_array().expect("ln cases");
        assert!(cases.len() > 200);
        for c in cases {
            let (x, want) = (f64_of(&c["x"]), f64_of(&c["ln"]));
            let got = ln(x);
            assert!(
                ulps(got, want) <= 1,
                "ln({x:e}) = {got:e}, expected {want:e} ({} ulp)",
                ulps(got, want)
            );
        }
        assert_eq!(ln(1.0).to_bits(), 0.0f64.to_bits(), "ln 1 is +0 exactly");
    }

    /// sin 2πu and cos 2πu within 1 ulp of the 50-digit values (the octant and quadrant
    /// edges, 1/2^53 and 1 − 1/2^53 among them); the exact zeros are zeros.
    #[test]
    fn sin_cos_turns_are_within_one_ulp_of_fifty_digit_values() {
        let doc = golden();
        let cases = doc["sin_cos_turns"].as_array().expect("trig cases");
        assert!(cases.len() > 200);
        for c in cases {
            let u = f64_of(&c["u"]);
            let (s, co) = sin_cos_turns(u);
            for (what, got, want) in [
                ("sin", s, f64_of(&c["sin"])),
                ("cos", co, f64_of(&c["cos"])),
            ] {
                assert!(
                    ulps(got, want) <= 1,
                    "{what}(2π·{u:e}) = {got:e}, expected {want:e} ({} ulp)",
                    ulps(got, want)
                );
            }
        }
        for (u, s, c) in [
            (0.0, 0.0, 1.0),
            (0.25, 1.0, 0.0),
            (0.5, 0.0, -1.0),
            (0.75, -1.0, 0.0),
        ] {
            let (gs, gc) = sin_cos_turns(u);
            assert!(
                gs == s && gc == c,
                "2π·{u}: ({gs}, {gc}), expected ({s}, {c})"
            );
        }
    }

    /// Against the platform's libm (an independent implementation) on 10⁶ arguments the
    /// transform draws: ln within 1 ulp; sine and cosine within 2 ulp of libm's of the
    /// reduced angle 2π·(u − k/4) (exact in turns), put back in its quadrant. (Both are within
    /// 1 ulp of the truth, and they can round to opposite sides of it: at u = 0x1f6996564c4d6e
    /// ·2⁻⁵³ the sine is −0.11510940004256107 at 50 digits, −…105 here, −…108 by libm.)
    #[test]
    fn agrees_with_the_platform_libm() {
        use std::f64::consts::TAU;
        const TAU_LO: f64 = 2.4492935982947064e-16;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut worst_ln, mut worst_trig) = (0, 0);
        for _ in 0..1_000_000 {
            let (w1, w2): (u64, u64) = (rng.random(), rng.random());
            let u1 = ((w1 >> 11) + 1) as f64 * TWO_POW_M53;
            worst_ln = worst_ln.max(ulps(ln(u1), u1.ln()));
            let u2 = (w2 >> 11) as f64 * TWO_POW_M53;
            let k = (4.0 * u2).round();
            // The angle 2π·x as a head and a tail (2π = TAU + TAU_LO; the product's rounding
            // error by a fused multiply–add), the tail applied to first order: a reference
            // within about half an ulp, not limited by the rounding of the angle.
            let x = u2 - k / 4.0;
            let theta = TAU * x;
            let tail = TAU.mul_add(x, -theta) + TAU_LO * x;
            let (s0, c0) = theta.sin_cos();
            let (s, c) = (s0 + c0 * tail, c0 - s0 * tail);
            let (ws, wc) = match k as u32 % 4 {
                0 => (s, c),
                1 => (c, -s),
                2 => (-s, -c),
                _ => (-c, s),
            };
            let (gs, gc) = sin_cos_turns(u2);
            worst_trig = worst_trig.max(ulps(gs, ws)).max(ulps(gc, wc));
        }
        assert!(worst_ln <= 1, "ln: {worst_ln} ulp from libm");
        assert!(worst_trig <= 2, "sin/cos: {worst_trig} ulp from libm");
    }

    /// The baseline, AVX2 and AVX-512 builds of the block loop (those the CPU has), and the
    /// scalar pair, give the same bits, over lengths that do and do not fill the blocks.
    #[test]
    fn builds_agree_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for len in [0usize, 2, 14, 16, 18, 34, 1000] {
            let words: Vec<u64> = (0..len).map(|_| rng.random()).collect();
            let scalar: Vec<u64> = words
                .chunks_exact(2)
                .flat_map(|w| {
                    let (a, b) = pair(w[0], w[1]);
                    [a.to_bits(), b.to_bits()]
                })
                .collect();
            let mut builds: Vec<(&str, Vec<f64>)> = Vec::new();
            let mut out = vec![0.0; len];
            pairs_impl(&words, &mut out);
            builds.push(("baseline", out.clone()));
            pairs(&words, &mut out);
            builds.push(("dispatched", out.clone()));
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2 (checked above).
                unsafe { pairs_avx2(&words, &mut out) };
                builds.push(("avx2", out.clone()));
            }
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512vl")
            {
                // SAFETY: the CPU has AVX-512F and AVX-512VL (checked above).
                unsafe { pairs_avx512(&words, &mut out) };
                builds.push(("avx512", out.clone()));
            }
            for (name, got) in builds {
                let got: Vec<u64> = got.iter().map(|v| v.to_bits()).collect();
                assert_eq!(got, scalar, "{name} build, {len} words");
            }
        }
    }

    #[test]
    fn exact_conversion_of_53_bit_integers() {
        for v in [
            0u64,
            1,
            2,
            (1 << 32) - 1,
            1 << 32,
            (1 << 53) - 1,
            1 << 53,
            123_456_789_012,
        ] {
            assert_eq!(exact_f64(v), v as f64, "{v}");
        }
    }
}
