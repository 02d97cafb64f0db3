//! SVG charts of the report, drawn with plotters' SVG backend — render, never compute.
//!
//! Contract: every function takes numbers that were already computed (statistics from
//! `summary.json`, per-variant values from `variants.csv`, histories from trace CSVs) and
//! returns one standalone SVG document as a string. Axes always carry a description with
//! the unit. Text is emitted as SVG `<text>` in the viewer's sans-serif font (plotters'
//! built-in size estimate lays it out; no font file is read or embedded). The only
//! arithmetic here is presentational: bin counting for histograms, axis ranges, and
//! min/max decimation of long histories so a chart stays small without hiding a peak.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Colours shared by the charts and the HTML legend text.
pub mod colour {
    use plotters::style::RGBColor;
    /// The nominal train.
    pub const NOMINAL: RGBColor = RGBColor(31, 119, 180);
    /// The variant with the smallest cam-contact force margin.
    pub const MIN_MARGIN: RGBColor = RGBColor(214, 39, 40);
    /// The variant with the highest peak cam-contact force.
    pub const PEAK_FORCE: RGBColor = RGBColor(230, 120, 0);
    /// Kinematic (rigid-train) lift.
    pub const KINEMATIC: RGBColor = RGBColor(40, 40, 40);
    /// Spec limits.
    pub const LIMIT: RGBColor = RGBColor(190, 0, 0);
    /// The P99.865 quantile (and the P1 for minimum-type metrics).
    pub const TAIL: RGBColor = RGBColor(120, 60, 170);
    /// The median.
    pub const MEDIAN: RGBColor = RGBColor(110, 110, 110);
    /// Histogram bars and bands.
    pub const BARS: RGBColor = RGBColor(120, 160, 200);
    /// Extra series (other contacts).
    pub const EXTRA: [RGBColor; 6] = [
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(23, 190, 207),
        RGBColor(188, 189, 34),
        RGBColor(227, 119, 194),
    ];
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("chart: {e}")
}

/// One plotted curve, possibly in several pieces (e.g. one per cam revolution).
#[derive(Debug, Clone)]
pub struct Line {
    /// Legend entry.
    pub label: String,
    /// Pieces, each a polyline of (x, y).
    pub segments: Vec<Vec<(f64, f64)>>,
    /// Colour.
    pub colour: RGBColor,
    /// Dashed (kinematic reference curves).
    pub dashed: bool,
}

/// A shaded band between two curves sampled at the same x (an envelope), in pieces.
#[derive(Debug, Clone)]
pub struct Band {
    /// Legend entry.
    pub label: String,
    /// Pieces, each (x, lower, upper) in x order.
    pub segments: Vec<Vec<(f64, f64, f64)>>,
    /// Colour (drawn translucent).
    pub colour: RGBColor,
}

/// Reduces a band to at most about `max_points` points: each bucket keeps its smallest
/// lower and largest upper edge, so the drawn band never hides an excursion.
pub fn decimate_band(points: &[(f64, f64, f64)], max_points: usize) -> Vec<(f64, f64, f64)> {
    if points.len() <= max_points || max_points < 2 {
        return points.to_vec();
    }
    let per = points.len().div_ceil(max_points);
    points
        .chunks(per)
        .map(|c| {
            let lo = c.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
            let hi = c.iter().map(|p| p.2).fold(f64::NEG_INFINITY, f64::max);
            (c[0].0, lo, hi)
        })
        .collect()
}

/// A vertical or horizontal reference line with a label.
#[derive(Debug, Clone)]
pub struct Mark {
    /// Position on the axis.
    pub at: f64,
    /// Label drawn next to the line.
    pub label: String,
    /// Colour.
    pub colour: RGBColor,
    /// Dashed.
    pub dashed: bool,
}

/// A line chart.
#[derive(Debug, Clone, Default)]
pub struct LinePlot {
    /// Caption above the plot area.
    pub title: String,
    /// x-axis description, with unit.
    pub x_desc: String,
    /// y-axis description, with unit.
    pub y_desc: String,
    /// Curves.
    pub lines: Vec<Line>,
    /// Shaded bands, drawn under the curves.
    pub bands: Vec<Band>,
    /// Vertical marks.
    pub vmarks: Vec<Mark>,
    /// Horizontal marks.
    pub hmarks: Vec<Mark>,
    /// Fixed x range (else from the data).
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range (else from the data and marks); what lies outside is cut off.
    pub y_range: Option<(f64, f64)>,
    /// Width, height in px.
    pub size: (u32, u32),
}

