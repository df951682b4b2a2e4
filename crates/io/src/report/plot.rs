//! The study's plot: one column of panels per axis, against the axis'
//! value. Top: the mean |tip - target| of every point and trial (dots),
//! the mean over the dots at each value (line) with its Monte Carlo
//! standard error (bars: s / sqrt(n) of the n dots at that value, its
//! trials and, in a grid, the other axes' points) and the error's 95th
//! percentile (line). Middle: the error's parts (registration,
//! control, deflection, gland motion), each its mean line and bars. Bottom:
//! the fraction of the targets reached, so that a design that reaches fewer
//! targets cannot look better by its mean alone (the mean is over the
//! reached). As PNG, drawn from plain columns named by the study's axes
//! (the tables hand them over), so a merged study draws what its unsharded
//! run draws.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;

/// The font the plot's text is drawn in (DejaVu Sans, its licence in
/// assets/fonts/), built in so that a plot is the same on every machine.
const PLOT_FONT: &[u8] = include_bytes!("../../../../assets/fonts/DejaVuSans.ttf");

/// Pixels of one panel of the study plot.
pub const PLOT_PANEL: (u32, u32) = (520, 420);

/// Each side of a panel's data range, as a fraction of it: the outermost
/// dots stay clear of the frame.
const PAD_FRACTION: f64 = 0.08;
/// A data range narrower than this is one value (all points equal, up to
/// rounding): a zero-width axis cannot be drawn.
const FLAT_RANGE: f64 = 1e-12;
/// Each side of a one-value range: it is drawn one unit wide.
const FLAT_HALF_WIDTH: f64 = 0.5;
/// A tick of a labelled axis this close to a whole rank is that rank's
/// label; ticks between ranks carry none.
const ON_RANK: f64 = 1e-9;
/// The dots' colour (matplotlib's blue) and radius, pixels.
const DOT: (RGBColor, u32) = (RGBColor(31, 119, 180), 4);
/// The mean line's colour (matplotlib's red) and width, pixels.
const LINE: (RGBColor, u32) = (RGBColor(214, 39, 40), 2);
/// The p95 line's colour (matplotlib's orange) and width, pixels.
const P95_LINE: (RGBColor, u32) = (RGBColor(255, 127, 14), 2);
/// The error parts' colours, in [`PlotSeries::parts`]' order (matplotlib's
/// green, purple, brown, grey).
const PART_COLOURS: [RGBColor; 4] = [
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(127, 127, 127),
];
/// Half the width of an error bar's cap, as a fraction of the x range.
const CAP_FRACTION: f64 = 0.012;

/// What the plot draws at each point and trial, in the point table's row
/// order (none where no target was reached, or none planned).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlotSeries {
    /// Mean |tip - target| over the reached, mm.
    pub mean_mm: Vec<Option<f64>>,
    /// Its 95th percentile, mm.
    pub p95_mm: Vec<Option<f64>>,
    /// The error's parts' means, mm, by name (registration, control,
    /// deflection, gland motion).
    pub parts: Vec<(String, Vec<Option<f64>>)>,
    /// Targets reached over targets planned.
    pub reached_fraction: Vec<Option<f64>>,
}

/// An axis' value at each point and trial, in the point table's row order.
#[derive(Clone, Debug, PartialEq)]
pub enum AxisValues {
    /// A number axis, drawn at its values.
    Numbers(Vec<f64>),
    /// A bool or text axis, as text: drawn at the rank of each value among
    /// the axis' distinct values, labelled with the value.
    Labels(Vec<String>),
}

/// One axis of a study as the plot draws it: its name (the panel's caption)
/// and its values.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotAxis {
    /// The scenario field.
    pub name: String,
    /// Its value at each point and trial.
    pub values: AxisValues,
}

