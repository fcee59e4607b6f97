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
//! A heat map's cells do not go through plotters: the figure hands them over as
//! [`CellLayers`] (in plotters' pixel coordinates), which the PNG paints straight into its
//! pixels and SVG and PDF write as paths; the same figure either way.
//!
//! Rendering is deterministic: the same figure gives the same bytes in every format, in
//! every process (the PDF's resource dictionaries sorted: `sorted_resources`).

use std::collections::HashMap;
use std::fmt::Write as _;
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

/// Draws a `size` (CSS pixels) figure with `draw`: plotters' SVG with its runs of disjoint
/// filled rectangles as one path per colour (`coalesce_cells`) and every rectangle drawn
/// without anti-aliasing, and the heat-map cells `draw` handed over as [`CellLayers`].
///
/// # Errors
/// What `draw` returns, or a drawing failure.
pub fn draw_svg<F>(size: (u32, u32), draw: F) -> Result<Drawing, String>
where
    F: FnOnce(&Canvas, &mut CellLayers) -> Result<(), String>,
{
    let mut layers = CellLayers::default();
    let svg = plotters_svg(size, |root| draw(root, &mut layers))?;
    Ok(Drawing {
        svg: crisp_rects(&paint_opacity(&coalesce_cells(&svg))),
        layers: layers.layers,
    })
}

/// The figure as plotters writes it.
fn plotters_svg<F>(size: (u32, u32), draw: F) -> Result<String, String>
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
    Ok(svg)
}

/// One heat-map cell in CSS pixels (plotters' backend coordinates): the upper-left corner,
/// the width and height (≥ 0), and an opaque colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelCell {
    pub x: i32,
    pub y: i32,
    pub w: i32,
    pub h: i32,
    pub rgb: [u8; 3],
}

impl PixelCell {
    /// The cell between two corners in backend coordinates, as plotters draws a
    /// `Rectangle` between them (the corners sorted).
    pub fn between(a: (i32, i32), b: (i32, i32), colour: RGBColor) -> Self {
        Self {
            x: a.0.min(b.0),
            y: a.1.min(b.1),
            w: a.0.abs_diff(b.0) as i32,
            h: a.1.abs_diff(b.1) as i32,
            rgb: [colour.0, colour.1, colour.2],
        }
    }

    fn rect(&self) -> [i64; 4] {
        [self.x, self.y, self.w, self.h].map(i64::from)
    }
}

/// **Cell layers**: a heat map's thousands of cells, handed to the renderer instead of
/// drawn through plotters. As SVG elements (plotters' text, parsed back by usvg, one path
/// per colour filled by resvg) a difference map's 18 000 cells were two thirds of its
/// drawing time; here each layer leaves a marker in the SVG (a zero-size rectangle of a
/// reserved colour, which draws nothing) where its cells belong in the painting order, and
///
/// - the PNG is painted in segments: the SVG up to a marker, then that layer's cells
///   filled straight into the pixels (the same paths, the same non-anti-aliased fill resvg
///   gives a `crispEdges` path), then the SVG up to the next marker, and so on;
/// - SVG and PDF get the cells as the paths `coalesce_cells` would have made of plotters'
///   rectangles, written in place of the marker ([`Drawing::svg`]).
///
/// Either way the figure is the one plotters would have drawn, pixel for pixel and byte
/// for byte (tested against drawing the same cells as plotters rectangles).
#[derive(Debug, Default)]
pub struct CellLayers {
    layers: Vec<Vec<PixelCell>>,
    /// Draw the cells as plotters rectangles instead (the reference the layers are
    /// tested against).
    as_rectangles: bool,
}

/// Green and blue of the markers' reserved colour; red is the layer's index.
const MARKER_GB: &str = "7ED1";

impl CellLayers {
    /// Puts `cells` at this point of the drawing (a marker drawn on `area`, any area of the
    /// figure's canvas).
    ///
    /// # Errors
    /// A drawing failure, or more than 256 layers in one figure.
    pub fn push(&mut self, area: &Canvas, cells: Vec<PixelCell>) -> Result<(), String> {
        if self.as_rectangles {
            let (bx, by) = area.get_base_pixel();
            for c in &cells {
                let [r, g, b] = c.rgb;
                let (x, y) = (c.x - bx, c.y - by);
                area.draw(&Rectangle::new(
                    [(x, y), (x + c.w, y + c.h)],
                    RGBColor(r, g, b).filled(),
                ))
                .map_err(|e| e.to_string())?;
            }
            return Ok(());
        }
        let i = u8::try_from(self.layers.len()).map_err(|_| "more than 256 cell layers")?;
        area.draw(&Rectangle::new(
            [(0, 0), (0, 0)],
            RGBColor(i, 0x7E, 0xD1).filled(),
        ))
        .map_err(|e| e.to_string())?;
        self.layers.push(cells);
        Ok(())
    }
}