/// Finite (min, max) of an iterator, padded so a flat series still has a range.
fn range_of(it: impl Iterator<Item = f64>, pad_frac: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in it.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    let scale = lo.abs().max(hi.abs());
    // A spread that is zero, or only rounding noise next to the values' size, gets a
    // range of ±5 % of their size (±1 around zero): plotters' tick search overflows its
    // integer exponent on ranges that are nearly empty.
    if span.is_nan() || span <= 1e-9 * scale {
        let pad = if scale > 1e-30 { 0.05 * scale } else { 1.0 };
        return (lo - pad, hi + pad);
    }
    let pad = span * pad_frac;
    (lo - pad, hi + pad)
}

/// Tick label: few significant digits, no float noise — the statistics' number form
/// ([`crate::stats::short_number`]), so a limit on an axis reads as in the tables.
pub use crate::stats::short_number as tick;

/// Reduces a polyline to at most about `max_points` points, keeping each bucket's
/// minimum and maximum in order, so peaks (impacts) survive the decimation.
pub fn decimate(points: &[(f64, f64)], max_points: usize) -> Vec<(f64, f64)> {
    if points.len() <= max_points || max_points < 4 {
        return points.to_vec();
    }
    let buckets = max_points / 2;
    let per = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(max_points + 2);
    for chunk in points.chunks(per) {
        let (mut imin, mut imax) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[imin].1 {
                imin = i;
            }
            if p.1 > chunk[imax].1 {
                imax = i;
            }
        }
        let (a, b) = if imin <= imax {
            (imin, imax)
        } else {
            (imax, imin)
        };
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    out
}

fn svg_of(
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend, Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<String> {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw(&root)?;
        root.present().map_err(err)?;
    }
    Ok(s)
}

const FONT: &str = "sans-serif";

/// The legend every chart uses: upper right, on a translucent white box.
fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> anyhow::Result<()> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font((FONT, 11))
        .draw()
        .map_err(err)
}

