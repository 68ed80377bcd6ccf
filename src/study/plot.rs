//! The figures of the studies, drawn with `plotters` into bytes (the edge
//! writes the file): a metric against one parameter, a metric over two (a
//! colour map, the best point marked), percentile bands of a curve against
//! frequency, and a Taguchi study's main effects. Each figure is drawn by
//! one piece of code, generic over the backend: SVG (text as `<text>`) or
//! PNG (plotters' bitmap backend, text rasterised from the font embedded
//! by [`crate::font`], encoded by the `png` crate). This module owns the
//! drawing; it must not compute metrics or touch files.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::error::Error;

/// The whole figure, or a panel of it, on backend `DB`.
pub type Area<DB> = DrawingArea<DB, Shift>;

/// A figure that could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("drawing the figure")]
    Draw {
        #[source]
        source: Box<dyn Error + Send + Sync>,
    },
    #[error("nothing finite to plot for {what}")]
    Empty { what: String },
    #[error(transparent)]
    Font(#[from] crate::font::FontError),
    #[error("encoding the PNG ({width} x {height} pixels)")]
    Png {
        width: u32,
        height: u32,
        #[source]
        source: png::EncodingError,
    },
}

impl<E: Error + Send + Sync + 'static> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(source: DrawingAreaErrorKind<E>) -> Self {
        PlotError::Draw {
            source: Box::new(source),
        }
    }
}

/// What a figure is drawn as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Svg,
    Png,
}

impl Format {
    /// The file name endings a figure can be written to, for messages.
    pub const ACCEPTED: &'static str = ".svg or .png";

    /// The format a file name ending asks for (`svg`, `png`, any case).
    pub fn from_extension(ext: &str) -> Option<Format> {
        match ext.to_ascii_lowercase().as_str() {
            "svg" => Some(Format::Svg),
            "png" => Some(Format::Png),
            _ => None,
        }
    }
}

/// One figure, drawn by one piece of code on any backend.
pub trait Figure {
    /// Width and height, pixels.
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Result<(), PlotError>
    where
        DB::ErrorType: 'static;

    /// The figure as `format`: the bytes of an SVG document or a PNG file.
    fn render(&self, format: Format) -> Result<Vec<u8>, PlotError>
    where
        Self: Sized,
    {
        crate::font::register()?;
        let size = self.size();
        match format {
            Format::Svg => {
                let mut out = String::new();
                {
                    let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
                    self.draw(&root)?;
                    root.present()?;
                }
                Ok(out.into_bytes())
            }
            Format::Png => {
                let (width, height) = size;
                let mut rgb = vec![0u8; width as usize * height as usize * 3];
                {
                    let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
                    self.draw(&root)?;
                    root.present()?;
                }
                encode_png(&rgb, width, height).map_err(|source| PlotError::Png {
                    width,
                    height,
                    source,
                })
            }
        }
    }
}

/// 8-bit RGB rows into a PNG file's bytes.
fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(out)
}

const SIZE: (u32, u32) = (900, 560);

/// Axis labels and title.
pub struct Labels<'a> {
    pub title: &'a str,
    pub x: &'a str,
    pub y: &'a str,
}

fn range(values: impl Iterator<Item = f64>, what: &str) -> Result<(f64, f64), PlotError> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return Err(PlotError::Empty { what: what.into() });
    }
    if hi > lo {
        Ok((lo, hi))
    } else {
        let pad = lo.abs().max(1e-12) * 0.05;
        Ok((lo - pad, hi + pad))
    }
}

fn positive_range(values: impl Iterator<Item = f64>, what: &str) -> Result<(f64, f64), PlotError> {
    range(values.filter(|v| *v > 0.0), what)
}

/// Curves `y(x)` on one chart, each with a legend name; `log_x` and
/// `log_y` pick log axes (non-positive values are left out there).
pub struct Lines<'a> {
    pub labels: &'a Labels<'a>,
    pub x: &'a [f64],
    pub curves: &'a [(String, Vec<f64>)],
    pub log_x: bool,
    pub log_y: bool,
}