/// What one panel draws, in data coordinates.
struct Panel {
    /// (axis value, mean error) of each point and trial with an error.
    dots: Vec<(f64, f64)>,
    /// The mean of the dots at each axis value, in increasing value.
    line: Vec<(f64, f64)>,
    /// At each axis value with two or more dots: (value, mean - standard
    /// error, mean + standard error), the standard error s / sqrt(n) of
    /// the n dots' mean (s with n - 1).
    bars: Vec<(f64, f64, f64)>,
    /// A labelled axis' distinct values, sorted (empty for a number axis).
    labels: Vec<String>,
}

/// The study's picture as PNG bytes: for each axis of `axes` a column of
/// three panels (the error, its parts, the reached fraction; see the module
/// docs), each against the axis' values.
pub fn plot(axes: &[PlotAxis], series: &PlotSeries) -> Result<Vec<u8>, String> {
    register_font();
    let (w, h) = PLOT_PANEL;
    let columns = axes.len().max(1);
    let (width, height) = (w * columns as u32, 3 * h);
    let mut buf = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        let panels = root.split_evenly((3, columns));
        for (k, axis) in axes.iter().enumerate() {
            let of = |ys: &[Option<f64>]| Panel::of(&axis.values, ys);
            let (dot, _) = DOT;
            let error = [
                Layer::new(of(&series.mean_mm), LINE, "mean", Some(dot)),
                Layer::new(of(&series.p95_mm), P95_LINE, "p95", None),
            ];
            let parts: Vec<Layer> = series
                .parts
                .iter()
                .zip(PART_COLOURS)
                .map(|((name, ys), c)| Layer::new(of(ys), (c, LINE.1), name, None))
                .collect();
            let reached = [Layer::new(
                of(&series.reached_fraction),
                LINE,
                "reached",
                Some(dot),
            )];
            // The parts' legend sits between the gland's part (largest)
            // and the others.
            let rows: [(&str, &[Layer], SeriesLabelPosition); 3] = [
                (
                    "|tip - target|, mm",
                    &error,
                    SeriesLabelPosition::LowerRight,
                ),
                (
                    "mean part of the error, mm",
                    &parts,
                    SeriesLabelPosition::MiddleRight,
                ),
                (
                    "fraction of the targets reached",
                    &reached,
                    SeriesLabelPosition::LowerRight,
                ),
            ];
            for (row, (y_desc, layers, legend)) in rows.into_iter().enumerate() {
                draw_panel(
                    &panels[row * columns + k],
                    &axis.name,
                    y_desc,
                    layers,
                    legend,
                )?;
            }
        }
        root.present().map_err(|e| e.to_string())?;
    }
    png_of(buf, width, height)
}

/// One series of a panel: its points, its colour and line width, its name
/// in the legend, and the colour of its dots if they are drawn.
struct Layer<'a> {
    panel: Panel,
    line: (RGBColor, u32),
    name: &'a str,
    dots: Option<RGBColor>,
}

impl<'a> Layer<'a> {
    fn new(panel: Panel, line: (RGBColor, u32), name: &'a str, dots: Option<RGBColor>) -> Self {
        Self {
            panel,
            line,
            name,
            dots,
        }
    }
}

/// The built-in font, registered once for the process.
fn register_font() {
    static FONT: std::sync::Once = std::sync::Once::new();
    FONT.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, PLOT_FONT);
    });
}

impl Panel {
    fn of(values: &AxisValues, error_mm: &[Option<f64>]) -> Self {
        let (xs, labels) = positions(values);
        let dots: Vec<(f64, f64)> = xs
            .iter()
            .enumerate()
            .filter_map(|(i, x)| Some(((*x)?, error_mm.get(i).copied().flatten()?)))
            .collect();
        let line = mean_line(&dots);
        let bars = error_bars(&dots);
        Panel {
            dots,
            line,
            bars,
            labels,
        }
    }
}