/// Draws a line chart.
///
/// # Errors
/// A plotters drawing error (none expected for finite input).
pub fn line_plot(p: &LinePlot) -> anyhow::Result<String> {
    let (x0, x1) = p.x_range.unwrap_or_else(|| {
        range_of(
            p.lines
                .iter()
                .flat_map(|l| l.segments.iter().flatten().map(|q| q.0)),
            0.0,
        )
    });
    let (y0, y1) = range_of(
        p.lines
            .iter()
            .flat_map(|l| l.segments.iter().flatten().map(|q| q.1))
            .chain(
                p.bands
                    .iter()
                    .flat_map(|b| b.segments.iter().flatten().flat_map(|q| [q.1, q.2])),
            )
            .chain(p.hmarks.iter().map(|m| m.at)),
        0.06,
    );
    let (y0, mut y1) = p.y_range.unwrap_or((y0, y1));
    // With a fixed y range, values beyond it are drawn at its edge (the caller says so).
    let cut = |q: &(f64, f64)| match p.y_range {
        Some((lo, hi)) => (q.0, q.1.clamp(lo, hi)),
        None => *q,
    };
    // Headroom for the legend box (upper right), so it does not hide the curves.
    let legend_rows = p.lines.iter().filter(|l| !l.label.is_empty()).count()
        + p.bands.iter().filter(|b| !b.label.is_empty()).count();
    if legend_rows > 0 {
        y1 += (y1 - y0) * (0.08 + 0.075 * legend_rows as f64);
    }
    svg_of(p.size, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(&p.title, (FONT, 16))
            .margin(8)
            .margin_right(16)
            .x_label_area_size(42)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(&p.x_desc)
            .y_desc(&p.y_desc)
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .light_line_style(RGBColor(246, 246, 246))
            .bold_line_style(RGBColor(215, 215, 215))
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 13))
            .draw()
            .map_err(err)?;
        for m in &p.hmarks {
            let style = m.colour.stroke_width(1);
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(x0, m.at), (x1, m.at)],
                    6,
                    4,
                    style,
                ))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    m.label.clone(),
                    (x0 + 0.01 * (x1 - x0), m.at),
                    (FONT, 11)
                        .into_font()
                        .color(&m.colour)
                        .pos(Pos::new(HPos::Left, VPos::Bottom)),
                )))
                .map_err(err)?;
        }
        for (i, m) in p.vmarks.iter().enumerate() {
            if !(x0..=x1).contains(&m.at) {
                continue;
            }
            let style = m.colour.stroke_width(1);
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(m.at, y0), (m.at, y1)],
                    5,
                    4,
                    style,
                ))
                .map_err(err)?;
            // Stagger labels so neighbouring marks do not overprint; left of a line in
            // the right half, so a label near the edge is not cut off.
            let y = y1 - (y1 - y0) * (0.02 + 0.07 * (i % 4) as f64);
            let hpos = if m.at > (x0 + x1) / 2.0 {
                HPos::Right
            } else {
                HPos::Left
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    m.label.clone(),
                    (m.at, y),
                    (FONT, 11)
                        .into_font()
                        .color(&m.colour)
                        .pos(Pos::new(hpos, VPos::Top)),
                )))
                .map_err(err)?;
        }
        for band in &p.bands {
            let c = band.colour;
            let mut first = true;
            for seg in &band.segments {
                let clamp = |y: f64| match p.y_range {
                    Some((lo, hi)) => y.clamp(lo, hi),
                    None => y,
                };
                let poly: Vec<(f64, f64)> = seg
                    .iter()
                    .map(|q| (q.0, clamp(q.1)))
                    .chain(seg.iter().rev().map(|q| (q.0, clamp(q.2))))
                    .collect();
                if poly.len() < 3 {
                    continue;
                }
                let anno = chart
                    .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.4).filled())))
                    .map_err(err)?;
                if first && !band.label.is_empty() {
                    anno.label(band.label.clone()).legend(move |(x, y)| {
                        Rectangle::new([(x, y - 4), (x + 20, y + 4)], c.mix(0.4).filled())
                    });
                    first = false;
                }
            }
        }
        for l in &p.lines {
            let c = l.colour;
            let style = c.stroke_width(if l.dashed { 1 } else { 2 });
            let mut first = true;
            for seg in &l.segments {
                let seg: Vec<(f64, f64)> = seg.iter().map(cut).collect();
                let anno = if l.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(seg.clone(), 6, 3, style))
                        .map_err(err)?
                } else {
                    chart
                        .draw_series(LineSeries::new(seg.clone(), style))
                        .map_err(err)?
                };
                if first && !l.label.is_empty() {
                    // The legend's sample is dashed where the line is: three pieces,
                    // gapped for a dashed line and touching for a solid one.
                    let (w, p) = if l.dashed {
                        (1, [(0, 5), (8, 13), (16, 20)])
                    } else {
                        (2, [(0, 7), (7, 14), (14, 20)])
                    };
                    anno.label(l.label.clone()).legend(move |(x, y)| {
                        let seg = |(a, b): (i32, i32)| {
                            PathElement::new(vec![(a, 0), (b, 0)], c.stroke_width(w))
                        };
                        EmptyElement::at((x, y)) + seg(p[0]) + seg(p[1]) + seg(p[2])
                    });
                    first = false;
                }
            }
        }
        if legend_rows > 0 {
            draw_legend(&mut chart)?;
        }
        Ok(())
    })
}

/// A histogram of per-variant values with reference marks.
#[derive(Debug, Clone)]
pub struct Histogram {
    /// Caption.
    pub title: String,
    /// x-axis description, with unit.
    pub x_desc: String,
    /// The values (finite ones are binned).
    pub values: Vec<f64>,
    /// Spec limits, quantiles, nominal.
    pub marks: Vec<Mark>,
    /// Width, height in px.
    pub size: (u32, u32),
    /// Every mark within the axis, however far from the data (a criterion's card: the
    /// margin to the limit is what it shows).
    pub to_scale: bool,
}