impl Figure for Lines<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Result<(), PlotError>
    where
        DB::ErrorType: 'static,
    {
        let Lines {
            labels,
            x,
            curves,
            log_x,
            log_y,
        } = *self;
        root.fill(&WHITE)?;
        let all_y = || curves.iter().flat_map(|(_, y)| y.iter().copied());
        let (x0, x1) = if log_x {
            positive_range(x.iter().copied(), labels.x)?
        } else {
            range(x.iter().copied(), labels.x)?
        };
        let (y0, y1) = if log_y {
            positive_range(all_y(), labels.y)?
        } else {
            let (a, b) = range(all_y(), labels.y)?;
            (a.min(0.0), b * 1.05)
        };
        match (log_x, log_y) {
            (false, false) => draw_lines(root, labels, x, curves, x0..x1, y0..y1)?,
            (true, false) => draw_lines(root, labels, x, curves, (x0..x1).log_scale(), y0..y1)?,
            (false, true) => draw_lines(root, labels, x, curves, x0..x1, (y0..y1).log_scale())?,
            (true, true) => draw_lines(
                root,
                labels,
                x,
                curves,
                (x0..x1).log_scale(),
                (y0..y1).log_scale(),
            )?,
        }
        Ok(())
    }
}

pub(crate) fn palette(i: usize) -> RGBColor {
    const COLOURS: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    COLOURS[i % COLOURS.len()]
}

fn draw_lines<DB, X, Y>(
    root: &Area<DB>,
    labels: &Labels,
    x: &[f64],
    curves: &[(String, Vec<f64>)],
    xr: X,
    yr: Y,
) -> Result<(), PlotError>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    X: plotters::coord::ranged1d::AsRangedCoord<Value = f64>,
    Y: plotters::coord::ranged1d::AsRangedCoord<Value = f64>,
    X::CoordDescType: plotters::coord::ranged1d::ValueFormatter<f64>,
    Y::CoordDescType: plotters::coord::ranged1d::ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(root)
        .caption(labels.title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(xr, yr)?;
    chart
        .configure_mesh()
        .x_desc(labels.x)
        .y_desc(labels.y)
        .draw()?;
    for (i, (name, y)) in curves.iter().enumerate() {
        let colour = palette(i);
        let points = x
            .iter()
            .zip(y)
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .map(|(a, b)| (*a, *b));
        chart
            .draw_series(LineSeries::new(points, colour.stroke_width(2)))?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
    }
    if curves.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}

/// A blue-to-yellow colour for `t` in 0..=1 (a viridis-like ramp).
fn ramp(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (t.floor() as usize).min(STOPS.len() - 2);
    let f = t - i as f64;
    let mix = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// A colour map of `z[i][j]` over `x[i]`, `y[j]`, the best cell marked,
/// and an optional curve drawn over it (e.g. a constraint, Fig 3.17).
pub struct Map<'a> {
    pub labels: &'a Labels<'a>,
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub z: &'a [Vec<f64>],
    pub best: (f64, f64),
    pub curve: Option<(&'a str, &'a [(f64, f64)])>,
}

impl Figure for Map<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Result<(), PlotError>
    where
        DB::ErrorType: 'static,
    {
        let Map {
            labels,
            x,
            y,
            z,
            best,
            curve,
        } = *self;
        root.fill(&WHITE)?;
        let (main, bar) = root.split_horizontally(SIZE.0 - 110);
        let (x0, x1) = range(x.iter().copied(), labels.x)?;
        let (y0, y1) = range(y.iter().copied(), labels.y)?;
        let (z0, z1) = range(z.iter().flatten().copied(), labels.title)?;
        let mut chart = ChartBuilder::on(&main)
            .caption(labels.title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(labels.x)
            .y_desc(labels.y)
            .draw()?;
        let edges = |v: &[f64], k: usize| -> (f64, f64) {
            let lo = if k == 0 {
                v[0]
            } else {
                0.5 * (v[k - 1] + v[k])
            };
            let hi = if k + 1 == v.len() {
                v[k]
            } else {
                0.5 * (v[k] + v[k + 1])
            };
            (lo, hi)
        };
        let cells = (0..x.len()).flat_map(|i| (0..y.len()).map(move |j| (i, j)));
        chart.draw_series(cells.filter(|&(i, j)| z[i][j].is_finite()).map(|(i, j)| {
            let (xa, xb) = edges(x, i);
            let (ya, yb) = edges(y, j);
            let t = (z[i][j] - z0) / (z1 - z0);
            Rectangle::new([(xa, ya), (xb, yb)], ramp(t).filled())
        }))?;
        if let Some((name, pts)) = curve {
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), RED.stroke_width(2)))?
                .label(name)
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()?;
        }
        chart.draw_series(std::iter::once(Cross::new(best, 8, WHITE.stroke_width(3))))?;
        colour_bar(&bar, z0, z1)
    }
}