/// `draw` as plotters alone draws it, every cell layer as plotters rectangles: the SVG the
/// layers must reproduce ([`Drawing::svg`], and the PNG its pixels).
#[cfg(test)]
pub(super) fn draw_svg_as_rectangles<F>(size: (u32, u32), draw: F) -> Result<String, String>
where
    F: FnOnce(&Canvas, &mut CellLayers) -> Result<(), String>,
{
    let mut layers = CellLayers {
        as_rectangles: true,
        ..CellLayers::default()
    };
    let svg = plotters_svg(size, |root| draw(root, &mut layers))?;
    Ok(crisp_rects(&paint_opacity(&coalesce_cells(&svg))))
}

/// The layer index of a marker line of [`CellLayers::push`].
fn marker(line: &str) -> Option<usize> {
    let rest = line.strip_prefix("<rect ")?;
    let (_, tail) = rest.split_once(" width=\"0\" height=\"0\" opacity=\"1\" fill=\"#")?;
    let hex = tail.strip_suffix(&format!("{MARKER_GB}\" stroke=\"none\"/>"))?;
    (hex.len() == 2)
        .then(|| usize::from_str_radix(hex, 16).ok())
        .flatten()
}

/// A drawn figure: its SVG (with a marker per cell layer) and the layers' cells.
#[derive(Debug)]
pub struct Drawing {
    svg: String,
    layers: Vec<Vec<PixelCell>>,
}

impl Drawing {
    /// The whole figure as SVG text: every layer's cells written as paths in place of its
    /// marker.
    pub fn svg(&self) -> String {
        let mut out = String::with_capacity(self.svg.len());
        for line in self.svg.split_inclusive('\n') {
            match marker(line.trim_end_matches('\n')).and_then(|i| self.layers.get(i)) {
                Some(cells) => write_layer(cells, &mut out),
                None => out.push_str(line),
            }
        }
        out
    }

    /// The file bytes of the figure in `format` (`dpi` for PNG).
    ///
    /// # Errors
    /// An SVG that does not parse, or a failed conversion.
    pub fn encode(&self, format: FigureFormat, dpi: u32) -> Result<Vec<u8>, String> {
        match format {
            FigureFormat::Png if !self.layers.is_empty() => self.layered_png(dpi),
            _ => encode(&self.svg(), format, dpi),
        }
    }

    /// The PNG painted in segments (see [`CellLayers`]): each segment of the SVG between
    /// markers a document of its own (the `<svg>` line, its elements, `</svg>`).
    fn layered_png(&self, dpi: u32) -> Result<Vec<u8>, String> {
        let lines: Vec<&str> = self.svg.split_inclusive('\n').collect();
        let close = lines.iter().rposition(|l| l.trim_end() == "</svg>");
        // A segment is a document of its own: one that could refer to another's definitions
        // (plotters writes none) is painted whole instead, the cells as paths.
        let self_contained = !self.svg.contains("<defs") && !self.svg.contains("url(#");
        let (Some(close), Some(header), true) = (
            close,
            lines.first().filter(|l| l.starts_with("<svg")),
            self_contained,
        ) else {
            return encode(&self.svg(), FigureFormat::Png, dpi);
        };
        let mut segments: Vec<(String, Option<&[PixelCell]>)> = Vec::new();
        let mut doc = header.to_string();
        for line in &lines[1..close] {
            match marker(line.trim_end_matches('\n')).and_then(|i| self.layers.get(i)) {
                Some(cells) => {
                    doc.push_str("</svg>\n");
                    segments.push((std::mem::replace(&mut doc, header.to_string()), Some(cells)));
                }
                None => doc.push_str(line),
            }
        }
        doc.push_str("</svg>\n");
        segments.push((doc, None));
        let trees = segments
            .iter()
            .map(|(doc, _)| usvg::Tree::from_str(doc, svg_options()).map_err(|e| e.to_string()))
            .collect::<Result<Vec<_>, String>>()?;
        let k = dpi as f32 / CSS_DPI;
        let mut pixmap = blank_pixmap(&trees[0], k)?;
        let transform = resvg::tiny_skia::Transform::from_scale(k, k);
        for (tree, (_, cells)) in trees.iter().zip(&segments) {
            resvg::render(tree, transform, &mut pixmap.as_mut());
            if let Some(cells) = cells {
                fill_cells(&mut pixmap, cells, transform);
            }
        }
        png_of(&pixmap, dpi)
    }
}

/// `cells` as `coalesce_cells` writes a run of plotters' rectangles (after `crisp_rects`):
/// each run that shares no pixel as one path per colour, a run of one as its rectangle.
fn write_layer(cells: &[PixelCell], out: &mut String) {
    let paints: HashMap<[u8; 3], String> = cells
        .iter()
        .map(|c| {
            let [r, g, b] = c.rgb;
            (
                c.rgb,
                format!("opacity=\"1\" fill=\"#{r:02X}{g:02X}{b:02X}\""),
            )
        })
        .collect();
    let cells: Vec<Cell> = cells
        .iter()
        .map(|c| {
            let [x, y, w, h] = c.rect();
            Cell {
                x,
                y,
                w,
                h,
                paint: &paints[&c.rgb],
            }
        })
        .collect();
    let mut i = 0;
    while i < cells.len() {
        let run = disjoint_prefix(&cells[i..], |c| [c.x, c.y, c.w, c.h]).max(1);
        if run == 1 {
            let c = &cells[i];
            let _ = writeln!(
                out,
                "<rect shape-rendering=\"crispEdges\" x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" {} stroke=\"none\"/>",
                c.x, c.y, c.w, c.h, c.paint
            );
        } else {
            write_paths(&cells[i..i + run], out);
        }
        i += run;
    }
}