/// Draws a histogram. Unless `to_scale`, marks farther than five data spans from the data
/// are drawn at the edge of the plot, labelled "off scale", so the bars stay readable.
///
/// # Errors
/// A plotters drawing error.
pub fn histogram(h: &Histogram) -> anyhow::Result<String> {
    let vals: Vec<f64> = h.values.iter().copied().filter(|v| v.is_finite()).collect();
    let (dlo, dhi) = range_of(vals.iter().copied(), 0.0);
    let span = (dhi - dlo).max(1e-12);
    let near: Vec<f64> = h
        .marks
        .iter()
        .map(|m| m.at)
        .filter(|a| {
            a.is_finite() && (h.to_scale || (*a >= dlo - 5.0 * span && *a <= dhi + 5.0 * span))
        })
        .collect();
    let (x0, x1) = range_of(vals.iter().copied().chain(near.iter().copied()), 0.05);
    let bins = ((vals.len() as f64).sqrt() * 1.5).ceil().clamp(10.0, 50.0) as usize;
    let width = (dhi - dlo) / bins as f64;
    let mut counts = vec![0usize; bins];
    if width > 0.0 {
        for v in &vals {
            let b = (((v - dlo) / width) as usize).min(bins - 1);
            counts[b] += 1;
        }
    } else if !vals.is_empty() {
        counts[0] = vals.len();
    }
    let ymax = (*counts.iter().max().unwrap_or(&1)).max(1) as f64 * 1.3;
    svg_of(h.size, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(&h.title, (FONT, 14))
            .margin(8)
            .margin_right(14)
            .x_label_area_size(40)
            .y_label_area_size(48)
            .build_cartesian_2d(x0..x1, 0.0..ymax)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(&h.x_desc)
            .y_desc("variants")
            .x_labels(6)
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .light_line_style(RGBColor(246, 246, 246))
            .bold_line_style(RGBColor(215, 215, 215))
            .label_style((FONT, 11))
            .axis_desc_style((FONT, 12))
            .draw()
            .map_err(err)?;
        let (bw, bx0) = if width > 0.0 {
            (width, dlo)
        } else {
            let w = (x1 - x0) / 40.0;
            (w, dlo - w / 2.0)
        };
        chart
            .draw_series(
                counts
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| **c > 0)
                    .map(|(i, c)| {
                        let a = bx0 + i as f64 * bw;
                        Rectangle::new([(a, 0.0), (a + bw, *c as f64)], colour::BARS.filled())
                    }),
            )
            .map_err(err)?;
        chart
            .draw_series(
                counts
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| **c > 0)
                    .map(|(i, c)| {
                        let a = bx0 + i as f64 * bw;
                        Rectangle::new(
                            [(a, 0.0), (a + bw, *c as f64)],
                            RGBColor(70, 100, 140).stroke_width(1),
                        )
                    }),
            )
            .map_err(err)?;
        // Label rows taken so far: the pixel spans of the labels in each row, so a label
        // that would overprint another (two marks close together) goes a row lower.
        let mut rows: Vec<Vec<(i32, i32)>> = Vec::new();
        for m in h.marks.iter() {
            if !m.at.is_finite() {
                continue;
            }
            let off = m.at < x0 || m.at > x1;
            let at = m.at.clamp(x0, x1);
            let style = m.colour.stroke_width(if m.dashed { 1 } else { 2 });
            let pts = vec![(at, 0.0), (at, ymax)];
            if m.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 5, 3, style))
                    .map_err(err)?;
            } else {
                chart
                    .draw_series(LineSeries::new(pts, style))
                    .map_err(err)?;
            }
            let label = if off {
                format!("{} (off scale)", m.label)
            } else {
                m.label.clone()
            };
            // Labels right of the line in the left half, left of it in the right half.
            let right_half = at > (x0 + x1) / 2.0;
            let hpos = if right_half { HPos::Right } else { HPos::Left };
            let dx = if right_half { -0.008 } else { 0.008 } * (x1 - x0);
            // Width of the label at 11 px sans-serif, about 6.2 px a character.
            let width = (label.chars().count() as f64 * 6.2).ceil() as i32;
            let px = chart.backend_coord(&(at + dx, 0.0)).0;
            let span = if right_half {
                (px - width - 4, px + 4)
            } else {
                (px - 4, px + width + 4)
            };
            let row = match rows
                .iter()
                .position(|r| r.iter().all(|(a, b)| span.1 < *a || span.0 > *b))
            {
                Some(k) => k,
                None => {
                    rows.push(Vec::new());
                    rows.len() - 1
                }
            };
            rows[row].push(span);
            let y = ymax * (0.97 - 0.085 * (row % 6) as f64);
            chart
                .draw_series(std::iter::once(Text::new(
                    label,
                    (at + dx, y),
                    (FONT, 11)
                        .into_font()
                        .color(&m.colour)
                        .pos(Pos::new(hpos, VPos::Top)),
                )))
                .map_err(err)?;
        }
        Ok(())
    })
}