/// Where each value sits on the panel's x axis: a number at its value, a
/// label at its rank among the sorted distinct labels (which it returns).
fn positions(values: &AxisValues) -> (Vec<Option<f64>>, Vec<String>) {
    match values {
        AxisValues::Numbers(v) => (v.iter().map(|x| Some(*x)).collect(), Vec::new()),
        AxisValues::Labels(text) => {
            let mut kinds: Vec<String> = text.clone();
            kinds.sort();
            kinds.dedup();
            (
                text.iter()
                    .map(|t| kinds.iter().position(|k| k == t).map(|p| p as f64))
                    .collect(),
                kinds,
            )
        }
    }
}

/// The mean of `dots` at each distinct x, in increasing x.
fn mean_line(dots: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut by_x: BTreeMap<u64, (f64, f64, usize)> = BTreeMap::new();
    for (x, v) in dots {
        let e = by_x.entry(x.to_bits()).or_insert((*x, 0.0, 0));
        e.1 += v;
        e.2 += 1;
    }
    let mut line: Vec<(f64, f64)> = by_x.values().map(|(x, s, n)| (*x, s / *n as f64)).collect();
    line.sort_by(|a, b| a.0.total_cmp(&b.0));
    line
}

/// The mean of `dots` at each distinct x with two or more, plus and minus
/// its standard error, in increasing x.
fn error_bars(dots: &[(f64, f64)]) -> Vec<(f64, f64, f64)> {
    let mut by_x: BTreeMap<u64, (f64, Vec<f64>)> = BTreeMap::new();
    for (x, v) in dots {
        by_x.entry(x.to_bits())
            .or_insert((*x, Vec::new()))
            .1
            .push(*v);
    }
    let mut bars: Vec<(f64, f64, f64)> = by_x
        .values()
        .filter(|(_, vs)| vs.len() >= 2)
        .map(|(x, vs)| {
            let n = vs.len() as f64;
            let mean = vs.iter().sum::<f64>() / n;
            let var = vs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
            let se = (var / n).sqrt();
            (*x, mean - se, mean + se)
        })
        .collect();
    bars.sort_by(|a, b| a.0.total_cmp(&b.0));
    bars
}

/// The drawn range of `values`: their span padded on each side, one unit
/// wide around a single value, [0, 1] for none.
fn span(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
        (l.min(x), h.max(x))
    });
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi - lo < FLAT_RANGE {
        (lo - FLAT_HALF_WIDTH, hi + FLAT_HALF_WIDTH)
    } else {
        let pad = (hi - lo) * PAD_FRACTION;
        (lo - pad, hi + pad)
    }
}