fn colour_bar<DB: DrawingBackend>(area: &Area<DB>, z0: f64, z1: f64) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .margin_top(45)
        .margin_bottom(60)
        .margin_right(10)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, z0..z1)?;
    // The default 12 px labels read too small beside a 900 px map.
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_style(("sans-serif", 16))
        .draw()?;
    let steps = 100;
    chart.draw_series((0..steps).map(|k| {
        let a = z0 + (z1 - z0) * k as f64 / steps as f64;
        let b = z0 + (z1 - z0) * (k + 1) as f64 / steps as f64;
        Rectangle::new([(0.0, a), (1.0, b)], ramp(k as f64 / steps as f64).filled())
    }))?;
    Ok(())
}

/// Percentile bands of a curve against frequency: the 5-95 % band
/// shaded, the median drawn, on a log power axis.
pub struct Bands<'a> {
    pub labels: &'a Labels<'a>,
    pub freqs: &'a [f64],
    pub p5: &'a [f64],
    pub p50: &'a [f64],
    pub p95: &'a [f64],
    pub nominal: Option<&'a [f64]>,
}

impl Figure for Bands<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Result<(), PlotError>
    where
        DB::ErrorType: 'static,
    {
        let Bands {
            labels,
            freqs,
            p5,
            p50,
            p95,
            nominal,
        } = *self;
        root.fill(&WHITE)?;
        let (x0, x1) = range(freqs.iter().copied(), labels.x)?;
        let (y0, y1) = positive_range(p5.iter().chain(p95).copied(), labels.y)?;
        // A margin above and below the band, so it does not touch the frame.
        let (y0, y1) = (y0 / 1.5, y1 * 1.5);
        let mut chart = ChartBuilder::on(root)
            .caption(labels.title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc(labels.x)
            .y_desc(labels.y)
            .draw()?;
        let shade = RGBColor(31, 119, 180);
        let upper = freqs.iter().zip(p95).map(|(f, v)| (*f, v.max(y0)));
        let lower = freqs.iter().zip(p5).rev().map(|(f, v)| (*f, v.max(y0)));
        let outline: Vec<(f64, f64)> = upper.chain(lower).collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                outline,
                shade.mix(0.3).filled(),
            )))?
            .label("5-95 %")
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 20, y + 5)], shade.mix(0.3).filled())
            });
        let line = |v: &[f64]| -> Vec<(f64, f64)> {
            freqs
                .iter()
                .zip(v)
                .filter(|(_, p)| **p > 0.0)
                .map(|(f, p)| (*f, *p))
                .collect()
        };
        chart
            .draw_series(LineSeries::new(line(p50), shade.stroke_width(2)))?
            .label("median")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], shade.stroke_width(2))
            });
        if let Some(nom) = nominal {
            chart
                .draw_series(LineSeries::new(line(nom), RED.stroke_width(1)))?
                .label("nominal rig")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(1)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        Ok(())
    }
}

/// The main-effects chart of a Taguchi study: one panel per target
/// metric, each factor's level averages joined left (level 1) to right,
/// the grand mean as a grey line (thesis Fig 5.7).
pub struct MainEffects<'a> {
    pub title: &'a str,
    pub factors: &'a [String],
    pub effects: &'a [crate::study::taguchi::Effects],
}