/// One point of a probability-against-speed chart.
#[derive(Debug, Clone, Copy)]
pub struct ProbabilityPoint {
    /// Camshaft speed, rpm.
    pub rpm: f64,
    /// Point estimate.
    pub estimate: f64,
    /// Lower end of the Clopper–Pearson interval.
    pub low: f64,
    /// Upper end.
    pub high: f64,
}

impl ProbabilityPoint {
    /// The point of proportion `p` at camshaft speed `rpm`; an interval end the summary
    /// left empty (not finite) is drawn at 0 or 1, the widest it can be.
    pub fn of(rpm: f64, p: &crate::stats::Proportion) -> ProbabilityPoint {
        ProbabilityPoint {
            rpm,
            estimate: p.estimate,
            low: super::data::fin(p.ci_low).unwrap_or(0.0),
            high: super::data::fin(p.ci_high).unwrap_or(1.0),
        }
    }
}

/// Draws event probability against speed with interval whiskers and limit lines. Where
/// every limit is a small probability (≤ [`LOG_AXIS_BELOW`]) the probability axis is
/// logarithmic, down to a floor a decade and a half under the smallest limit or positive
/// value; an estimate or bound of 0 is drawn on the floor (the axis says so).
///
/// # Errors
/// A plotters drawing error.
pub fn probability_plot(
    title: &str,
    points: &[ProbabilityPoint],
    limits: &[Mark],
    band_label: &str,
    size: (u32, u32),
) -> anyhow::Result<String> {
    let (mut x0, mut x1) = range_of(points.iter().map(|p| p.rpm), 0.05);
    if points.len() == 1 {
        x0 = points[0].rpm * 0.9;
        x1 = points[0].rpm * 1.1;
    }
    let top = points
        .iter()
        .map(|p| p.high)
        .chain(limits.iter().map(|m| m.at))
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max)
        .max(1e-3);
    let log = !limits.is_empty() && limits.iter().all(|m| m.at > 0.0 && m.at <= LOG_AXIS_BELOW);
    svg_of(size, |root| {
        let mut builder = ChartBuilder::on(root);
        builder
            .caption(title, (FONT, 14))
            .margin(8)
            .margin_right(14)
            .x_label_area_size(40)
            .y_label_area_size(58);
        if log {
            let smallest = points
                .iter()
                .flat_map(|p| [p.low, p.estimate, p.high])
                .chain(limits.iter().map(|m| m.at))
                .filter(|v| *v > 0.0 && v.is_finite())
                .fold(f64::INFINITY, f64::min);
            let floor = (smallest / 30.0).clamp(1e-15, 1e-2);
            // Headroom for the legend: a decade and a half above the highest whisker (above
            // a probability of 1 too, where the axis carries no labels).
            let ymax = (top * 30.0).max(floor * 1e3);
            let mut chart = builder
                .build_cartesian_2d(x0..x1, (floor..ymax).log_scale())
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("camshaft speed (rpm)")
                .y_desc("probability (-), log axis; 0 on the floor")
                .x_labels(6)
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| {
                    if *v > 1.0 + 1e-9 {
                        String::new()
                    } else if *v >= 0.01 {
                        tick(*v)
                    } else {
                        format!("{v:.0e}")
                    }
                })
                .light_line_style(RGBColor(246, 246, 246))
                .bold_line_style(RGBColor(215, 215, 215))
                .label_style((FONT, 11))
                .axis_desc_style((FONT, 12))
                .draw()
                .map_err(err)?;
            let lift = |v: f64| if v > floor { v } else { floor };
            draw_probability(&mut chart, points, limits, band_label, (x0, x1), &lift)?;
            draw_legend(&mut chart)?;
        } else {
            // Headroom for the legend box (upper right) above the highest whisker.
            let ymax = top * 1.6;
            let mut chart = builder.build_cartesian_2d(x0..x1, 0.0..ymax).map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("camshaft speed (rpm)")
                .y_desc("probability (-)")
                .x_labels(6)
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .light_line_style(RGBColor(246, 246, 246))
                .bold_line_style(RGBColor(215, 215, 215))
                .label_style((FONT, 11))
                .axis_desc_style((FONT, 12))
                .draw()
                .map_err(err)?;
            draw_probability(&mut chart, points, limits, band_label, (x0, x1), &|v| v)?;
            draw_legend(&mut chart)?;
        }
        Ok(())
    })
}