/// `cells` filled into `pixmap` as resvg fills the paths [`write_layer`] writes: per run
/// that shares no pixel, one path per colour in the order the colours first appear, the
/// non-zero rule, no anti-aliasing (`crispEdges`).
fn fill_cells(
    pixmap: &mut resvg::tiny_skia::Pixmap,
    cells: &[PixelCell],
    transform: resvg::tiny_skia::Transform,
) {
    use resvg::tiny_skia::{FillRule, Paint, PathBuilder};
    let mut i = 0;
    while i < cells.len() {
        let run = disjoint_prefix(&cells[i..], PixelCell::rect).max(1);
        let mut paths: Vec<([u8; 3], PathBuilder)> = Vec::new();
        let mut index: HashMap<[u8; 3], usize> = HashMap::new();
        for c in &cells[i..i + run] {
            let k = *index.entry(c.rgb).or_insert_with(|| {
                paths.push((c.rgb, PathBuilder::new()));
                paths.len() - 1
            });
            if c.w > 0 && c.h > 0 {
                let pb = &mut paths[k].1;
                let (x, y, w, h) = (c.x as f32, c.y as f32, c.w as f32, c.h as f32);
                pb.move_to(x, y);
                pb.line_to(x + w, y);
                pb.line_to(x + w, y + h);
                pb.line_to(x, y + h);
                pb.close();
            }
        }
        for ([r, g, b], pb) in paths {
            if let Some(path) = pb.finish() {
                let mut paint = Paint::default();
                paint.set_color_rgba8(r, g, b, 255);
                paint.anti_alias = false;
                pixmap.fill_path(&path, &paint, FillRule::Winding, transform, None);
            }
        }
        i += run;
    }
}

/// Axis-aligned rectangles (map cells, frames, colour bars) edge to edge, without the
/// hairline seams anti-aliasing leaves between neighbours.
fn crisp_rects(svg: &str) -> String {
    svg.replace("<rect ", "<rect shape-rendering=\"crispEdges\" ")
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
        .map(sorted_resources)
        .map_err(|e| e.to_string()),
        FigureFormat::Png => png_bytes(&tree, dpi),
    }
}

/// `pdf` (as svg2pdf writes it) with the entries of every resource dictionary in name
/// order.
///
/// svg2pdf keeps a page's resources in a hash map and lists them in its iteration order,
/// which changes from one conversion to the next (std's hasher is seeded per map): the same
/// figure gave other bytes each time, though the same document. The entries are lines of
/// their own (`/gs12 19 0 R`, by pdf-writer) between `/ExtGState <<` (or `/XObject`, …)
/// and `>>`, outside every stream; sorting them keeps the dictionary's length, so every
/// offset of the cross-reference table still holds.
fn sorted_resources(mut pdf: Vec<u8>) -> Vec<u8> {
    const DICTS: [&[u8]; 6] = [
        b"/ExtGState <<\n",
        b"/XObject <<\n",
        b"/Pattern <<\n",
        b"/Shading <<\n",
        b"/Font <<\n",
        b"/ColorSpace <<\n",
    ];
    let find = |hay: &[u8], needle: &[u8]| hay.windows(needle.len()).position(|w| w == needle);
    // Byte ranges of the streams' data (binary: never searched).
    let mut streams = Vec::new();
    let mut at = 0;
    while let Some(k) = find(&pdf[at..], b">>\nstream\n") {
        let start = at + k + 10;
        let end = find(&pdf[start..], b"\nendstream").map_or(pdf.len(), |e| start + e);
        streams.push(start..end);
        at = end;
    }
    let mut at = 0;
    while at < pdf.len() {
        let next = DICTS
            .iter()
            .filter_map(|d| find(&pdf[at..], d).map(|k| (at + k, d.len())))
            .min();
        let Some((k, len)) = next else { break };
        at = k + len;
        if let Some(s) = streams.iter().find(|s| s.contains(&k)) {
            at = s.end;
            continue;
        }
        // The entry lines up to the closing `>>`.
        let body = at;
        let mut lines: Vec<&[u8]> = Vec::new();
        let mut end = body;
        for line in pdf[body..].split(|&b| b == b'\n') {
            let t = line.trim_ascii();
            if t == b">>" || !(t.starts_with(b"/") && t.ends_with(b" 0 R")) {
                break;
            }
            lines.push(line);
            end += line.len() + 1;
        }
        let key = |l: &&[u8]| {
            let name = l
                .trim_ascii()
                .split(|&b| b == b' ')
                .next()
                .unwrap_or_default();
            let digits = name.iter().rev().take_while(|b| b.is_ascii_digit()).count();
            let (stem, number) = name.split_at(name.len() - digits);
            let n: u64 = std::str::from_utf8(number)
                .ok()
                .and_then(|d| d.parse().ok())
                .unwrap_or(0);
            (stem.to_vec(), n, l.to_vec())
        };
        let mut sorted = lines.clone();
        sorted.sort_by_cached_key(key);
        let joined: Vec<u8> = sorted
            .iter()
            .flat_map(|l| l.iter().chain(b"\n"))
            .copied()
            .collect();
        debug_assert_eq!(joined.len(), end - body);
        pdf[body..end].copy_from_slice(&joined);
        at = end;
    }
    pdf
}