/// The text under tick `x`: a number to 3 decimals without trailing zeros,
/// or the label of the rank `x` is on.
fn tick_label(x: &f64, labels: &[String]) -> String {
    if labels.is_empty() {
        format!("{x:.3}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    } else {
        let k = x.round();
        if (x - k).abs() < ON_RANK && k >= 0.0 {
            labels.get(k as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    }
}

/// One panel: its caption, the mesh (the y axis from 0), then each layer's
/// dots, error bars and mean line, and a legend naming the layers at
/// `legend`.
fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    caption: &str,
    y_desc: &str,
    layers: &[Layer],
    legend: SeriesLabelPosition,
) -> Result<(), String> {
    let xs = layers.iter().flat_map(|l| l.panel.dots.iter().map(|d| d.0));
    let (x0, x1) = span(xs);
    let ys = layers.iter().flat_map(|l| {
        let p = &l.panel;
        p.dots
            .iter()
            .map(|d| d.1)
            .chain(p.bars.iter().flat_map(|b| [b.1, b.2]))
    });
    let (y0, y1) = span(ys);
    let labels = layers
        .first()
        .map(|l| l.panel.labels.clone())
        .unwrap_or_default();
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 17))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0.min(0.0)..y1)
        .map_err(|e| e.to_string())?;
    let label_of = |x: &f64| tick_label(x, &labels);
    chart
        .configure_mesh()
        .light_line_style(WHITE.mix(0.0))
        .y_desc(y_desc)
        .x_label_formatter(&label_of)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|e| e.to_string())?;
    let (_, radius) = DOT;
    for layer in layers {
        let p = &layer.panel;
        if let Some(dot) = layer.dots {
            chart
                .draw_series(
                    p.dots
                        .iter()
                        .map(|d| Circle::new(*d, radius, dot.mix(0.6).filled())),
                )
                .map_err(|e| e.to_string())?;
        }
        let (colour, width) = layer.line;
        // Each bar: its stem from lo to hi and a cap at each end.
        let cap = (x1 - x0) * CAP_FRACTION;
        let bar_paths = p.bars.iter().flat_map(|(x, lo, hi)| {
            [
                vec![(*x, *lo), (*x, *hi)],
                vec![(x - cap, *lo), (x + cap, *lo)],
                vec![(x - cap, *hi), (x + cap, *hi)],
            ]
        });
        chart
            .draw_series(bar_paths.map(|path| PathElement::new(path, colour.stroke_width(1))))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(
                p.line.iter().copied(),
                colour.stroke_width(width),
            ))
            .map_err(|e| e.to_string())?
            .label(layer.name)
            .legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(width))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 12))
        .position(legend)
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// The drawn RGB buffer as PNG bytes.
fn png_of(buf: Vec<u8>, width: u32, height: u32) -> Result<Vec<u8>, String> {
    let img = image::RgbImage::from_raw(width, height, buf)
        .ok_or("the plot's buffer has the wrong size")?;
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png)
        .map_err(|e| e.to_string())?;
    Ok(png.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panel_spans_its_dots_padded_and_a_single_value_one_unit_wide() {
        let (lo, hi) = span([1.0, 2.0].into_iter());
        assert!((lo - 0.92).abs() < 1e-12 && (hi - 2.08).abs() < 1e-12);
        assert_eq!(span([3.0, 3.0].into_iter()), (2.5, 3.5));
        assert_eq!(span(std::iter::empty()), (0.0, 1.0));
    }

    #[test]
    fn labels_sit_at_their_rank_and_the_line_is_the_mean_at_each_value() {
        let values = AxisValues::Labels(vec!["b".into(), "a".into(), "b".into()]);
        let panel = Panel::of(&values, &[Some(1.0), Some(2.0), Some(3.0)]);
        assert_eq!(panel.labels, ["a", "b"]);
        assert_eq!(panel.dots, [(1.0, 1.0), (0.0, 2.0), (1.0, 3.0)]);
        assert_eq!(panel.line, [(0.0, 2.0), (1.0, 2.0)]);
        assert_eq!(tick_label(&1.0, &panel.labels), "b");
        assert_eq!(tick_label(&0.5, &panel.labels), "");
        assert_eq!(tick_label(&0.250, &[]), "0.25");
        let unreached = Panel::of(&AxisValues::Numbers(vec![1.0, 2.0]), &[None, Some(4.0)]);
        assert_eq!(unreached.dots, [(2.0, 4.0)]);
    }

    /// By hand: 1 and 3 at x = 1 have mean 2, s = sqrt(2), standard error
    /// s / sqrt(2) = 1; a value seen once has no bar.
    #[test]
    fn a_bar_is_the_mean_plus_and_minus_its_standard_error_over_the_trials() {
        let panel = Panel::of(
            &AxisValues::Numbers(vec![1.0, 1.0, 2.0]),
            &[Some(1.0), Some(3.0), Some(5.0)],
        );
        assert_eq!(panel.bars.len(), 1);
        let (x, lo, hi) = panel.bars[0];
        assert_eq!(x, 1.0);
        assert!(
            (lo - 1.0).abs() < 1e-12 && (hi - 3.0).abs() < 1e-12,
            "{lo} {hi}"
        );
    }
}