/// Limits at or below this probability get a logarithmic axis in [`probability_plot`]:
/// on a linear axis a limit of 1e-3 sits on the floor beside an interval of 1e-2.
pub const LOG_AXIS_BELOW: f64 = 0.02;

/// The series of [`probability_plot`] on either axis; `y` maps a probability to the
/// axis (the log axis lifts 0 to its floor).
fn draw_probability<'a, DB, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    points: &[ProbabilityPoint],
    limits: &[Mark],
    band_label: &str,
    (x0, x1): (f64, f64),
    y: &dyn Fn(f64) -> f64,
) -> anyhow::Result<()>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64>,
{
    if points.len() > 1 {
        let mut poly: Vec<(f64, f64)> = points.iter().map(|p| (p.rpm, y(p.high))).collect();
        poly.extend(points.iter().rev().map(|p| (p.rpm, y(p.low))));
        chart
            .draw_series(std::iter::once(Polygon::new(
                poly,
                colour::BARS.mix(0.35).filled(),
            )))
            .map_err(err)?
            .label(band_label)
            .legend(|(x, y)| {
                Rectangle::new(
                    [(x, y - 5), (x + 18, y + 5)],
                    colour::BARS.mix(0.5).filled(),
                )
            });
    }
    for p in points {
        let dx = (x1 - x0) * 0.012;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(p.rpm, y(p.low)), (p.rpm, y(p.high))],
                colour::NOMINAL.stroke_width(2),
            )))
            .map_err(err)?;
        for v in [p.low, p.high] {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(p.rpm - dx, y(v)), (p.rpm + dx, y(v))],
                    colour::NOMINAL.stroke_width(2),
                )))
                .map_err(err)?;
        }
    }
    let anno = chart
        .draw_series(
            points
                .iter()
                .map(|p| Circle::new((p.rpm, y(p.estimate)), 4, colour::NOMINAL.filled())),
        )
        .map_err(err)?;
    anno.label(if points.len() > 1 {
        "estimate".to_string()
    } else {
        format!("estimate, bar: {band_label}")
    })
    .legend(|(x, y)| Circle::new((x + 9, y), 4, colour::NOMINAL.filled()));
    if points.len() > 1 {
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|p| (p.rpm, y(p.estimate))),
                colour::NOMINAL.stroke_width(1),
            ))
            .map_err(err)?;
    }
    for m in limits {
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x0, y(m.at)), (x1, y(m.at))],
                6,
                4,
                m.colour.stroke_width(2),
            ))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                m.label.clone(),
                (x0 + 0.01 * (x1 - x0), y(m.at)),
                (FONT, 11)
                    .into_font()
                    .color(&m.colour)
                    .pos(Pos::new(HPos::Left, VPos::Bottom)),
            )))
            .map_err(err)?;
    }
    Ok(())
}

/// One bar of a tornado chart.
#[derive(Debug, Clone)]
pub struct TornadoBar {
    /// Tolerance name.
    pub label: String,
    /// Standardised regression coefficient (bar).
    pub src: f64,
    /// Spearman rank correlation (dot), when defined.
    pub spearman: Option<f64>,
    /// Share of the explained variance, %.
    pub contribution_pct: f64,
}