/// `tree` rasterised at `dpi` as an RGB PNG with its resolution recorded.
fn png_bytes(tree: &usvg::Tree, dpi: u32) -> Result<Vec<u8>, String> {
    let k = dpi as f32 / CSS_DPI;
    let mut pixmap = blank_pixmap(tree, k)?;
    resvg::render(
        tree,
        resvg::tiny_skia::Transform::from_scale(k, k),
        &mut pixmap.as_mut(),
    );
    png_of(&pixmap, dpi)
}

/// A white pixmap of `tree`'s size at `k` device pixels per CSS pixel.
fn blank_pixmap(tree: &usvg::Tree, k: f32) -> Result<resvg::tiny_skia::Pixmap, String> {
    let size = tree.size();
    let (w, h) = (
        (size.width() * k).round().max(1.0) as u32,
        (size.height() * k).round().max(1.0) as u32,
    );
    let mut pixmap = resvg::tiny_skia::Pixmap::new(w, h)
        .ok_or_else(|| format!("a {w} × {h} pixel image is too large"))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    Ok(pixmap)
}

/// An opaque `pixmap` as an RGB PNG recording `dpi`.
fn png_of(pixmap: &resvg::tiny_skia::Pixmap, dpi: u32) -> Result<Vec<u8>, String> {
    let (w, h) = (pixmap.width(), pixmap.height());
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
        // Each row predicted by the one above: a plot's flat areas and vertical edges repeat
        // row to row. On bowe2015's 9 figures 0.89× the bytes of the Sub filter, the same
        // time (BENCHMARKS.md, "PNG encoding").
        e.set_filter(png::FilterType::Up);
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

/// `svg` with the element opacity of each translucent shape that is only stroked or only
/// filled moved onto that paint (`stroke-opacity` / `fill-opacity`).
///
/// plotters writes a colour's alpha as the element's `opacity`, and an element with
/// opacity < 1 is a group to a renderer: resvg draws it into a layer of its own and
/// composites that (the figures' dashed grids and confidence bands: ≈ 90 layers in a POD
/// figure; 0.82× the time of `driveby plot` on bowe2015). For a shape with one paint the
/// two are the same picture (a stroke or a fill covers each pixel once, whatever the path's
/// self-overlap), so the shape is painted straight onto the canvas instead: at 150 and 300
/// dpi the pixels agree to 3 levels of 255, the rounding of the blend (tested). Below about
/// 100 dpi a 1-pixel stroke is a hairline, which tiny-skia blends segment by segment, so a
/// join of a translucent hairline is a little darker than its layer would have made it.
/// Text, and shapes both filled and stroked, keep their `opacity`.
fn paint_opacity(svg: &str) -> String {
    const SHAPES: [&str; 6] = [
        "<line ",
        "<polyline ",
        "<polygon ",
        "<rect ",
        "<circle ",
        "<path ",
    ];
    let mut out = String::with_capacity(svg.len());
    for line in svg.split_inclusive('\n') {
        let translucent = line
            .split_once(" opacity=\"")
            .and_then(|(_, rest)| rest.split_once('"'))
            .and_then(|(v, _)| v.parse::<f64>().ok())
            .is_some_and(|v| v < 1.0);
        let shape = SHAPES.iter().any(|t| line.starts_with(t));
        let stroked = line.contains(" stroke=\"") && !line.contains(" stroke=\"none\"");
        let filled = !line.starts_with("<line ") && !line.contains(" fill=\"none\"");
        let paint = match (translucent && shape, stroked, filled) {
            (true, true, false) => Some(" stroke-opacity=\""),
            (true, false, true) => Some(" fill-opacity=\""),
            _ => None,
        };
        match paint {
            Some(p) => out.push_str(&line.replacen(" opacity=\"", p, 1)),
            None => out.push_str(line),
        }
    }
    out
}

/// One filled, stroke-less `<rect>` line as plotters writes it:
/// `<rect x="X" y="Y" width="W" height="H" opacity="O" fill="#RRGGBB" stroke="none"/>`.
#[derive(Debug, Clone, Copy)]
struct Cell<'a> {
    x: i64,
    y: i64,
    w: i64,
    h: i64,
    /// `opacity="…" fill="…"`, verbatim: cells with the same paint share one path.
    paint: &'a str,
}

