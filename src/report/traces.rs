//! Time histories for the report and for `valvetol trace`.
//!
//! Contract: [`write_traces`] picks, at the speeds the report shows, the nominal train and
//! the worst variants — smallest cam-contact force margin (lowest `{cam}_force_min_n` of
//! the ok variants) and highest peak cam-contact force (`{cam}_force_max_n`) — records each
//! with [`crate::integrate::trace::trace`] (the run's own integrator and preparation), and
//! writes `DIR/traces/*.csv` plus `DIR/traces/index.json` (written last: what it lists is
//! complete). [`write_single_trace`] does the same for one train and adds SVG plots.
//! [`history_charts`] draws histories read back from trace CSVs; it is shared by both.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use plotters::style::RGBColor;

use super::charts::{self, colour, Line, LinePlot, Mark};
use super::data::{TraceEntry, TraceIndex, TraceTable};
use super::write_atomic;
use crate::integrate::trace::{trace, trace_csv, Trace};
use crate::metrics::registry as metric;
use crate::metrics::Status;
use crate::model::network::Role;
use crate::model::Model;
use crate::runner::RunOutput;
use crate::study::Study;

/// Samples recorded per camshaft revolution (≈ 0.15° of cam angle): fine enough for every
/// plotted feature at about 2 MB of CSV per revolution; `valvetol trace --every 1`
/// records every integration step.
pub const SAMPLES_PER_REVOLUTION: usize = 2400;

/// At most this many speeds get time histories in the report (the critical ones when a
/// study has more).
pub const MAX_TRACE_SPEEDS: usize = 3;

