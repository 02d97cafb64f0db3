//! Drawing the time histories a run recorded, and `valvetol trace`'s files.
//!
//! Contract: [`history_charts`] draws the histories of one speed
//! ([`crate::pipeline::histories::SpeedHistories`], recorded by the run and read from its
//! folder or handed over in memory) — nothing here integrates or computes a statistic;
//! the only arithmetic is presentational (folding the cam angle onto 0–360°,
//! decimation). [`write_single_trace`] writes what `valvetol trace` asks for: the trace
//! CSV and JSON of one train and its charts.

use std::path::{Path, PathBuf};

use plotters::style::RGBColor;

use super::charts::{self, colour, Band, Line, LinePlot, Mark};
use super::write_atomic;
use crate::metrics::registry as metric;
use crate::pipeline::histories::{self, Histories, SpeedHistories, TrainHistory};
use crate::study::Study;

/// Samples recorded per camshaft revolution (see
/// [`crate::pipeline::histories::SAMPLES_PER_REVOLUTION`]).
pub const SAMPLES_PER_REVOLUTION: usize = histories::SAMPLES_PER_REVOLUTION;

/// Speed formatted for file names and headings: `800`, `812.5`.
pub fn rpm_label(rpm: f64) -> String {
    let s = format!("{rpm:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// How a drawn train is named and coloured.
pub struct TrainStyle {
    /// Legend entry (short).
    pub label: String,
    /// Colour.
    pub colour: RGBColor,
}

/// The legend name of a train: `nominal`, `variant 131, deciding “seating velocity”`.
pub fn train_label(t: &TrainHistory) -> String {
    match t.variant {
        None => "nominal".into(),
        Some(i) => {
            let decides: Vec<String> = t
                .roles
                .iter()
                .filter_map(|r| r.criterion.as_ref().map(|c| format!("“{c}”")))
                .collect();
            let other: Vec<&str> = t
                .roles
                .iter()
                .filter(|r| r.criterion.is_none())
                .map(|r| r.why.as_str())
                .collect();
            let mut s = format!("variant {i}");
            if !decides.is_empty() {
                s += &format!(", deciding {}", decides.join(", "));
            }
            if !other.is_empty() {
                s += &format!(" ({})", other.join(", "));
            }
            s
        }
    }
}

/// Colours of the drawn trains, in order: the nominal train, then the deciding variants.
pub fn train_colour(k: usize, t: &TrainHistory) -> RGBColor {
    if t.variant.is_none() {
        return colour::NOMINAL;
    }
    const C: [RGBColor; 7] = [
        colour::MIN_MARGIN,
        colour::PEAK_FORCE,
        colour::EXTRA[0],
        colour::EXTRA[1],
        colour::EXTRA[2],
        colour::EXTRA[3],
        colour::EXTRA[5],
    ];
    C[(k.saturating_sub(1)) % C.len()]
}

/// One drawn history chart.
pub struct HistoryChart {
    /// Stable identifier (`valve_lift`, …), used for file names and element ids.
    pub id: &'static str,
    /// Caption (what is drawn; the heading of the speed is not repeated).
    pub caption: String,
    /// Accessible label.
    pub label: String,
    /// SVG document.
    pub svg: String,
}

/// Splits (angle, value) samples into one polyline per cam revolution, the angle folded
/// to 0–360°, each decimated for drawing. A non-finite value ends a piece.
fn per_revolution(angle: &[f32], values: &[f32]) -> Vec<Vec<(f64, f64)>> {
    let mut segs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut rev = i64::MIN;
    let mut broken = true;
    for (a, v) in angle.iter().zip(values) {
        let (a, v) = (f64::from(*a), f64::from(*v));
        if !a.is_finite() || !v.is_finite() {
            broken = true;
            continue;
        }
        let r = (a / 360.0).floor() as i64;
        if r != rev || broken {
            segs.push(Vec::new());
            rev = r;
            broken = false;
        }
        if let Some(s) = segs.last_mut() {
            s.push((a - 360.0 * r as f64, v));
        }
    }
    segs.into_iter()
        .filter(|s| s.len() > 1)
        .map(|s| charts::decimate(&s, 1800))
        .collect()
}

/// [`per_revolution`] for a band's two edges.
fn band_per_revolution(angle: &[f32], lo: &[f32], hi: &[f32]) -> Vec<Vec<(f64, f64, f64)>> {
    let mut segs: Vec<Vec<(f64, f64, f64)>> = Vec::new();
    let mut rev = i64::MIN;
    for ((a, l), h) in angle.iter().zip(lo).zip(hi) {
        let (a, l, h) = (f64::from(*a), f64::from(*l), f64::from(*h));
        if !(a.is_finite() && l.is_finite() && h.is_finite()) {
            continue;
        }
        let r = (a / 360.0).floor() as i64;
        if r != rev {
            segs.push(Vec::new());
            rev = r;
        }
        if let Some(s) = segs.last_mut() {
            s.push((a - 360.0 * r as f64, l, h));
        }
    }
    segs.into_iter()
        .map(|s| charts::decimate_band(&s, 900))
        .collect()
}

const ANGLE: &str = "cam angle (deg)";

/// The history charts of one speed (each titled with what it shows and the speed, once): valve lift (with the kinematic reference), its
/// deviation from the kinematic lift, valve velocity and acceleration (each with the
/// kinematic reference), the cam-contact force, the spring margin (spring force against
/// the inertia force, seed 003 eq 10) and every contact force of train `detail`. Each
/// draws the trains of `speed` in `styles` and, where the run recorded one, the P1–P99
/// band of its sampled variants.
///
/// # Errors
/// A plotters drawing error.
pub fn history_charts(
    h: &Histories,
    speed: &SpeedHistories,
    styles: &[TrainStyle],
    detail: usize,
) -> anyhow::Result<Vec<HistoryChart>> {
    let frame = SpeedFrame::new(h, speed, styles);
    let mut out = Vec::new();
    out.extend(frame.channel_chart(
        "valve_lift",
        "Valve lift",
        "valve_lift_mm",
        Some(&speed.kinematic_lift_mm),
        Vec::new(),
    )?);
    out.extend(frame.channel_chart(
        "lift_deviation",
        "Dynamic minus kinematic valve lift",
        "lift_deviation_um",
        None,
        Vec::new(),
    )?);
    out.extend(frame.channel_chart(
        "valve_velocity",
        "Valve velocity",
        "valve_velocity_m_s",
        Some(&speed.kinematic_velocity_m_s),
        Vec::new(),
    )?);
    out.extend(frame.channel_chart(
        "valve_acceleration",
        "Valve acceleration",
        "valve_acceleration_m_s2",
        Some(&speed.kinematic_acceleration_m_s2),
        Vec::new(),
    )?);
    out.extend(frame.cam_contact_chart()?);
    out.extend(frame.spring_margin_chart()?);
    out.extend(frame.contact_forces_chart(detail)?);
    Ok(out)
}

/// Size of every history chart, px.
const HISTORY_SIZE: (u32, u32) = (900, 300);
/// Cam-angle range of every history chart, deg.
const HISTORY_X_RANGE: Option<(f64, f64)> = Some((0.0, 360.0));

/// What the history charts of one speed share: the recorded channels, the speed's
/// trains and band, their styles and the heading naming the speed.
struct SpeedFrame<'a> {
    h: &'a Histories,
    speed: &'a SpeedHistories,
    styles: &'a [TrainStyle],
    heading: String,
}

impl<'a> SpeedFrame<'a> {
    /// The frame of `speed`, with its heading.
    fn new(h: &'a Histories, speed: &'a SpeedHistories, styles: &'a [TrainStyle]) -> Self {
        let heading = format!(
            "{} rpm camshaft ({} rpm engine)",
            rpm_label(speed.camshaft_rpm),
            rpm_label(2.0 * speed.camshaft_rpm)
        );
        SpeedFrame {
            h,
            speed,
            styles,
            heading,
        }
    }

    /// A chart title: what it shows, then the speed.
    fn titled(&self, what: &str) -> String {
        format!("{what} — {}", self.heading)
    }

    /// The P1–P99 band of channel `ch`, where the run recorded one.
    fn band_of(&self, ch: Option<usize>) -> Vec<Band> {
        let speed = self.speed;
        let band_label = format!("P1–P99 band over {} sampled variants", speed.band_variants);
        match (ch, speed.band_variants > 0) {
            (Some(c), true) => speed
                .band
                .get(c)
                .map(|(lo, hi)| Band {
                    label: band_label,
                    segments: band_per_revolution(&speed.cam_angle_deg, lo, hi),
                    colour: colour::BARS,
                })
                .into_iter()
                .collect(),
            _ => Vec::new(),
        }
    }

    /// One line per train of channel `ch`, in the trains' styles.
    fn lines_of(&self, ch: Option<usize>) -> Vec<Line> {
        let Some(c) = ch else { return Vec::new() };
        self.speed
            .trains
            .iter()
            .zip(self.styles)
            .filter_map(|(t, s)| {
                t.series.get(c).map(|v| Line {
                    label: s.label.clone(),
                    segments: per_revolution(&self.speed.cam_angle_deg, v),
                    colour: s.colour,
                    dashed: false,
                })
            })
            .collect()
    }

    /// The dashed kinematic reference line of `v`.
    fn kinematic(&self, v: &[f32]) -> Line {
        Line {
            label: "kinematic (rigid nominal train)".into(),
            segments: per_revolution(&self.speed.cam_angle_deg, v),
            colour: colour::KINEMATIC,
            dashed: true,
        }
    }

    /// The caption's sentence on the band (empty without one).
    fn band_note(&self) -> String {
        if self.speed.band_variants > 0 {
            format!(
                "; shaded: the P1–P99 band per sample over {} variants spread evenly over the sample",
                self.speed.band_variants
            )
        } else {
            String::new()
        }
    }

    /// The chart of one recorded channel (none when the run did not record it): the
    /// trains, the band and the kinematic `reference` if given.
    fn channel_chart(
        &self,
        id: &'static str,
        what: &str,
        channel: &str,
        reference: Option<&[f32]>,
        hmarks: Vec<Mark>,
    ) -> anyhow::Result<Option<HistoryChart>> {
        let ch = self.h.channel(channel);
        let Some(c) = ch else { return Ok(None) };
        let mut lines = Vec::new();
        if let Some(r) = reference {
            lines.push(self.kinematic(r));
        }
        lines.extend(self.lines_of(ch));
        let y_desc = self.h.channels[c].label.clone();
        let svg = charts::line_plot(&LinePlot {
            title: self.titled(what),
            x_desc: ANGLE.into(),
            y_desc,
            lines,
            bands: self.band_of(ch),
            hmarks,
            x_range: HISTORY_X_RANGE,
            size: HISTORY_SIZE,
            ..Default::default()
        })?;
        Ok(Some(HistoryChart {
            id,
            caption: format!(
                "{what}: the nominal train and the variants deciding the criteria{}{}.",
                if reference.is_some() {
                    "; dashed: the kinematic reference of the rigid nominal train"
                } else {
                    ""
                },
                self.band_note()
            ),
            label: what.to_string(),
            svg,
        }))
    }

    /// The cam-contact force chart, with the line where contact is lost (none without a
    /// cam contact).
    fn cam_contact_chart(&self) -> anyhow::Result<Option<HistoryChart>> {
        let h = self.h;
        if h.cam_contact.is_empty() {
            return Ok(None);
        }
        self.channel_chart(
            "cam_contact_force",
            &format!("{} force", h.cam_contact),
            &format!("{}_force_n", h.cam_contact),
            None,
            vec![Mark {
                at: 0.0,
                label: "0 N: contact lost".into(),
                colour: colour::LIMIT,
                dashed: true,
            }],
        )
    }

    /// The spring margin chart (none when the run recorded no spring force).
    fn spring_margin_chart(&self) -> anyhow::Result<Option<HistoryChart>> {
        let speed = self.speed;
        let ang = &speed.cam_angle_deg;
        // Spring margin: the force the spring has against the force the train's inertia
        // asks of it, where the valve is off its seat.
        if !speed.spring_force_n.iter().any(|v| v.is_finite()) {
            return Ok(None);
        }
        let sf = speed.trains.first().and_then(|t| {
            t.metrics
                .get(metric::SPRING_SAFETY_FACTOR.named())
                .copied()
                .flatten()
        });
        let lines = vec![
            Line {
                label: "spring force available (preload + rate × lift, + gas)".into(),
                segments: per_revolution(ang, &speed.spring_force_n),
                colour: colour::NOMINAL,
                dashed: false,
            },
            Line {
                label: "inertia force where the train decelerates, m_eff × deceleration".into(),
                segments: per_revolution(ang, &speed.inertia_force_n),
                colour: colour::MIN_MARGIN,
                dashed: false,
            },
        ];
        let what = "Spring force against inertia force (spring margin)";
        let svg = charts::line_plot(&LinePlot {
            title: self.titled(what),
            x_desc: ANGLE.into(),
            y_desc: "force reduced to the valve (N)".into(),
            lines,
            hmarks: vec![Mark {
                at: 0.0,
                label: String::new(),
                colour: colour::MEDIAN,
                dashed: true,
            }],
            x_range: HISTORY_X_RANGE,
            size: HISTORY_SIZE,
            ..Default::default()
        })?;
        Ok(Some(HistoryChart {
            id: "spring_margin",
            caption: format!(
                "{what} of the rigid nominal train while the valve is open (seed 003, eq 10): the spring holds the train on \
                 the cam where its force exceeds the inertia force; the smallest ratio over the decelerating part is the \
                 kinematic spring safety factor{}.",
                match sf {
                    Some(v) => format!(", here {}", super::html::num_sig(Some(v), 3)),
                    None => String::new(),
                }
            ),
            label: what.into(),
            svg,
        }))
    }

    /// Every monitored contact force of train `detail` (none without that train).
    fn contact_forces_chart(&self, detail: usize) -> anyhow::Result<Option<HistoryChart>> {
        let h = self.h;
        let (Some(t), Some(st)) = (self.speed.trains.get(detail), self.styles.get(detail)) else {
            return Ok(None);
        };
        // Every force channel but the valve's kinematic ones: the monitored contacts, the
        // seat and the valve spring.
        let names: Vec<String> = h
            .channels
            .iter()
            .filter_map(|c| c.id.strip_suffix("_force_n").map(str::to_string))
            .collect();
        let lines: Vec<Line> = names
            .iter()
            .filter_map(|n| {
                let c = h.channel(&format!("{n}_force_n"))?;
                t.series.get(c).map(|v| (n, v))
            })
            .enumerate()
            .map(|(i, (n, v))| Line {
                label: n.clone(),
                segments: per_revolution(&self.speed.cam_angle_deg, v),
                colour: if i == 0 {
                    st.colour
                } else {
                    colour::EXTRA[(i - 1) % colour::EXTRA.len()]
                },
                dashed: n.contains("spring"),
            })
            .collect();
        let what = format!("Contact forces of {}", st.label);
        let svg = charts::line_plot(&LinePlot {
            title: self.titled(&what),
            x_desc: ANGLE.into(),
            y_desc: "force (N)".into(),
            lines,
            hmarks: vec![Mark {
                at: 0.0,
                label: String::new(),
                colour: colour::LIMIT,
                dashed: true,
            }],
            x_range: HISTORY_X_RANGE,
            size: HISTORY_SIZE,
            ..Default::default()
        })?;
        Ok(Some(HistoryChart {
            id: "contact_forces",
            caption: format!(
                "{what}: every monitored contact, the seat and the valve spring (dashed)."
            ),
            label: what,
            svg,
        }))
    }
}

/// The styles of the trains of `speed`, in order.
pub fn styles(speed: &SpeedHistories) -> Vec<TrainStyle> {
    speed
        .trains
        .iter()
        .enumerate()
        .map(|(k, t)| TrainStyle {
            label: train_label(t),
            colour: train_colour(k, t),
        })
        .collect()
}

/// `valvetol trace`: writes the train `t` recorded ([`histories::trace_one`]) into
/// `dir/trace.csv`, `dir/trace.json` (what was traced and its metrics) and one SVG per
/// history chart; returns the files written.
///
/// # Errors
/// I/O errors.
pub fn write_single_trace(
    study: &Study,
    t: &histories::SingleTrace,
    dir: &Path,
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    let mut files = Vec::new();
    let csv_path = dir.join("trace.csv");
    write_atomic(&csv_path, &t.csv)?;
    files.push(csv_path);
    let h = &t.histories;
    let speed = h
        .speeds
        .first()
        .ok_or_else(|| anyhow::anyhow!("the trace recorded no speed"))?;
    let train = speed
        .trains
        .first()
        .ok_or_else(|| anyhow::anyhow!("the trace recorded no train"))?;
    let meta = serde_json::json!({
        "study_name": study.name,
        "study_file": study.file.display().to_string(),
        "seed": study.seed,
        "variant": train.variant,
        "camshaft_rpm": speed.camshaft_rpm,
        "engine_rpm": 2.0 * speed.camshaft_rpm,
        "record_every_steps": t.every,
        "status": t.status,
        "valve_coordinate": h.valve_coordinate,
        "cam_contact": h.cam_contact,
        "contacts": h.contacts,
        "metrics": train.metrics,
    });
    let jp = dir.join("trace.json");
    write_atomic(&jp, &serde_json::to_vec_pretty(&meta)?)?;
    files.push(jp);
    let st = styles(speed);
    for c in history_charts(h, speed, &st, 0)? {
        if c.id == "cam_contact_force" {
            continue; // one train: the contact-forces chart already holds it
        }
        let p = dir.join(format!("{}.svg", c.id));
        write_atomic(&p, c.svg.as_bytes())?;
        files.push(p);
    }
    Ok(files)
}