impl Figure for MainEffects<'_> {
    fn size(&self) -> (u32, u32) {
        let panels = self.effects.len().max(1);
        (SIZE.0, 60 + 300 * panels as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Result<(), PlotError>
    where
        DB::ErrorType: 'static,
    {
        let panels = self.effects.len().max(1);
        root.fill(&WHITE)?;
        let root = root.titled(self.title, ("sans-serif", 20))?;
        for (area, e) in root.split_evenly((panels, 1)).iter().zip(self.effects) {
            effects_panel(area, self.factors, e)?;
        }
        Ok(())
    }
}

fn effects_panel<DB: DrawingBackend>(
    area: &Area<DB>,
    factors: &[String],
    e: &crate::study::taguchi::Effects,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let n = factors.len();
    let (y0, y1) = range(e.averages.iter().flatten().copied(), e.metric)?;
    let pad = 0.12 * (y1 - y0);
    let (y0, y1) = (y0 - pad, y1 + 2.0 * pad);
    let mut chart = ChartBuilder::on(area)
        .margin(15)
        .x_label_area_size(30)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..n as f64, y0..y1)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .x_desc("factor (levels left to right)")
        .y_desc(e.metric)
        .draw()?;
    let grey = RGBColor(150, 150, 150);
    let mean = [(0.0, e.grand_mean), (n as f64, e.grand_mean)];
    chart.draw_series(LineSeries::new(mean, grey.stroke_width(1)))?;
    for i in 1..n {
        let x = i as f64;
        chart.draw_series(LineSeries::new([(x, y0), (x, y1)], grey.mix(0.4)))?;
    }
    let label = TextStyle::from(("sans-serif", 14).into_font()).pos(
        plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Top,
        ),
    );
    for (i, avg) in e.averages.iter().enumerate() {
        let colour = palette(i);
        let last = (avg.len() - 1).max(1) as f64;
        let pts: Vec<(f64, f64)> = avg
            .iter()
            .enumerate()
            .map(|(l, v)| (i as f64 + 0.2 + 0.6 * l as f64 / last, *v))
            .collect();
        chart.draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))?;
        chart.draw_series(pts.iter().map(|p| Circle::new(*p, 4, colour.filled())))?;
        let name = factors.get(i).map_or("", String::as_str);
        let at = (i as f64 + 0.5, y1 - 0.1 * pad);
        chart.draw_series(std::iter::once(Text::new(
            name.to_string(),
            at,
            label.clone(),
        )))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const X: [f64; 3] = [1.0, 2.0, 3.0];

    /// One curve over `X` titled `title`, as `format`.
    fn curve(title: &str, y: Vec<f64>, format: Format) -> Result<Vec<u8>, PlotError> {
        let labels = Labels {
            title,
            x: "bl_tm",
            y: "peak_power_w",
        };
        let curves = [("a".to_string(), y)];
        let figure = Lines {
            labels: &labels,
            x: &X,
            curves: &curves,
            log_x: false,
            log_y: false,
        };
        figure.render(format)
    }

    #[test]
    fn line_plot_is_svg_with_its_labels() {
        let svg = String::from_utf8(curve("t", vec![1.0, 4.0, 2.0], Format::Svg).unwrap()).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..50]);
        assert!(svg.contains("peak_power_w") && svg.contains("<polyline"));
    }

    /// The PNG decodes (with the `png` crate's decoder) to the figure's
    /// size, and the same figure with another title differs: text is
    /// drawn, not left out.
    #[test]
    fn line_plot_png_decodes_and_draws_its_text() {
        let bytes = curve("t", vec![1.0, 4.0, 2.0], Format::Png).unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(&bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut rgb = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut rgb).unwrap();
        assert_eq!((info.width, info.height), SIZE);
        assert_eq!(info.color_type, png::ColorType::Rgb);
        let renamed = curve("another title", vec![1.0, 4.0, 2.0], Format::Png).unwrap();
        assert_ne!(bytes, renamed, "the title drew nothing");
    }

    #[test]
    fn formats_by_extension() {
        assert_eq!(Format::from_extension("PNG"), Some(Format::Png));
        assert_eq!(Format::from_extension("svg"), Some(Format::Svg));
        assert_eq!(Format::from_extension("jpg"), None);
    }

    #[test]
    fn nothing_finite_is_an_error() {
        for format in [Format::Svg, Format::Png] {
            let r = curve("t", vec![f64::NAN; 3], format);
            assert!(matches!(r, Err(PlotError::Empty { .. })), "{format:?}");
        }
    }
}
