//! Figures: a small description ([`Figure`], [`Panel`], [`Series`]) rendered by plotters to PNG
//! and SVG, both written atomically.
//!
//! Text is drawn with DejaVu Sans compiled into the binary (`assets/fonts/`, through plotters'
//! `ab_glyph` feature), so a machine without system fonts, fontconfig or freetype draws the same
//! figures.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::output::write_atomic;
use super::CliError;

/// How a series is drawn.
#[derive(Clone, Debug)]
pub enum Style {
    /// A solid line.
    Line,
    /// A dashed line.
    Dashed,
    /// Markers only.
    Points,
    /// A translucent band between `lower` (the series' points) and `upper`.
    Band(Vec<f64>),
}

/// One curve of a panel: `(x[k], y[k])`.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label (empty: no legend entry).
    pub label: String,
    /// Colour index into the palette.
    pub color: usize,
    /// Drawing style.
    pub style: Style,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates (the lower edge for a band).
    pub y: Vec<f64>,
}

/// One chart.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    /// Caption.
    pub title: String,
    /// Label of the horizontal axis.
    pub x_label: String,
    /// Label of the vertical axis.
    pub y_label: String,
    /// The curves, drawn in order.
    pub series: Vec<Series>,
}

/// A figure of panels on a grid of `cols` columns.
#[derive(Clone, Debug)]
pub struct Figure {
    /// The panels, row by row.
    pub panels: Vec<Panel>,
    /// Columns of the grid.
    pub cols: usize,
    /// Size of one panel in pixels.
    pub panel_size: (u32, u32),
}

/// The font of every caption, label and legend: DejaVu Sans (license in `assets/fonts/`).
const FONT: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/fonts/DejaVuSans.ttf"
));

/// The family name the panels ask for; plotters' own default labels use it too.
const FAMILY: &str = "sans-serif";

/// Registers [`FONT`] as [`FAMILY`] with plotters, once per process.
fn register_font() -> Result<(), CliError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(CliError::Failure(
            "the embedded font assets/fonts/DejaVuSans.ttf cannot be read as a font".into(),
        ))
    }
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// The finite range of `v` with a 5% margin (a unit range around a constant).
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(lo.abs()) {
        let d = if lo == 0.0 { 1.0 } else { 0.05 * lo.abs() };
        return (lo - d, hi + d);
    }
    let m = 0.05 * (hi - lo);
    (lo - m, hi + m)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (x0, x1) = range(p.series.iter().flat_map(|s| s.x.iter().copied()));
    let (y0, y1) = range(p.series.iter().flat_map(|s| {
        let band = match &s.style {
            Style::Band(u) => u.as_slice(),
            _ => &[],
        };
        s.y.iter().chain(band).copied()
    }));
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FAMILY, 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(75)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    // one notation per axis: positional where the axis's values read well so (a DAF reads
    // 1.600, not 1.600e0), scientific for millimetres in metres and for large forces
    let positional = (0.1..1e4).contains(&y0.abs().max(y1.abs()));
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .y_label_formatter(&|v| {
            if v.abs() <= 1e-9 * (y1 - y0) {
                "0".to_string()
            } else if positional {
                super::fmt::sig(*v)
            } else {
                format!("{v:.3e}")
            }
        })
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    let mut legend = false;
    for s in &p.series {
        let c = color(s.color);
        let pts: Vec<(f64, f64)> =
            s.x.iter()
                .zip(&s.y)
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .map(|(&x, &y)| (x, y))
                .collect();
        let anno = match &s.style {
            Style::Line => chart.draw_series(LineSeries::new(pts, c.stroke_width(2)))?,
            Style::Dashed => {
                chart.draw_series(DashedLineSeries::new(pts, 8, 5, c.stroke_width(2)))?
            }
            Style::Points => {
                chart.draw_series(pts.iter().map(|&(x, y)| Circle::new((x, y), 2, c.filled())))?
            }
            Style::Band(upper) => {
                let mut poly = pts.clone();
                poly.extend(
                    s.x.iter()
                        .zip(upper)
                        .rev()
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .map(|(&x, &y)| (x, y)),
                );
                chart.draw_series(std::iter::once(Polygon::new(poly, c.mix(0.18).filled())))?
            }
        };
        if !s.label.is_empty() {
            legend = true;
            match s.style {
                Style::Band(_) => anno.label(&s.label).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 20, y + 5)], c.mix(0.3).filled())
                }),
                Style::Points => anno
                    .label(&s.label)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 3, c.filled())),
                _ => anno.label(&s.label).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                }),
            };
        }
    }
    if legend {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.5))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &Figure,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let cols = fig.cols.max(1);
    let rows = fig.panels.len().div_ceil(cols).max(1);
    let areas = root.split_evenly((rows, cols));
    for (area, p) in areas.iter().zip(&fig.panels) {
        draw_panel(area, p)?;
    }
    root.present()
}

/// The PNG file of an 8-bit RGB raster (the `png` crate directly: plotters' own encoder would
/// bring in the whole `image` crate, its decoders included, for this one call).
fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, CliError> {
    let fail = |e: png::EncodingError| CliError::Failure(format!("cannot encode a PNG: {e}"));
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(fail)?;
    writer.write_image_data(rgb).map_err(fail)?;
    writer.finish().map_err(fail)?;
    Ok(bytes)
}

impl Figure {
    fn size(&self) -> (u32, u32) {
        let cols = self.cols.max(1);
        let rows = self.panels.len().div_ceil(cols).max(1);
        (
            self.panel_size.0 * cols as u32,
            self.panel_size.1 * rows as u32,
        )
    }

    /// Writes `BASE.png` and `BASE.svg` into `dir`; returns the two file names.
    pub fn write(&self, dir: &Path, base: &str) -> Result<Vec<String>, CliError> {
        register_font()?;
        let size = self.size();
        let png = format!("{base}.png");
        let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
        draw(
            BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area(),
            self,
        )
        .map_err(|e| CliError::Failure(format!("cannot draw {png}: {e}")))?;
        write_atomic(&dir.join(&png), &encode_png(&rgb, size)?)?;
        let mut svg = String::new();
        draw(
            SVGBackend::with_string(&mut svg, size).into_drawing_area(),
            self,
        )
        .map_err(|e| CliError::Failure(format!("cannot draw {base}.svg: {e}")))?;
        let svg_name = format!("{base}.svg");
        write_atomic(&dir.join(&svg_name), svg.as_bytes())?;
        Ok(vec![png, svg_name])
    }
}