/// Draws a tornado chart: bars of the standardised regression coefficient, largest on
/// top, with the rank correlation as a dot and the contribution as text.
///
/// # Errors
/// A plotters drawing error.
pub fn tornado(title: &str, bars: &[TornadoBar], width: u32) -> anyhow::Result<String> {
    let n = bars.len().max(1);
    let height = 70 + 26 * n as u32 + 40;
    let label_w = bars
        .iter()
        .map(|b| b.label.chars().count())
        .max()
        .unwrap_or(10)
        .clamp(10, 40) as u32
        * 7
        + 12;
    let xm = bars
        .iter()
        .flat_map(|b| [b.src.abs(), b.spearman.unwrap_or(0.0).abs()])
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max)
        .max(0.05)
        * 1.35;
    let names: Vec<String> = bars.iter().map(|b| b.label.clone()).collect();
    svg_of((width, height), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 14))
            .margin(8)
            .margin_right(14)
            .x_label_area_size(40)
            .y_label_area_size(label_w)
            .build_cartesian_2d(-xm..xm, -0.5..(n as f64 - 0.5))
            .map_err(err)?;
        let namer = |v: &f64| {
            let i = v.round();
            if (v - i).abs() > 1e-6 || i < 0.0 {
                return String::new();
            }
            // Row 0 at the top: the largest bar.
            let k = n - 1 - i as usize;
            names.get(k).cloned().unwrap_or_default()
        };
        chart
            .configure_mesh()
            .x_desc("standardised regression coefficient (-)")
            .y_labels(n * 2 + 1)
            .y_label_formatter(&namer)
            .x_label_formatter(&|v| tick(*v))
            .disable_y_mesh()
            .light_line_style(RGBColor(246, 246, 246))
            .bold_line_style(RGBColor(215, 215, 215))
            .label_style((FONT, 11))
            .axis_desc_style((FONT, 12))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, -0.5), (0.0, n as f64 - 0.5)],
                BLACK.stroke_width(1),
            )))
            .map_err(err)?;
        for (k, b) in bars.iter().enumerate() {
            let y = (n - 1 - k) as f64;
            let c = if b.src >= 0.0 {
                colour::MIN_MARGIN
            } else {
                colour::NOMINAL
            };
            let v = if b.src.is_finite() { b.src } else { 0.0 };
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(0.0, y - 0.32), (v, y + 0.32)],
                    c.mix(0.75).filled(),
                )))
                .map_err(err)?;
            if let Some(s) = b.spearman.filter(|s| s.is_finite()) {
                chart
                    .draw_series(std::iter::once(Circle::new((s, y), 3, BLACK.filled())))
                    .map_err(err)?;
            }
            let (x, hpos) = if v >= 0.0 {
                (v.max(b.spearman.unwrap_or(0.0)) + xm * 0.03, HPos::Left)
            } else {
                (v.min(b.spearman.unwrap_or(0.0)) - xm * 0.03, HPos::Right)
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{:.1} %", b.contribution_pct),
                    (x, y),
                    (FONT, 11)
                        .into_font()
                        .color(&BLACK)
                        .pos(Pos::new(hpos, VPos::Center)),
                )))
                .map_err(err)?;
        }
        Ok(())
    })
}

/// One set of order amplitudes (a train) for the spectrum chart.
#[derive(Debug, Clone)]
pub struct OrderSeries {
    /// Legend entry.
    pub label: String,
    /// Amplitude per order 1..=K, m/s².
    pub amplitudes: Vec<f64>,
    /// Colour.
    pub colour: RGBColor,
}

