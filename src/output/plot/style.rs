//! The look every figure shares: font sizes legible at a paper's column width, a
//! colour-blind-safe palette, colour scales, decimal tick labels (never `1.0e-1`: an axis of
//! very small or very large numbers states a power of ten once, in its title), numbers in
//! legends, and the guard that keeps every axis range finite and non-degenerate whatever a
//! table holds (plotters asserts on NaN and loops on an infinite span).

use plotters::coord::ranged1d::Ranged;
use plotters::prelude::*;

pub use super::render::FAMILY;

/// Font sizes, CSS pixels **(choice)**. A figure is 720 px wide (7.5 in at 96 dpi); shrunk
/// to a 3.5 in column, 20 px tick labels are 7 pt, the axis titles 7.3 pt.
pub const TITLE: u32 = 21;
pub const AXIS: u32 = 21;
pub const TICK: u32 = 20;
pub const LEGEND: u32 = 18;

/// Width × height of a line figure, CSS pixels.
pub const LINE_FIGURE: (u32, u32) = (720, 500);
/// Width × height of a map figure (plot and colour bar), CSS pixels.
pub const MAP_FIGURE: (u32, u32) = (820, 500);

/// A drawing error as text.
pub fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Distinct colours for series, safe for colour-blind readers: the Okabe–Ito palette (Okabe &
/// Ito 2008, *Color Universal Design*), black last, then plotters' palette.
pub fn series_colour(k: usize) -> RGBColor {
    const OKABE_ITO: [RGBColor; 8] = [
        RGBColor(0, 114, 178),
        RGBColor(230, 159, 0),
        RGBColor(0, 158, 115),
        RGBColor(213, 94, 0),
        RGBColor(204, 121, 167),
        RGBColor(86, 180, 233),
        RGBColor(240, 228, 66),
        RGBColor(0, 0, 0),
    ];
    OKABE_ITO.get(k).copied().unwrap_or_else(|| {
        let c = Palette99::pick(k).to_rgba();
        RGBColor(c.0, c.1, c.2)
    })
}

/// Diverging blue–white–red colour of `v` in [−1, 1] (NaN: white).
pub fn diverging(v: f64) -> RGBColor {
    let v = if v.is_nan() { 0.0 } else { v.clamp(-1.0, 1.0) };
    let (r, g, b) = if v >= 0.0 {
        (1.0, 1.0 - v, 1.0 - v)
    } else {
        (1.0 + v, 1.0 + v, 1.0)
    };
    RGBColor((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8)
}

/// Sequential colour of `v` in [0, 1] (white → dark blue; NaN: white).
pub fn sequential(v: f64) -> RGBColor {
    let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    let lerp = |a: f64, b: f64| (a + (b - a) * v) as u8;
    RGBColor(lerp(255.0, 8.0), lerp(255.0, 48.0), lerp(229.0, 107.0))
}

/// The largest magnitude an axis is drawn over; beyond it a range is clamped.
const AXIS_MAX: f64 = 1e300;

/// A finite, non-degenerate range for an axis over data from `lo` to `hi` (in either order):
/// NaN bounds fall back to the other bound or to [0, 1]; infinite ones, and the span, are
/// clamped to ±1e300; an empty or too narrow range (a span below 10⁻⁹ of its magnitude) is
/// widened symmetrically about its centre. What any figure puts on an axis passes through
/// here.
pub fn axis_range(lo: f64, hi: f64) -> (f64, f64) {
    let clamp = |v: f64| {
        if v.is_nan() {
            v
        } else {
            v.clamp(-AXIS_MAX, AXIS_MAX)
        }
    };
    let (mut a, mut b) = match (clamp(lo), clamp(hi)) {
        (a, b) if a.is_nan() && b.is_nan() => (0.0, 1.0),
        (a, b) if a.is_nan() => (b, b),
        (a, b) if b.is_nan() => (a, a),
        (a, b) => (a.min(b), a.max(b)),
    };
    let centre = 0.5 * a + 0.5 * b;
    let magnitude = a.abs().max(b.abs());
    if b - a <= 1e-9 * magnitude || b - a < 1e-200 {
        let half = if magnitude > 0.0 {
            0.05 * magnitude
        } else {
            0.5
        };
        a = centre - half;
        b = centre + half;
    }
    (a, b)
}

/// How an axis labels its ticks: every label with the same decimals, after dividing by
/// 10^`exponent` (stated once in the axis title, [`Ticks::title`]) when the ticks are very
/// small or very large.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ticks {
    pub exponent: i32,
    pub decimals: usize,
}

impl Ticks {
    /// The ticks plotters draws on `lo..hi` with at most `n` labels, and how to label them.
    pub fn new(lo: f64, hi: f64, n: usize) -> Self {
        let points = plotters::coord::types::RangedCoordf64::from(lo..hi).key_points(n);
        let largest = points.iter().fold(0.0f64, |m, p| m.max(p.abs()));
        // A power of ten out of the labels when they would need more than 4 digits before
        // the point, or start with more than two zeros after it.
        let exponent = if largest >= 1e5 || (largest > 0.0 && largest < 1e-2) {
            largest.log10().floor() as i32
        } else {
            0
        };
        let k = 10f64.powi(exponent);
        let decimals = (0..=9)
            .find(|&d| {
                let m = 10f64.powi(d as i32);
                points.iter().all(|p| {
                    let v = p / k * m;
                    (v - v.round()).abs() < 1e-6 * v.abs().max(1.0)
                })
            })
            .unwrap_or(9);
        Self { exponent, decimals }
    }

    /// A tick label: decimal, with the axis's decimals.
    pub fn label(&self, v: f64) -> String {
        let x = v / 10f64.powi(self.exponent);
        let t = format!("{:.*}", self.decimals, x);
        // A tick at zero up to rounding (−1e-17) is 0, not −0.00.
        match t.strip_prefix('-') {
            Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
            _ => t,
        }
    }

    /// `desc` with the power of ten the labels leave out (`…, ×10⁻³`).
    pub fn title(&self, desc: &str) -> String {
        if self.exponent == 0 {
            desc.to_string()
        } else {
            format!("{desc} (×10{})", superscript(self.exponent))
        }
    }
}

/// An integer in Unicode superscript digits (`-3` → `⁻³`).
pub fn superscript(n: i32) -> String {
    n.to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            _ => '⁹',
        })
        .collect()
}