fn parse_cell(line: &str) -> Option<Cell<'_>> {
    if marker(line).is_some() {
        return None;
    }
    let rest = line.strip_prefix("<rect x=\"")?;
    let (x, rest) = rest.split_once("\" y=\"")?;
    let (y, rest) = rest.split_once("\" width=\"")?;
    let (w, rest) = rest.split_once("\" height=\"")?;
    let (h, rest) = rest.split_once("\" ")?;
    let paint = rest.strip_suffix(" stroke=\"none\"/>")?;
    if !paint.starts_with("opacity=\"") || paint.contains("fill=\"none\"") {
        return None;
    }
    let (x, y, w, h) = (
        x.parse().ok()?,
        y.parse().ok()?,
        w.parse().ok()?,
        h.parse().ok()?,
    );
    (w >= 0 && h >= 0).then_some(Cell { x, y, w, h, paint })
}

/// Bounding boxes above this many pixels are not checked for overlap (left as they are).
const MAX_CHECKED_PIXELS: i64 = 1 << 24;

/// How many of the first `cells` share no pixel with one another (zero-area cells share
/// none): the length of the run that can be painted in any order.
fn disjoint_prefix<C>(cells: &[C], rect: impl Fn(&C) -> [i64; 4]) -> usize {
    let x0 = cells.iter().map(|c| rect(c)[0]).min().unwrap_or(0);
    let y0 = cells.iter().map(|c| rect(c)[1]).min().unwrap_or(0);
    let x1 = cells
        .iter()
        .map(|c| rect(c)[0] + rect(c)[2])
        .max()
        .unwrap_or(0);
    let y1 = cells
        .iter()
        .map(|c| rect(c)[1] + rect(c)[3])
        .max()
        .unwrap_or(0);
    let (bw, bh) = (x1 - x0, y1 - y0);
    if bw.saturating_mul(bh) > MAX_CHECKED_PIXELS {
        return cells.len().min(1);
    }
    let mut seen = vec![false; (bw * bh) as usize];
    for (k, c) in cells.iter().enumerate() {
        let [x, y, w, h] = rect(c);
        let rows = (y - y0..y - y0 + h).map(|y| (y * bw + x - x0) as usize);
        if rows
            .clone()
            .any(|r| seen[r..r + w as usize].contains(&true))
        {
            return k;
        }
        for r in rows {
            seen[r..r + w as usize].fill(true);
        }
    }
    cells.len()
}

/// `svg` with every run of consecutive filled rectangles (plotters' lines, [`Cell`]) that
/// share no pixel redrawn as one `<path>` per paint, in the order the paints first appear.
///
/// A difference map is ≈ 18 000 cells: as 18 000 elements, building, parsing and
/// converting them was most of the figure's cost. Cells that share no pixel can be painted
/// in any order, and a path of rectangle sub-paths (non-zero rule, no anti-aliasing:
/// `crispEdges`) covers exactly the pixels the rectangles cover, so the picture is the same
/// pixel for pixel (tested; a study's PNGs are the same bytes). Where a cell overlaps an
/// earlier one of its run, the run is cut there (painting order then matters).
fn coalesce_cells(svg: &str) -> String {
    let lines: Vec<&str> = svg.split_inclusive('\n').collect();
    let mut out = String::with_capacity(svg.len());
    let mut i = 0;
    while i < lines.len() {
        let cells: Vec<Cell> = lines[i..]
            .iter()
            .map_while(|l| parse_cell(l.trim_end_matches('\n')))
            .collect();
        let run = disjoint_prefix(&cells, |c| [c.x, c.y, c.w, c.h]);
        if run < 2 {
            out.push_str(lines[i]);
            i += 1;
            continue;
        }
        write_paths(&cells[..run], &mut out);
        i += run;
    }
    out
}