/// Draws the order spectrum of valve acceleration: the variants' median as bars with a
/// whisker to their P99.865, each traced train as markers joined by a line, and the
/// natural frequencies as vertical lines at their order `f / (camshaft rpm / 60)`.
///
/// # Errors
/// A plotters drawing error.
pub fn order_spectrum(
    title: &str,
    median: &[f64],
    p_tail: &[f64],
    trains: &[OrderSeries],
    natural_orders: &[Mark],
    x_max: f64,
    size: (u32, u32),
) -> anyhow::Result<String> {
    let ymax = median
        .iter()
        .chain(p_tail)
        .chain(trains.iter().flat_map(|t| t.amplitudes.iter()))
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max)
        .max(1e-9)
        * 1.3;
    svg_of(size, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 16))
            .margin(8)
            .margin_right(16)
            .x_label_area_size(42)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..x_max, 0.0..ymax)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("camshaft order (-)")
            .y_desc("valve acceleration amplitude (m/s²)")
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .light_line_style(RGBColor(246, 246, 246))
            .bold_line_style(RGBColor(215, 215, 215))
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 13))
            .draw()
            .map_err(err)?;
        if !median.is_empty() {
            chart
                .draw_series(median.iter().enumerate().map(|(i, m)| {
                    let k = (i + 1) as f64;
                    Rectangle::new(
                        [(k - 0.3, 0.0), (k + 0.3, *m)],
                        colour::BARS.mix(0.8).filled(),
                    )
                }))
                .map_err(err)?
                .label("variants: median (bar), P99.865 (whisker)")
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 18, y + 5)], colour::BARS.filled())
                });
            chart
                .draw_series(
                    p_tail
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| v.is_finite())
                        .map(|(i, t)| {
                            let k = (i + 1) as f64;
                            PathElement::new(
                                vec![(k, median.get(i).copied().unwrap_or(0.0)), (k, *t)],
                                BLACK.stroke_width(1),
                            )
                        }),
                )
                .map_err(err)?;
            chart
                .draw_series(
                    p_tail
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| v.is_finite())
                        .map(|(i, t)| {
                            let k = (i + 1) as f64;
                            PathElement::new(
                                vec![(k - 0.15, *t), (k + 0.15, *t)],
                                BLACK.stroke_width(1),
                            )
                        }),
                )
                .map_err(err)?;
        }
        for t in trains {
            let c = t.colour;
            let pts: Vec<(f64, f64)> = t
                .amplitudes
                .iter()
                .enumerate()
                .filter(|(_, a)| a.is_finite())
                .map(|(i, a)| ((i + 1) as f64, *a))
                .collect();
            // Orders are discrete: markers only, no line joining them.
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 3, c.filled())))
                .map_err(err)?
                .label(t.label.clone())
                .legend(move |(x, y)| Circle::new((x + 9, y), 3, c.filled()));
        }
        for (i, m) in natural_orders.iter().enumerate() {
            if m.at > x_max {
                continue;
            }
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(m.at, 0.0), (m.at, ymax)],
                    5,
                    4,
                    m.colour.stroke_width(1),
                ))
                .map_err(err)?;
            let hpos = if m.at > x_max * 0.8 {
                HPos::Right
            } else {
                HPos::Left
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    m.label.clone(),
                    (m.at, ymax * (0.6 - 0.07 * (i % 4) as f64)),
                    (FONT, 11)
                        .into_font()
                        .color(&m.colour)
                        .pos(Pos::new(hpos, VPos::Top)),
                )))
                .map_err(err)?;
        }
        draw_legend(&mut chart)?;
        Ok(())
    })
}

/// Turns a standalone SVG document into markup for inline use in HTML: drops the
/// `xmlns` attribute (HTML parses inline SVG without it, and the report holds no URL),
/// makes it scale to its container, and gives it an accessible name.
pub fn inline(svg: &str, label: &str) -> String {
    let s = svg.replacen(" xmlns=\"http://www.w3.org/2000/svg\"", "", 1);
    let mut out = String::with_capacity(s.len() + 64);
    if let Some(i) = s.find("<svg ") {
        out.push_str(&s[..i]);
        out.push_str("<svg class=\"chart\" role=\"img\" aria-label=\"");
        out.push_str(&super::html::esc(label));
        out.push_str("\" ");
        // Keep viewBox; drop the fixed pixel size so CSS sizes the chart.
        let rest = &s[i + 5..];
        let rest = strip_attr(rest, "width");
        let rest = strip_attr(&rest, "height");
        out.push_str(&rest);
    } else {
        out.push_str(&s);
    }
    out
}

fn strip_attr(s: &str, name: &str) -> String {
    let pat = format!("{name}=\"");
    let end_of_tag = s.find('>').unwrap_or(s.len());
    if let Some(i) = s[..end_of_tag].find(&pat) {
        if let Some(j) = s[i + pat.len()..].find('"') {
            let mut o = String::with_capacity(s.len());
            o.push_str(&s[..i]);
            o.push_str(s[i + pat.len() + j + 1..].trim_start());
            return o;
        }
    }
    s.to_string()
}