/// A number in a legend or a title: plain decimal with up to `digits` significant digits
/// (trailing zeros dropped: `0.5`, `2.76`, `120`) between 10⁻⁴ and 10⁶, else `1.23×10⁻⁷`;
/// `NaN` and `∞` as such.
pub fn number(v: f64, digits: usize) -> String {
    if v.is_nan() {
        return "NaN".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "∞" } else { "−∞" }.into();
    }
    let digits = digits.max(1);
    if v == 0.0 {
        return "0".into();
    }
    let e = v.abs().log10().floor() as i32;
    if (-4..6).contains(&e) {
        let decimals = (digits as i32 - 1 - e).max(0) as usize;
        let t = format!("{v:.decimals$}");
        let t = if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            t
        };
        if t == "-0" { "0".into() } else { t }
    } else {
        let m = v / 10f64.powi(e);
        format!("{}×10{}", number(m, digits), superscript(e))
    }
}

/// A fraction as per cent for a legend or title (`0.005` → `0.5`).
pub fn pct(fraction: f64) -> String {
    number(100.0 * fraction, 4)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_are_decimal_with_one_count_of_decimals() {
        let t = Ticks::new(0.0, 1.02, 11);
        assert_eq!(
            t,
            Ticks {
                exponent: 0,
                decimals: 1
            }
        );
        assert_eq!(
            (t.label(0.0), t.label(0.5), t.label(1.0)),
            ("0.0".into(), "0.5".into(), "1.0".into())
        );
        // 0 to 4.2e-2: plain decimals (0.00 … 0.04).
        let t = Ticks::new(0.0, 0.042, 6);
        assert_eq!((t.exponent, t.label(0.03)), (0, "0.03".into()));
        // 0 to 4.2e-3: labels 0, 1, 2, 3, 4 and the title says ×10⁻³.
        let t = Ticks::new(0.0, 0.0042, 6);
        assert_eq!(t.exponent, -3);
        assert_eq!(t.label(0.003), "3");
        assert_eq!(t.title("max difference"), "max difference (×10⁻³)");
        let t = Ticks::new(0.0, 12.0, 7);
        assert_eq!((t.exponent, t.decimals), (0, 0));
        assert_eq!(t.label(-0.0), "0");
        let t = Ticks::new(-0.11, 0.11, 8);
        assert_eq!(t.label(-1e-17), "0.00");
    }

    #[test]
    fn legend_numbers_are_decimal_in_the_ordinary_range() {
        assert_eq!(number(0.5, 4), "0.5");
        assert_eq!(number(2.7649, 3), "2.76");
        assert_eq!(number(120.0, 4), "120");
        assert_eq!(number(0.041_72, 3), "0.0417");
        assert_eq!(number(4.172e-7, 3), "4.17×10⁻⁷");
        assert_eq!(number(1e308, 3), "1×10³⁰⁸");
        assert_eq!(number(f64::NAN, 3), "NaN");
        assert_eq!(pct(0.009), "0.9");
    }

    #[test]
    fn axis_ranges_are_finite_and_open_whatever_the_data() {
        let ok = |(a, b): (f64, f64)| a.is_finite() && b.is_finite() && b > a;
        for (lo, hi) in [
            (0.0, 1.0),
            (f64::NAN, f64::NAN),
            (f64::NAN, 3.0),
            (0.0, f64::INFINITY),
            (f64::NEG_INFINITY, f64::INFINITY),
            (5.0, 5.0),
            (0.0, 0.0),
            (1e306, 1e306),
            (-f64::MAX, f64::MAX),
            (1.0, 0.0),
        ] {
            let r = axis_range(lo, hi);
            assert!(ok(r), "{lo}..{hi} → {r:?}");
            // plotters finds ticks on it, quickly and without panicking.
            let t = Ticks::new(r.0, r.1, 10);
            assert!(t.decimals <= 9);
        }
        assert_eq!(axis_range(0.0, 1.0), (0.0, 1.0));
        assert_eq!(axis_range(2.0, 2.0), (1.9, 2.1));
    }
}