/// Speed formatted for file names and headings: `800`, `812.5`.
pub fn rpm_label(rpm: f64) -> String {
    let s = format!("{rpm:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn every_for(steps_per_revolution: usize) -> usize {
    (steps_per_revolution / SAMPLES_PER_REVOLUTION).max(1)
}

fn cam_contact_name(model: &Model) -> Option<String> {
    let net = &model.nominal;
    let contacts: Vec<usize> = model.layout.contacts.iter().map(|c| c.element).collect();
    contacts
        .iter()
        .find(|i| net.elements[**i].role == Role::CamContact)
        .or(contacts.first())
        .map(|i| net.elements[*i].name.clone())
}

fn contact_names(model: &Model) -> Vec<String> {
    model
        .layout
        .contacts
        .iter()
        .map(|c| model.nominal.elements[c.element].name.clone())
        .collect()
}

fn metrics_map(model: &Model, t: &Trace) -> BTreeMap<String, Option<f64>> {
    model
        .layout
        .metrics
        .iter()
        .zip(&t.metrics)
        .map(|(d, v)| (d.name.clone(), v.is_finite().then_some(*v)))
        .collect()
}

/// The speeds (indices into `out.plans`) whose histories the report shows: all when there
/// are at most [`MAX_TRACE_SPEEDS`], else the one with the smallest cam-contact force, the
/// one with the highest peak cam-contact force, and the highest speed.
pub fn trace_speeds(out: &RunOutput) -> Vec<usize> {
    let n = out.plans.len();
    if n <= MAX_TRACE_SPEEDS {
        return (0..n).collect();
    }
    let cam = cam_contact_name(&out.model).unwrap_or_default();
    let extreme = |metric: &str, lowest: bool| -> Option<usize> {
        let mi = out.model.layout.index(metric)?;
        (0..n)
            .filter_map(|si| {
                let vals = out.results[si]
                    .iter()
                    .filter(|r| r.status == Status::Ok)
                    .map(|r| r.metrics[mi])
                    .filter(|v| v.is_finite());
                let v = if lowest {
                    vals.fold(f64::INFINITY, f64::min)
                } else {
                    vals.fold(f64::NEG_INFINITY, f64::max)
                };
                v.is_finite().then_some((si, v))
            })
            .min_by(|a, b| {
                if lowest {
                    a.1.total_cmp(&b.1)
                } else {
                    b.1.total_cmp(&a.1)
                }
            })
            .map(|x| x.0)
    };
    let fastest = (0..n).max_by(|a, b| {
        out.plans[*a]
            .camshaft_rpm
            .total_cmp(&out.plans[*b].camshaft_rpm)
    });
    let mut v: Vec<usize> = [
        extreme(&metric::CONTACT_FORCE_MIN.of(&cam), true),
        extreme(&metric::CONTACT_FORCE_MAX.of(&cam), false),
        fastest,
    ]
    .into_iter()
    .flatten()
    .collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// Records the report's histories into `dir/traces/` and returns the index written.
///
/// # Errors
/// I/O errors, or a trace that cannot be set up (named).
pub fn write_traces(out: &RunOutput, dir: &Path) -> anyhow::Result<TraceIndex> {
    let tdir = dir.join("traces");
    std::fs::create_dir_all(&tdir)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", tdir.display()))?;
    // Remove what a previous run in this folder recorded (only the files it listed).
    let ip = tdir.join("index.json");
    if let Ok(old) = std::fs::read_to_string(&ip) {
        if let Ok(old) = serde_json::from_str::<TraceIndex>(&old) {
            std::fs::remove_file(&ip).ok();
            for t in old.traces {
                if !t.file.contains('/') && !t.file.contains('\\') {
                    std::fs::remove_file(tdir.join(&t.file)).ok();
                }
            }
        }
    }
    let model = &out.model;
    let cam = cam_contact_name(model).unwrap_or_default();
    let i_min = model.layout.index(&metric::CONTACT_FORCE_MIN.of(&cam));
    let i_max = model.layout.index(&metric::CONTACT_FORCE_MAX.of(&cam));
    let mut entries = Vec::new();
    for si in trace_speeds(out) {
        let plan = &out.plans[si];
        let rpm = plan.camshaft_rpm;
        let pick = |mi: Option<usize>, lowest: bool| -> Option<u64> {
            let mi = mi?;
            out.results[si]
                .iter()
                .zip(&out.variants)
                .filter(|(r, _)| r.status == Status::Ok && r.metrics[mi].is_finite())
                .min_by(|(a, _), (b, _)| {
                    if lowest {
                        a.metrics[mi].total_cmp(&b.metrics[mi])
                    } else {
                        b.metrics[mi].total_cmp(&a.metrics[mi])
                    }
                })
                .map(|(_, v)| v.draw.index)
        };
        let mut wanted: Vec<(Option<u64>, &str)> = vec![(None, "nominal")];
        if let Some(v) = pick(i_min, true) {
            wanted.push((Some(v), "min_margin"));
        }
        if let Some(v) = pick(i_max, false) {
            wanted.push((Some(v), "peak_force"));
        }
        let mut merged: Vec<(Option<u64>, Vec<String>)> = Vec::new();
        for (v, role) in wanted {
            match merged.iter_mut().find(|(w, _)| *w == v) {
                Some((_, roles)) => roles.push(role.into()),
                None => merged.push((v, vec![role.into()])),
            }
        }
        for (variant, roles) in merged {
            // A signal asked the run to stop: it stops between histories.
            crate::interrupt::check()?;
            let t = trace(
                &out.study,
                model,
                variant,
                rpm,
                every_for(plan.steps_per_revolution),
            )
            .map_err(|e| anyhow::anyhow!("trace at {} rpm: {e}", rpm_label(rpm)))?;
            let file = match variant {
                None => format!("{}rpm_nominal.csv", rpm_label(rpm)),
                Some(i) => format!("{}rpm_variant{i}.csv", rpm_label(rpm)),
            };
            write_atomic(&tdir.join(&file), &trace_csv(&t)?)?;
            entries.push(TraceEntry {
                file,
                variant,
                camshaft_rpm: rpm,
                roles,
                status: t.status.as_str().into(),
                metrics: metrics_map(model, &t),
            });
        }
    }
    let index = TraceIndex {
        valve_coordinate: model.nominal.coordinates[model.nominal.valve].name.clone(),
        cam_contact: cam,
        contacts: contact_names(model),
        orders: model.layout.orders,
        traces: entries,
    };
    write_atomic(&ip, &serde_json::to_vec_pretty(&index)?)?;
    Ok(index)
}

/// One train of a history chart.
pub struct Train<'a> {
    /// Legend entry.
    pub label: String,
    /// Colour.
    pub colour: RGBColor,
    /// The recorded history.
    pub table: &'a TraceTable,
}

/// One drawn history chart.
pub struct HistoryChart {
    /// Stable identifier (`valve_lift`, …), used for file names and element ids.
    pub id: &'static str,
    /// Caption.
    pub title: String,
    /// SVG document.
    pub svg: String,
}

/// Splits (angle, value) samples into one polyline per cam revolution, the angle folded
/// to 0–360°, each decimated for drawing.
fn per_revolution(angle: &[f64], values: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut segs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut rev = i64::MIN;
    for (a, v) in angle.iter().zip(values) {
        if !a.is_finite() || !v.is_finite() {
            continue;
        }
        let r = (a / 360.0).floor() as i64;
        if r != rev {
            segs.push(Vec::new());
            rev = r;
        }
        if let Some(s) = segs.last_mut() {
            s.push((a - 360.0 * r as f64, *v));
        }
    }
    segs.into_iter()
        .map(|s| charts::decimate(&s, 1800))
        .collect()
}

const ANGLE: &str = "cam angle (deg)";

/// The history charts of `trains` (the first is the reference whose kinematic lift is
/// drawn): valve lift kinematic vs dynamic, their difference, valve velocity and
/// acceleration, the cam-contact force of every train, and every monitored contact force
/// of `detail` (an index into `trains`).
///
/// # Errors
/// A plotters drawing error.
pub fn history_charts(
    trains: &[Train],
    valve: &str,
    cam_contact: &str,
    contacts: &[String],
    detail: usize,
    heading: &str,
) -> anyhow::Result<Vec<HistoryChart>> {
    let mut out = Vec::new();
    let empty: Vec<f64> = Vec::new();
    let col = |t: &TraceTable, name: &str| t.col(name).map(<[f64]>::to_vec).unwrap_or_default();
    let size = (900, 300);
    let lines_of = |f: &dyn Fn(&TraceTable) -> Vec<f64>| -> Vec<Line> {
        trains
            .iter()
            .map(|tr| {
                let ang = tr.table.col("cam_angle_deg").unwrap_or(&empty);
                Line {
                    label: tr.label.clone(),
                    segments: per_revolution(ang, &f(tr.table)),
                    colour: tr.colour,
                    dashed: false,
                }
            })
            .collect()
    };
    let xr = Some((0.0, 360.0));
    // 1. Lift.
    let mut lift = Vec::new();
    if let Some(r) = trains.first() {
        lift.push(Line {
            label: "kinematic (rigid train)".into(),
            segments: per_revolution(
                r.table.col("cam_angle_deg").unwrap_or(&empty),
                r.table.col("kinematic_valve_lift_mm").unwrap_or(&empty),
            ),
            colour: colour::KINEMATIC,
            dashed: true,
        });
    }
    lift.extend(lines_of(&|t| col(t, &format!("{valve}_position_mm"))));
    out.push(HistoryChart {
        id: "valve_lift",
        title: format!("Valve lift, kinematic vs dynamic — {heading}"),
        svg: charts::line_plot(&LinePlot {
            title: format!("Valve lift — {heading}"),
            x_desc: ANGLE.into(),
            y_desc: "valve lift (mm)".into(),
            lines: lift,
            x_range: xr,
            size,
            ..Default::default()
        })?,
    });
    // 2. Dynamic − kinematic.
    let dev = lines_of(&|t| {
        let d = col(t, &format!("{valve}_position_mm"));
        let k = col(t, "kinematic_valve_lift_mm");
        d.iter().zip(&k).map(|(d, k)| (d - k) * 1e3).collect()
    });
    out.push(HistoryChart {
        id: "lift_deviation",
        title: format!("Dynamic minus kinematic valve lift — {heading}"),
        svg: charts::line_plot(&LinePlot {
            title: format!("Dynamic − kinematic valve lift — {heading}"),
            x_desc: ANGLE.into(),
            y_desc: "lift deviation (µm)".into(),
            lines: dev,
            x_range: xr,
            size,
            ..Default::default()
        })?,
    });
    // 3. Velocity.
    out.push(HistoryChart {
        id: "valve_velocity",
        title: format!("Valve velocity — {heading}"),
        svg: charts::line_plot(&LinePlot {
            title: format!("Valve velocity — {heading}"),
            x_desc: ANGLE.into(),
            y_desc: "valve velocity (m/s)".into(),
            lines: lines_of(&|t| col(t, &format!("{valve}_velocity_m_s"))),
            x_range: xr,
            size,
            ..Default::default()
        })?,
    });
    // 4. Acceleration.
    out.push(HistoryChart {
        id: "valve_acceleration",
        title: format!("Valve acceleration — {heading}"),
        svg: charts::line_plot(&LinePlot {
            title: format!("Valve acceleration — {heading}"),
            x_desc: ANGLE.into(),
            y_desc: "valve acceleration (m/s²)".into(),
            lines: lines_of(&|t| col(t, &format!("{valve}_acceleration_m_s2"))),
            x_range: xr,
            size,
            ..Default::default()
        })?,
    });
    // 5. Cam-contact force of every train.
    if !cam_contact.is_empty() {
        out.push(HistoryChart {
            id: "cam_contact_force",
            title: format!("{cam_contact} force — {heading}"),
            svg: charts::line_plot(&LinePlot {
                title: format!("{cam_contact} force — {heading}"),
                x_desc: ANGLE.into(),
                y_desc: format!("{cam_contact} force (N)"),
                lines: lines_of(&|t| col(t, &format!("{cam_contact}_force_n"))),
                hmarks: vec![Mark {
                    at: 0.0,
                    label: "0 N: contact lost".into(),
                    colour: colour::LIMIT,
                    dashed: true,
                }],
                x_range: xr,
                size,
                ..Default::default()
            })?,
        });
    }
    // 6. Every monitored contact of one train.
    if let Some(d) = trains.get(detail) {
        let ang = d.table.col("cam_angle_deg").unwrap_or(&empty);
        let lines: Vec<Line> = contacts
            .iter()
            .chain(["seat".to_string(), "valve_spring".to_string()].iter())
            .filter_map(|c| d.table.col(&format!("{c}_force_n")).map(|v| (c, v)))
            .enumerate()
            .map(|(i, (c, v))| Line {
                label: c.clone(),
                segments: per_revolution(ang, v),
                colour: if i == 0 {
                    d.colour
                } else {
                    colour::EXTRA[(i - 1) % colour::EXTRA.len()]
                },
                dashed: c == "valve_spring",
            })
            .collect();
        out.push(HistoryChart {
            id: "contact_forces",
            title: format!("Contact forces of {} — {heading}", d.label),
            svg: charts::line_plot(&LinePlot {
                title: format!("Contact forces, {} — {heading}", d.label),
                x_desc: ANGLE.into(),
                y_desc: "force (N)".into(),
                lines,
                hmarks: vec![Mark {
                    at: 0.0,
                    label: String::new(),
                    colour: colour::LIMIT,
                    dashed: true,
                }],
                x_range: xr,
                size,
                ..Default::default()
            })?,
        });
    }
    Ok(out)
}

/// `valvetol trace`: records one train (`variant` None: nominal) at `camshaft_rpm` into
/// `dir/trace.csv`, `dir/trace.json` (what was traced and its metrics) and one SVG per
/// history chart; returns the files written. `every` None: [`SAMPLES_PER_REVOLUTION`].
///
/// # Errors
/// An invalid speed or variant, or I/O errors.
pub fn write_single_trace(
    study: &Study,
    variant: Option<u64>,
    camshaft_rpm: f64,
    every: Option<usize>,
    dir: &Path,
) -> anyhow::Result<Vec<PathBuf>> {
    let model = Model::new(study).map_err(|e| anyhow::anyhow!("{e}"))?;
    let every = match every {
        Some(e) => e,
        None => {
            let p = crate::integrate::plan::plan_speed(
                camshaft_rpm,
                model.highest_frequency_hz(),
                study.step,
                &crate::integrate::plan::StepRule::default(),
                study.profile_error_order,
                study.revolutions,
                study.settling_revolutions,
                model.theta_start,
            )
            .map_err(|e| anyhow::anyhow!("{e}"))?;
            every_for(p.steps_per_revolution)
        }
    };
    let t = trace(study, &model, variant, camshaft_rpm, every).map_err(|e| anyhow::anyhow!(e))?;
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    let mut files = Vec::new();
    let csv_path = dir.join("trace.csv");
    write_atomic(&csv_path, &trace_csv(&t)?)?;
    files.push(csv_path.clone());
    let cam = cam_contact_name(&model).unwrap_or_default();
    let contacts = contact_names(&model);
    let valve = model.nominal.coordinates[model.nominal.valve].name.clone();
    let meta = serde_json::json!({
        "study_name": study.name,
        "study_file": study.file.display().to_string(),
        "seed": study.seed,
        "variant": variant,
        "camshaft_rpm": camshaft_rpm,
        "engine_rpm": 2.0 * camshaft_rpm,
        "record_every_steps": every,
        "status": t.status.as_str(),
        "valve_coordinate": valve,
        "cam_contact": cam,
        "contacts": contacts,
        "metrics": metrics_map(&model, &t),
    });
    let jp = dir.join("trace.json");
    write_atomic(&jp, &serde_json::to_vec_pretty(&meta)?)?;
    files.push(jp);
    let table = TraceTable::load(&csv_path)?;
    let label = match variant {
        None => "nominal".to_string(),
        Some(i) => format!("variant {i}"),
    };
    let trains = [Train {
        label: label.clone(),
        colour: if variant.is_none() {
            colour::NOMINAL
        } else {
            colour::MIN_MARGIN
        },
        table: &table,
    }];
    let heading = format!("{label}, {} rpm camshaft", rpm_label(camshaft_rpm));
    for c in history_charts(&trains, &valve, &cam, &contacts, 0, &heading)? {
        if c.id == "cam_contact_force" {
            continue; // one train: the contact-forces chart already holds it
        }
        let p = dir.join(format!("{}.svg", c.id));
        write_atomic(&p, c.svg.as_bytes())?;
        files.push(p);
    }
    Ok(files)
}
