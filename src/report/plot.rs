//! The study's plot: one column of panels per axis. Above, the mean
//! |tip - target| of every point and trial (dots) against the axis' value,
//! the mean over the points at each value (line) and their 95th percentile
//! (line); below, the fraction of the targets reached, so that a design that
//! reaches fewer targets cannot look better by its mean alone (the mean is
//! over the reached). As PNG, drawn from plain columns named by the study's
//! axes (the tables hand them over), so a merged study draws what its
//! unsharded run draws.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;

/// The font the plot's text is drawn in (DejaVu Sans, its licence in
/// assets/fonts/), built in so that a plot is the same on every machine.
const PLOT_FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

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

/// What the plot draws at each point and trial, in the point table's row
/// order (none where no target was reached, or none planned).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlotSeries {
    /// Mean |tip - target| over the reached, mm.
    pub mean_mm: Vec<Option<f64>>,
    /// Its 95th percentile, mm.
    pub p95_mm: Vec<Option<f64>>,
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
    /// A labelled axis' distinct values, sorted (empty for a number axis).
    labels: Vec<String>,
}

/// The study's picture as PNG bytes: for each axis of `axes`, a panel of
/// the error (`series`' mean, with its p95 as a second line) and below it a
/// panel of the reached fraction, each against the axis' values.
pub fn plot(axes: &[PlotAxis], series: &PlotSeries) -> Result<Vec<u8>, String> {
    register_font();
    let (w, h) = PLOT_PANEL;
    let columns = axes.len().max(1) as u32;
    let (width, height) = (w * columns, 2 * h);
    let mut buf = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        let panels = root.split_evenly((2, axes.len().max(1)));
        let (top, bottom) = panels.split_at(axes.len().max(1));
        for ((up, down), axis) in top.iter().zip(bottom).zip(axes) {
            let error = Panel::of(&axis.values, &series.mean_mm);
            let p95 = Panel::of(&axis.values, &series.p95_mm);
            draw_panel(
                up,
                &axis.name,
                "|tip - target|, mm: mean (red), p95 (orange)",
                &error,
                Some(&p95.line),
                Some(0.0),
            )?;
            let reached = Panel::of(&axis.values, &series.reached_fraction);
            draw_panel(
                down,
                &axis.name,
                "fraction of the targets reached",
                &reached,
                None,
                Some(0.0),
            )?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    png_of(buf, width, height)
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
        Panel { dots, line, labels }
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

/// One panel: its caption, the mesh (the y axis from `floor` if given),
/// the dots, the mean line and an `extra` line.
fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    caption: &str,
    y_desc: &str,
    panel: &Panel,
    extra: Option<&[(f64, f64)]>,
    floor: Option<f64>,
) -> Result<(), String> {
    let extra = extra.unwrap_or(&[]);
    let (x0, x1) = span(panel.dots.iter().map(|d| d.0));
    let (y0, y1) = span(panel.dots.iter().chain(extra).map(|d| d.1));
    let y0 = floor.map_or(y0, |f| y0.min(f));
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 17))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    let label_of = |x: &f64| tick_label(x, &panel.labels);
    chart
        .configure_mesh()
        .light_line_style(WHITE.mix(0.0))
        .y_desc(y_desc)
        .x_label_formatter(&label_of)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|e| e.to_string())?;
    let (dot, radius) = DOT;
    chart
        .draw_series(
            panel
                .dots
                .iter()
                .map(|p| Circle::new(*p, radius, dot.mix(0.6).filled())),
        )
        .map_err(|e| e.to_string())?;
    for (line, (colour, width)) in [(&panel.line[..], LINE), (extra, P95_LINE)] {
        chart
            .draw_series(LineSeries::new(
                line.iter().copied(),
                colour.stroke_width(width),
            ))
            .map_err(|e| e.to_string())?;
    }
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
}
