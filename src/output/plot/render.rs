//! One drawing, three file formats. Every figure is drawn once, by plotters, as SVG in CSS
//! pixels (96 per inch); [`usvg`] parses it with the font shipped in `assets/` (DejaVu Sans,
//! no system fonts: the same glyphs on every machine) and turns its text into outlines; then
//!
//! - **PNG**: [`resvg`] rasterises it at `dpi / 96` device pixels per CSS pixel; the file
//!   is 8-bit RGB and records its resolution (`pHYs`), so a word processor or LaTeX places
//!   it at its intended size;
//! - **SVG**: the parsed tree written back (text as outlines: it looks the same in every
//!   viewer, with or without the font);
//! - **PDF**: [`svg2pdf`], vector, 1 CSS pixel = 0.75 pt.
//!
//! Rendering is deterministic: the same figure gives the same bytes in every format.

use std::sync::{Arc, OnceLock};

use plotters::coord::Shift;
use plotters::prelude::*;

/// The output format of a figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FigureFormat {
    Png,
    Svg,
    Pdf,
}

impl FigureFormat {
    /// Every format, in the order messages list them.
    pub const ALL: [FigureFormat; 3] = [Self::Png, Self::Svg, Self::Pdf];

    /// The file extension (and the word of `--format`).
    pub fn extension(self) -> &'static str {
        match self {
            Self::Png => "png",
            Self::Svg => "svg",
            Self::Pdf => "pdf",
        }
    }
}

/// The resolution `run` writes its PNGs at, dots per inch **(choice)**: 150, enough for a
/// screen and a draft; `driveby plot --dpi 300` (or 600) for print.
pub const DEFAULT_DPI: u32 = 150;
/// The resolutions `--dpi` accepts: 24 (a thumbnail) to 2400 (a 7.5 in figure is then
/// 18 000 pixels wide, 1 GB of RGBA while it is drawn).
pub const DPI_RANGE: std::ops::RangeInclusive<u32> = 24..=2400;

/// The CSS resolution SVG lengths are in.
const CSS_DPI: f32 = 96.0;

/// The drawing area every figure draws on (CSS pixels).
pub type Canvas<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// DejaVu Sans 2.37 (Debian `fonts-dejavu-core`; licence in `assets/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");
/// The family every figure names; plotters measures text with the shipped font under it and usvg
/// draws it with the same font.
pub const FAMILY: &str = "sans-serif";

/// Registers [`FONT`] with plotters (once).
fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font checked into the repository; failure to parse
        // them is a build defect, caught by the plot tests.
        let _ = plotters::style::register_font(FAMILY, plotters::style::FontStyle::Normal, FONT);
    });
}

/// usvg's options: only [`FONT`], as every generic family.
fn svg_options() -> &'static usvg::Options<'static> {
    static OPTIONS: OnceLock<usvg::Options<'static>> = OnceLock::new();
    OPTIONS.get_or_init(|| {
        let mut db = usvg::fontdb::Database::new();
        db.load_font_data(FONT.to_vec());
        let family = db
            .faces()
            .next()
            .and_then(|f| f.families.first().map(|(n, _)| n.clone()))
            .unwrap_or_else(|| "DejaVu Sans".into());
        db.set_sans_serif_family(family.clone());
        db.set_serif_family(family.clone());
        db.set_monospace_family(family);
        usvg::Options {
            fontdb: Arc::new(db),
            ..usvg::Options::default()
        }
    })
}

/// Draws a `size` (CSS pixels) figure with `draw` and returns its SVG text as plotters
/// wrote it.
///
/// # Errors
/// What `draw` returns, or a drawing failure.
pub fn draw_svg<F>(size: (u32, u32), draw: F) -> Result<String, String>
where
    F: FnOnce(&Canvas) -> Result<(), String>,
{
    register_font();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        draw(&root)?;
        root.present().map_err(|e| e.to_string())?;
    }
    // Axis-aligned rectangles (map cells, frames, colour bars) edge to edge, without the
    // hairline seams anti-aliasing leaves between neighbours.
    Ok(svg.replace("<rect ", "<rect shape-rendering=\"crispEdges\" "))
}