/// `cells`, which share no pixel, as one `crispEdges` path per paint, in the order the
/// paints first appear.
fn write_paths(cells: &[Cell], out: &mut String) {
    let mut paths: Vec<(&str, String)> = Vec::new();
    let mut index: HashMap<&str, usize> = HashMap::new();
    for c in cells {
        let k = *index.entry(c.paint).or_insert_with(|| {
            paths.push((c.paint, String::new()));
            paths.len() - 1
        });
        let d = &mut paths[k].1;
        let _ = write!(d, "M{} {}h{}v{}h{}z", c.x, c.y, c.w, c.h, -c.w);
    }
    for (paint, d) in paths {
        let _ = writeln!(
            out,
            "<path d=\"{d}\" {paint} stroke=\"none\" shape-rendering=\"crispEdges\"/>"
        );
    }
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

    /// RGB pixels of a PNG.
    fn pixels(png: &[u8]) -> Vec<u8> {
        let mut r = png::Decoder::new(std::io::Cursor::new(png))
            .read_info()
            .unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        buf
    }

    /// A map of `nx × ny` cells in four colours on uneven pixel edges, then an overlapping
    /// pair (order matters there) and a line over the map.
    fn cells(root: &Canvas, nx: usize, ny: usize) -> Result<(), String> {
        let colours = [RED, BLUE, GREEN, RGBColor(200, 120, 10)];
        let edge = |k: usize| (k * 37 / 10) as i32 + 3;
        for j in 0..ny {
            for i in 0..nx {
                let c = colours[(i * i + 3 * j) % 4];
                root.draw(&Rectangle::new(
                    [(edge(i), edge(j)), (edge(i + 1), edge(j + 1))],
                    c.filled(),
                ))
                .map_err(|e| e.to_string())?;
            }
        }
        root.draw(&Rectangle::new([(5, 5), (30, 30)], BLACK.filled()))
            .map_err(|e| e.to_string())?;
        root.draw(&Rectangle::new([(20, 20), (40, 40)], CYAN.filled()))
            .map_err(|e| e.to_string())?;
        root.draw(&PathElement::new([(0, 0), (90, 70)], BLACK.stroke_width(2)))
            .map_err(|e| e.to_string())
    }

    #[test]
    fn coalesced_cells_paint_the_same_pixels_as_the_rectangles() {
        let raw = plotters_svg((96, 80), |r| cells(r, 20, 15)).unwrap();
        let fast = draw_svg((96, 80), |r, _| cells(r, 20, 15)).unwrap().svg();
        // One path per colour for the 300 map cells; the background (before them) and the
        // overlapping pair (after them) stay rectangles.
        assert_eq!(raw.matches("<rect ").count(), 1 + 300 + 2);
        assert_eq!(fast.matches("<path ").count(), 4, "{fast:.2000}");
        assert_eq!(fast.matches("<rect ").count(), 1 + 2);
        for dpi in [96, 150, 300] {
            let plain = encode(&crisp_rects(&raw), FigureFormat::Png, dpi).unwrap();
            let png = encode(&fast, FigureFormat::Png, dpi).unwrap();
            assert_eq!(pixels(&png), pixels(&plain), "dpi {dpi}");
        }
        // The cyan square is painted over the black one, as drawn.
        let p = pixels(&encode(&fast, FigureFormat::Png, 96).unwrap());
        let at = |x: usize, y: usize| &p[3 * (y * 96 + x)..3 * (y * 96 + x) + 3];
        assert_eq!(at(25, 25), &[0, 255, 255]);
        assert_eq!(at(10, 10), &[0, 0, 0]);
    }

    /// A filled square, then a layer of `nx × ny` cells in four colours on uneven pixel
    /// edges (some of zero width), a line over them, a second layer of two overlapping
    /// cells (order matters there) and text.
    fn layered(root: &Canvas, layers: &mut CellLayers, nx: usize, ny: usize) -> Result<(), String> {
        let e = |r: Result<(), DrawingAreaErrorKind<_>>| r.map_err(|e| e.to_string());
        e(root.draw(&Rectangle::new([(1, 1), (12, 12)], BLUE.filled())))?;
        let colours = [[255, 0, 0], [0, 0, 255], [0, 128, 0], [200, 120, 10]];
        let edge = |k: usize| (k * 37 / 10) as i32 + 3;
        let flat = |k: usize| (k * 7 / 10) as i32 + 3;
        let mut cells = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                cells.push(PixelCell::between(
                    (edge(i), flat(j) + edge(j)),
                    (edge(i + 1), flat(j + 1) + edge(j + 1)),
                    {
                        let [r, g, b] = colours[(i * i + 3 * j) % 4];
                        RGBColor(r, g, b)
                    },
                ));
            }
        }
        layers.push(root, cells)?;
        e(root.draw(&PathElement::new([(0, 0), (90, 70)], BLACK.stroke_width(2))))?;
        let cell = |x, y, w, h, rgb| PixelCell { x, y, w, h, rgb };
        layers.push(
            root,
            vec![
                cell(5, 5, 25, 25, [0, 0, 0]),
                cell(20, 20, 20, 20, [0, 255, 255]),
            ],
        )?;
        e(root.draw(&Text::new("ΔW", (60, 80), (FAMILY, 12).into_font())))
    }

    #[test]
    fn cell_layers_give_the_figure_plotters_rectangles_give() {
        let size = (96, 110);
        let draw = |r: &Canvas, l: &mut CellLayers| layered(r, l, 20, 15);
        let drawing = draw_svg(size, draw).unwrap();
        let reference = draw_svg_as_rectangles(size, draw).unwrap();
        // The reference has the 300 map cells as paths, the two overlapping ones and the
        // square as rectangles; the layers write the same SVG in place of their markers.
        assert_eq!(reference.matches("<path ").count(), 4, "{reference:.3000}");
        assert_eq!(drawing.svg(), reference);
        assert!(!drawing.svg().contains(MARKER_GB), "no marker left");
        // The drawing's own SVG holds markers instead of the cells.
        assert_eq!(drawing.svg.matches(MARKER_GB).count(), 2);
        assert_eq!(drawing.svg.matches("<path ").count(), 0);
        for dpi in [24, 72, 96, 150, 300] {
            let png = drawing.encode(FigureFormat::Png, dpi).unwrap();
            let plain = encode(&reference, FigureFormat::Png, dpi).unwrap();
            assert_eq!(pixels(&png), pixels(&plain), "dpi {dpi}");
        }
        // The cyan cell is painted over the black one, and the line over the map.
        let p = pixels(&drawing.encode(FigureFormat::Png, 96).unwrap());
        let at = |x: usize, y: usize| &p[3 * (y * 96 + x)..3 * (y * 96 + x) + 3];
        assert_eq!(at(25, 25), &[0, 255, 255]);
        assert_eq!(at(10, 10), &[0, 0, 0]);
        assert_eq!(at(45, 35), &[0, 0, 0], "the line crosses the map");
        // The vector formats are drawn from the same SVG.
        let svg = drawing.encode(FigureFormat::Svg, 150).unwrap();
        assert_eq!(svg, encode(&reference, FigureFormat::Svg, 150).unwrap());
        // With definitions a later segment could refer to, the figure is painted whole.
        let (head, body) = drawing.svg.split_once('\n').unwrap();
        let with_defs = Drawing {
            svg: format!("{head}\n<defs></defs>\n{body}"),
            layers: drawing.layers.clone(),
        };
        let (rh, rb) = reference.split_once('\n').unwrap();
        let plain = encode(
            &format!("{rh}\n<defs></defs>\n{rb}"),
            FigureFormat::Png,
            150,
        );
        assert_eq!(
            pixels(&with_defs.encode(FigureFormat::Png, 150).unwrap()),
            pixels(&plain.unwrap())
        );
    }

    /// Translucent shapes of one paint: a self-crossing polyline, a band, a dashed grid
    /// line, outlined and filled rectangles and circles, and text; then an opaque line.
    fn translucent(root: &Canvas) -> Result<(), String> {
        let e = |r: Result<(), DrawingAreaErrorKind<_>>| r.map_err(|e| e.to_string());
        let blue = RGBColor(30, 90, 200);
        e(root.draw(&PathElement::new(
            [(5, 5), (90, 60), (90, 5), (5, 60)],
            blue.mix(0.6).stroke_width(7),
        )))?;
        e(root.draw(&Polygon::new(
            [(10, 70), (80, 40), (85, 90)],
            RED.mix(0.18).filled(),
        )))?;
        e(root.draw(&Rectangle::new(
            [(20, 20), (60, 80)],
            GREEN.mix(0.12).filled(),
        )))?;
        e(root.draw(&Rectangle::new(
            [(30, 10), (70, 50)],
            BLACK.mix(0.5).stroke_width(3),
        )))?;
        e(root.draw(&Circle::new((50, 50), 20, blue.mix(0.4).filled())))?;
        e(root.draw(&Circle::new((40, 40), 15, RED.mix(0.7).stroke_width(4))))?;
        e(root.draw(&PathElement::new([(0, 45), (96, 45)], BLACK.mix(0.3))))?;
        e(root.draw(&Text::new(
            "POD 90 %",
            (8, 75),
            (FAMILY, 14).into_font().color(&BLACK.mix(0.6)),
        )))?;
        e(root.draw(&PathElement::new(
            [(0, 92), (96, 92)],
            BLACK.stroke_width(2),
        )))
    }

    #[test]
    fn translucent_shapes_of_one_paint_are_painted_without_layers_and_look_the_same() {
        let raw = plotters_svg((96, 96), translucent).unwrap();
        let fast = paint_opacity(&raw);
        // Every translucent shape lost its element opacity; the text kept it.
        let element_opacity = |svg: &str, tag: &str| {
            svg.lines()
                .filter(|l| l.starts_with(tag) && !l.contains(" opacity=\"1\""))
                .filter(|l| l.contains(" opacity=\""))
                .count()
        };
        for tag in ["<polyline ", "<polygon ", "<rect ", "<circle ", "<line "] {
            assert_eq!(element_opacity(&fast, tag), 0, "{tag}: {fast}");
        }
        assert_eq!(element_opacity(&fast, "<text "), 1, "{fast}");
        assert_eq!(fast.matches(" stroke-opacity=\"").count(), 4, "{fast}");
        assert_eq!(fast.matches(" fill-opacity=\"").count(), 3, "{fast}");
        // usvg makes a layer of each element with opacity < 1: only the text's is left.
        let groups = |svg: &str| {
            let tree = usvg::Tree::from_str(svg, svg_options()).unwrap();
            tree.to_string(&usvg::WriteOptions::default())
                .matches("<g opacity=")
                .count()
        };
        assert!(groups(&raw) >= 8, "{raw}");
        assert_eq!(groups(&fast), 1);
        // The same picture to the rounding of the blend.
        for dpi in [150, 300] {
            let a = pixels(&encode(&raw, FigureFormat::Png, dpi).unwrap());
            let b = pixels(&encode(&fast, FigureFormat::Png, dpi).unwrap());
            assert_eq!(a.len(), b.len());
            let worst = a.iter().zip(&b).map(|(x, y)| x.abs_diff(*y)).max().unwrap();
            assert!(worst <= 3, "dpi {dpi}: a channel differs by {worst}");
            // The translucency is there: the band's centroid (under the square and the
            // disc too) is neither the page nor any one paint.
            let (w, at) = (dpi as usize, |css: usize| css * dpi as usize / 96);
            let k = 3 * (at(67) * w + at(58));
            assert!(![[255, 255, 255], [255, 0, 0]].contains(&[b[k], b[k + 1], b[k + 2]]));
        }
    }

    #[test]
    fn a_run_is_cut_where_a_cell_overlaps_an_earlier_one() {
        let c = |x, y, w, h| Cell {
            x,
            y,
            w,
            h,
            paint: "opacity=\"1\" fill=\"#000000\"",
        };
        let run = [
            c(0, 0, 2, 2),
            c(2, 0, 2, 2),
            c(0, 2, 0, 9),
            c(3, 1, 2, 2),
            c(9, 9, 1, 1),
        ];
        assert_eq!(disjoint_prefix(&run, |c| [c.x, c.y, c.w, c.h]), 3);
        assert_eq!(disjoint_prefix(&run[3..], |c| [c.x, c.y, c.w, c.h]), 2);
        assert_eq!(disjoint_prefix(&[], |c: &Cell| [c.x, c.y, c.w, c.h]), 0);
        let line = r##"<rect x="3" y="-4" width="5" height="6" opacity="0.5" fill="#0A0B0C" stroke="none"/>"##;
        let cell = parse_cell(line).unwrap();
        assert_eq!((cell.x, cell.y, cell.w, cell.h), (3, -4, 5, 6));
        assert_eq!(cell.paint, r##"opacity="0.5" fill="#0A0B0C""##);
        // Outlines are not cells.
        let frame = r##"<rect x="3" y="4" width="5" height="6" opacity="1" fill="none" stroke="#000000"/>"##;
        assert!(parse_cell(frame).is_none());
    }

    #[test]
    fn every_format_has_its_signature_and_is_deterministic() {
        let svg = draw_svg((96, 48), |r, _| line(r)).unwrap().svg();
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

    /// svg2pdf lists a page's resources in hash-map order (a new order per conversion):
    /// eight translucent shapes give eight graphics states, and two conversions of the
    /// figure must still be the same bytes.
    #[test]
    fn pdf_of_translucent_shapes_is_the_same_bytes_every_time() {
        let svg = draw_svg((96, 96), |r, _| translucent(r)).unwrap().svg();
        let first = encode(&svg, FigureFormat::Pdf, 150).unwrap();
        let text = String::from_utf8_lossy(&first);
        assert!(
            text.matches("/Type /ExtGState").count() >= 7,
            "{text:.2000}"
        );
        for k in 0..4 {
            let again = encode(&svg, FigureFormat::Pdf, 150).unwrap();
            assert!(again == first, "conversion {k} gave other bytes");
        }
        // The dictionary lists its states in name order.
        let names: Vec<u32> = text
            .lines()
            .filter_map(|l| l.trim().strip_prefix("/gs"))
            .filter_map(|l| l.split_once(' ').and_then(|(n, _)| n.parse().ok()))
            .collect();
        assert!(names.len() >= 7 && names.is_sorted(), "{names:?}");
        // Every offset of the cross-reference table still points at its object.
        let tail = |from: usize| String::from_utf8_lossy(&first[from..]).into_owned();
        let at = first
            .windows(10)
            .rposition(|w| w == b"startxref\n")
            .unwrap();
        let xref: usize = tail(at + 10).lines().next().unwrap().parse().unwrap();
        let table = tail(xref);
        let mut rows = table.lines().skip(1);
        let (start, count) = rows.next().unwrap().split_once(' ').unwrap();
        let (start, count): (usize, usize) = (start.parse().unwrap(), count.parse().unwrap());
        let mut objects = 0;
        for (k, row) in rows.take(count).enumerate() {
            let f: Vec<&str> = row.split_whitespace().collect();
            if f[2] == "n" {
                let offset: usize = f[0].parse().unwrap();
                let obj = format!("{} 0 obj", start + k);
                assert!(first[offset..].starts_with(obj.as_bytes()), "{obj}");
                objects += 1;
            }
        }
        assert!(objects >= 8, "{objects} objects");
    }

    #[test]
    fn png_size_and_resolution_follow_the_dpi() {
        let svg = draw_svg((96, 48), |r, _| line(r)).unwrap().svg();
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
        let svg = draw_svg((96, 48), |r, _| line(r)).unwrap().svg();
        let pdf = encode(&svg, FigureFormat::Pdf, DEFAULT_DPI).unwrap();
        let text = String::from_utf8_lossy(&pdf);
        // 96 × 48 CSS px = 1 in × 0.5 in = 72 pt × 36 pt.
        assert!(text.contains("/MediaBox [0 0 72 36]"), "{text:.600}");
    }
}