/// The file bytes of a figure drawn as `svg`, in `format` (`dpi` for PNG).
///
/// # Errors
/// An SVG that does not parse, or a failed conversion.
pub fn encode(svg: &str, format: FigureFormat, dpi: u32) -> Result<Vec<u8>, String> {
    let tree = usvg::Tree::from_str(svg, svg_options()).map_err(|e| e.to_string())?;
    match format {
        FigureFormat::Svg => Ok(tree.to_string(&usvg::WriteOptions::default()).into_bytes()),
        FigureFormat::Pdf => svg2pdf::to_pdf(
            &tree,
            svg2pdf::ConversionOptions::default(),
            svg2pdf::PageOptions { dpi: CSS_DPI },
        )
        .map_err(|e| e.to_string()),
        FigureFormat::Png => png_bytes(&tree, dpi),
    }
}

/// `tree` rasterised at `dpi` as an RGB PNG with its resolution recorded.
fn png_bytes(tree: &usvg::Tree, dpi: u32) -> Result<Vec<u8>, String> {
    let k = dpi as f32 / CSS_DPI;
    let size = tree.size();
    let (w, h) = (
        (size.width() * k).round().max(1.0) as u32,
        (size.height() * k).round().max(1.0) as u32,
    );
    let mut pixmap = resvg::tiny_skia::Pixmap::new(w, h)
        .ok_or_else(|| format!("a {w} × {h} pixel image is too large"))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(
        tree,
        resvg::tiny_skia::Transform::from_scale(k, k),
        &mut pixmap.as_mut(),
    );
    // Opaque (white background): premultiplied RGBA is plain RGBA; alpha dropped.
    let rgb: Vec<u8> = pixmap
        .data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    let mut out = Vec::new();
    {
        let mut e = png::Encoder::new(&mut out, w, h);
        e.set_color(png::ColorType::Rgb);
        e.set_depth(png::BitDepth::Eight);
        e.set_compression(png::Compression::Default);
        let per_metre = (f64::from(dpi) / 0.0254).round() as u32;
        e.set_pixel_dims(Some(png::PixelDimensions {
            xppu: per_metre,
            yppu: per_metre,
            unit: png::Unit::Meter,
        }));
        let mut w = e.write_header().map_err(|e| e.to_string())?;
        w.write_image_data(&rgb).map_err(|e| e.to_string())?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(root: &Canvas) -> Result<(), String> {
        root.draw(&PathElement::new(
            [(10, 10), (50, 30)],
            BLACK.stroke_width(2),
        ))
        .map_err(|e| e.to_string())?;
        root.draw(&Text::new("d90 ≤ 5 %", (10, 40), (FAMILY, 12).into_font()))
            .map_err(|e| e.to_string())
    }

    #[test]
    fn every_format_has_its_signature_and_is_deterministic() {
        let svg = draw_svg((96, 48), line).unwrap();
        for f in FigureFormat::ALL {
            let a = encode(&svg, f, 192).unwrap();
            assert_eq!(a, encode(&svg, f, 192).unwrap(), "{f:?}");
            match f {
                // ISO/IEC 15948 §5.2; ISO 32000 §7.5.2.
                FigureFormat::Png => assert_eq!(&a[..8], b"\x89PNG\r\n\x1a\n"),
                FigureFormat::Pdf => assert_eq!(&a[..5], b"%PDF-"),
                FigureFormat::Svg => {
                    let t = String::from_utf8(a).unwrap();
                    assert!(t.starts_with("<svg"), "{t}");
                    // Text as outlines: no <text> element left for a viewer to re-font.
                    assert!(!t.contains("<text"), "{t}");
                }
            }
        }
    }

    #[test]
    fn png_size_and_resolution_follow_the_dpi() {
        let svg = draw_svg((96, 48), line).unwrap();
        let png = encode(&svg, FigureFormat::Png, 300).unwrap();
        let d = png::Decoder::new(std::io::Cursor::new(png));
        let r = d.read_info().unwrap();
        let info = r.info();
        // 1 in × 0.5 in at 300 dpi.
        assert_eq!((info.width, info.height), (300, 150));
        let dims = info.pixel_dims.unwrap();
        assert_eq!(dims.unit, png::Unit::Meter);
        // 300 / 0.0254 = 11 811.02 pixels per metre.
        assert_eq!(dims.xppu, 11811);
        assert_eq!(info.color_type, png::ColorType::Rgb);
    }

    #[test]
    fn pdf_page_is_the_figure_size_in_points() {
        let svg = draw_svg((96, 48), line).unwrap();
        let pdf = encode(&svg, FigureFormat::Pdf, DEFAULT_DPI).unwrap();
        let text = String::from_utf8_lossy(&pdf);
        // 96 × 48 CSS px = 1 in × 0.5 in = 72 pt × 36 pt.
        assert!(text.contains("/MediaBox [0 0 72 36]"), "{text:.600}");
    }
}
