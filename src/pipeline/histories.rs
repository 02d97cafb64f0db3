//! Time histories of a finished run, for the report: recorded by the run, kept in its
//! folder, never integrated again when the report is rendered.
//!
//! Contract: [`record`] takes a [`RunOutput`] and integrates, at each history speed
//! ([`history_speeds`]), the nominal train, the variants that decide each criterion
//! ([`TrainRole`]) and a bounded, evenly spread subset of the ok variants (at most
//! `[study] history_band_variants`, default [`DEFAULT_BAND_VARIANTS`]) on the CPU
//! integrator, eight to a block with every lane recorded
//! ([`crate::integrate::cpu::integrate_block_recorded`]): a variant's results do not depend
//! on the block it shares, so its history is the one `valvetol trace` records for it
//! alone. From them it keeps, per sample: each drawn train's channels ([`channels`]), the
//! P1–P99 band of the subset per channel, the kinematic reference of the nominal rigid
//! train (lift, velocity, acceleration) and the spring margin of seed 003, eq 10 (spring
//! force against inertia force, reduced to the valve). A variant's metrics are the run's
//! own; the nominal train's are computed as a run would.
//!
//! [`Histories::write`] stores them in a run folder as `traces/index.json` (what was
//! recorded, metrics, sample counts) and `traces/series.f32` (every series as
//! little-endian `f32`, in the order [`Histories::series_mut`] visits them; 7 significant
//! digits, ample for drawing and a quarter of CSV's size); [`Histories::read`] reads them
//! back and checks that the data file holds exactly what the index lists.

use std::collections::BTreeMap;
use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::output::RunOutput;
use crate::integrate::cpu::{self, Recording};
use crate::integrate::plan::CamErrors;
use crate::integrate::SpringMarginLaw;
use crate::metrics::registry as metric;
use crate::metrics::Status;
use crate::model::network::{Network, Role};
use crate::study::CriterionTarget;

/// Samples recorded per camshaft revolution (≈ 0.15° of cam angle): fine enough for
/// every plotted feature; `valvetol trace --every 1` records every integration step.
pub const SAMPLES_PER_REVOLUTION: usize = 2400;

/// At most this many speeds get histories by default (the critical ones when a study has
/// more; `[study] history_camshaft_rpm` / `history_engine_rpm` choose others).
pub const MAX_HISTORY_SPEEDS: usize = 3;

/// Variants in the P1–P99 band by default (`[study] history_band_variants`): enough for
/// the band's edges to be the 1st and 99th percentiles of a sample that size (by
/// interpolation between order statistics), few enough that the band costs eight blocks
/// per speed.
pub const DEFAULT_BAND_VARIANTS: usize = 64;

/// At most this many variants are drawn as curves per speed (besides the nominal train):
/// the ones deciding the criteria, one per criterion, first in study order.
pub const MAX_DRAWN_VARIANTS: usize = 7;

/// Format of `traces/index.json`.
pub const HISTORIES_FORMAT: u32 = 1;

/// Lower and upper percentile of the band.
pub const BAND_PERCENTILES: (f64, f64) = (0.01, 0.99);

/// Every history of a run.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Histories {
    /// [`HISTORIES_FORMAT`].
    pub format: u32,
    /// The valve's coordinate.
    pub valve_coordinate: String,
    /// The cam contact element.
    pub cam_contact: String,
    /// Every monitored contact.
    pub contacts: Vec<String>,
    /// Orders of valve acceleration among the metrics.
    pub orders: usize,
    /// The per-train series, in storage order.
    pub channels: Vec<Channel>,
    /// The band's size asked for (`[study] history_band_variants`).
    pub band_variants_asked: usize,
    /// One entry per history speed, slowest first.
    pub speeds: Vec<SpeedHistories>,
}

/// One recorded series of every train.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Channel {
    /// Identifier (`valve_lift_mm`, `cam_contact_force_n`, …).
    pub id: String,
    /// What it is, with its unit, for an axis: `valve lift (mm)`.
    pub label: String,
}

/// Histories at one speed.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct SpeedHistories {
    /// Camshaft speed, rpm.
    pub camshaft_rpm: f64,
    /// Integration steps between samples.
    pub record_every_steps: usize,
    /// Samples per series.
    pub samples: usize,
    /// The drawn trains: the nominal first, then the deciding variants.
    pub trains: Vec<TrainHistory>,
    /// Variants in the band (0: no band, fewer than two ok variants).
    pub band_variants: usize,
    /// Cam angle since the start of the measured revolutions, deg.
    #[serde(skip)]
    pub cam_angle_deg: Vec<f32>,
    /// Kinematic (rigid-train) valve lift of the nominal train, mm.
    #[serde(skip)]
    pub kinematic_lift_mm: Vec<f32>,
    /// Kinematic valve velocity, m/s.
    #[serde(skip)]
    pub kinematic_velocity_m_s: Vec<f32>,
    /// Kinematic valve acceleration, m/s².
    #[serde(skip)]
    pub kinematic_acceleration_m_s2: Vec<f32>,
    /// Spring force available (plus gas force) at the kinematic lift, N; NaN where the
    /// valve is seated (seed 003, eq 10).
    #[serde(skip)]
    pub spring_force_n: Vec<f32>,
    /// Inertia force of the train reduced to the valve, `m_eff·(−κ_v·ḧ)`, N, where the
    /// train decelerates (where it asks the spring to hold it on the cam); NaN elsewhere.
    #[serde(skip)]
    pub inertia_force_n: Vec<f32>,
    /// Band edges per channel: (P1, P99) over the band variants.
    #[serde(skip)]
    pub band: Vec<(Vec<f32>, Vec<f32>)>,
}

/// One drawn train.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct TrainHistory {
    /// Variant index; None for the nominal train.
    pub variant: Option<u64>,
    /// Why it is drawn (empty for the nominal train).
    pub roles: Vec<TrainRole>,
    /// `ok` / `diverged` / `failed`.
    pub status: String,
    /// Its metrics (None where non-finite).
    pub metrics: BTreeMap<String, Option<f64>>,
    /// One series per channel.
    #[serde(skip)]
    pub series: Vec<Vec<f32>>,
}

/// Why a variant is drawn.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct TrainRole {
    /// The criterion it decides, if any.
    pub criterion: Option<String>,
    /// What about it decides: `its P99.865 of seating_velocity_m_s`.
    pub why: String,
}

impl SpeedHistories {
    /// Visits every series in storage order.
    fn series_mut(&mut self, channels: usize, f: &mut dyn FnMut(&mut Vec<f32>)) {
        f(&mut self.cam_angle_deg);
        f(&mut self.kinematic_lift_mm);
        f(&mut self.kinematic_velocity_m_s);
        f(&mut self.kinematic_acceleration_m_s2);
        f(&mut self.spring_force_n);
        f(&mut self.inertia_force_n);
        for t in &mut self.trains {
            t.series.resize(channels, Vec::new());
            for s in &mut t.series {
                f(s);
            }
        }
        if self.band_variants > 0 {
            self.band.resize(channels, (Vec::new(), Vec::new()));
            for (lo, hi) in &mut self.band {
                f(lo);
                f(hi);
            }
        }
    }
}

impl Histories {
    /// Visits every series in storage order.
    pub fn series_mut(&mut self, f: &mut dyn FnMut(&mut Vec<f32>, usize)) {
        let nch = self.channels.len();
        for s in &mut self.speeds {
            let n = s.samples;
            s.series_mut(nch, &mut |v| f(v, n));
        }
    }

    /// The channel index of `id`.
    pub fn channel(&self, id: &str) -> Option<usize> {
        self.channels.iter().position(|c| c.id == id)
    }

    /// Writes `dir/traces/index.json` and `dir/traces/series.f32` (the data first,
    /// the index last: an index lists complete data).
    ///
    /// # Errors
    /// I/O errors, naming the file.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        let hdir = dir.join("traces");
        std::fs::create_dir_all(&hdir)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", hdir.display()))?;
        let index = hdir.join("index.json");
        std::fs::remove_file(&index).ok();
        let mut bytes = Vec::new();
        let mut copy = self.clone();
        copy.series_mut(&mut |v, n| {
            for i in 0..n {
                bytes.extend_from_slice(&v.get(i).copied().unwrap_or(f32::NAN).to_le_bytes());
            }
        });
        super::outdir::write_atomic(&hdir.join("series.f32"), &bytes)?;
        super::outdir::write_atomic(&index, &serde_json::to_vec_pretty(self)?)
    }

    /// Reads what [`Histories::write`] wrote; `Ok(None)` when the folder holds none (or
    /// only the trace CSVs of an older valvetol).
    ///
    /// # Errors
    /// A malformed index, or a data file that does not hold what the index lists.
    pub fn read(dir: &Path) -> anyhow::Result<Option<Histories>> {
        let hdir = dir.join("traces");
        let ip = hdir.join("index.json");
        let text = match std::fs::read_to_string(&ip) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => anyhow::bail!("cannot read {}: {e}", ip.display()),
        };
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", ip.display()))?;
        // An older valvetol listed trace CSVs here, without a format: no histories of
        // this kind (the report says so rather than refusing the run).
        if value.get("format").is_none() && value.get("traces").is_some() {
            return Ok(None);
        }
        let mut h: Histories =
            serde_json::from_value(value).map_err(|e| anyhow::anyhow!("{}: {e}", ip.display()))?;
        if h.format != HISTORIES_FORMAT {
            anyhow::bail!(
                "{}: format {} where this valvetol reads {HISTORIES_FORMAT}: rerun the study",
                ip.display(),
                h.format
            );
        }
        let dp = hdir.join("series.f32");
        let bytes =
            std::fs::read(&dp).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", dp.display()))?;
        let mut at = 0usize;
        let mut short = false;
        h.series_mut(&mut |v, n| {
            let end = at + 4 * n;
            match bytes.get(at..end) {
                Some(b) => {
                    *v = b
                        .chunks_exact(4)
                        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                        .collect();
                }
                None => short = true,
            }
            at = end;
        });
        if short || at != bytes.len() {
            anyhow::bail!(
                "{} holds {} bytes where {} lists {at}: the files do not belong together; rerun the study",
                dp.display(),
                bytes.len(),
                ip.display()
            );
        }
        Ok(Some(h))
    }
}

/// The name of the cam contact: the element with the cam-contact role, else the first
/// monitored contact.
pub fn cam_contact_name(out: &RunOutput) -> Option<String> {
    cam_contact_of(&out.model, &out.layout)
}

/// [`cam_contact_name`] of a model.
pub fn cam_contact_of(
    model: &crate::model::Model,
    layout: &crate::metrics::MetricLayout,
) -> Option<String> {
    let net = &model.nominal;
    let contacts: Vec<usize> = layout.contacts.iter().map(|c| c.element).collect();
    contacts
        .iter()
        .find(|i| net.elements[**i].role == Role::CamContact)
        .or(contacts.first())
        .map(|i| net.elements[*i].name.clone())
}

/// The channels recorded for every train of `net`: valve lift, its deviation from the
/// train's own kinematic lift, valve velocity and acceleration, every monitored contact's
/// force, the seat's and the valve spring's force.
pub fn channels(out: &RunOutput) -> Vec<Channel> {
    channel_list(&out.model, &out.layout)
}

fn channel_list(
    model: &crate::model::Model,
    layout: &crate::metrics::MetricLayout,
) -> Vec<Channel> {
    let ch = |id: String, label: String| Channel { id, label };
    let mut v = vec![
        ch("valve_lift_mm".into(), "valve lift (mm)".into()),
        ch(
            "lift_deviation_um".into(),
            "dynamic − kinematic valve lift (µm)".into(),
        ),
        ch("valve_velocity_m_s".into(), "valve velocity (m/s)".into()),
        ch(
            "valve_acceleration_m_s2".into(),
            "valve acceleration (m/s²)".into(),
        ),
    ];
    let net = &model.nominal;
    for c in &layout.contacts {
        let name = &net.elements[c.element].name;
        v.push(ch(format!("{name}_force_n"), format!("{name} force (N)")));
    }
    for role in [Role::Seat, Role::ValveSpring] {
        if let Some(s) = net.find_role(role) {
            let name = &net.elements[s].name;
            let id = format!("{name}_force_n");
            if !v.iter().any(|c| c.id == id) {
                v.push(ch(id, format!("{name} force (N)")));
            }
        }
    }
    v
}

/// The speeds (indices into `out.plans`) that get histories: those the study names
/// (`[study] history_camshaft_rpm` / `history_engine_rpm`); else every speed when there
/// are at most [`MAX_HISTORY_SPEEDS`], else the one with the smallest cam-contact force,
/// the one with the highest peak cam-contact force, and the highest speed.
pub fn history_speeds(out: &RunOutput) -> Vec<usize> {
    let n = out.plans.len();
    if let Some(asked) = &out.study.history_camshaft_rpm {
        return (0..n)
            .filter(|&i| {
                asked
                    .iter()
                    .any(|r| (r - out.plans[i].camshaft_rpm).abs() < 1e-9)
            })
            .collect();
    }
    if n <= MAX_HISTORY_SPEEDS {
        return (0..n).collect();
    }
    let cam = cam_contact_name(out).unwrap_or_default();
    let extreme = |metric: &str, lowest: bool| -> Option<usize> {
        let mi = out.layout.index(metric)?;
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
                    -vals.fold(f64::NEG_INFINITY, f64::max)
                };
                v.is_finite().then_some((si, v))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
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

/// Samples a history takes every this many integration steps.
pub fn record_every(steps_per_revolution: usize) -> usize {
    (steps_per_revolution / SAMPLES_PER_REVOLUTION).max(1)
}

/// The variants (indices into `out.variants`) deciding each criterion at speed `si`,
/// with why, merged where one variant decides several; without criteria, the variants
/// with the smallest and with the highest peak cam-contact force.
pub fn deciding_variants(out: &RunOutput, si: usize) -> Vec<(usize, Vec<TrainRole>)> {
    let layout = &out.layout;
    let results = &out.results[si];
    let rpm = out.plans[si].camshaft_rpm;
    let ok: Vec<usize> = (0..out.variants.len())
        .filter(|&i| results[i].status == Status::Ok)
        .collect();
    let mut picks: Vec<(usize, TrainRole)> = Vec::new();
    // The variant at level p of metric `mi` among the ok ones (weighted by the
    // likelihood ratio where the study samples from a proposal): the order statistic
    // nearest to the quantile the verdict estimates.
    let at_level = |mi: usize, p: f64| -> Option<usize> {
        let mut v: Vec<(f64, f64, usize)> = ok
            .iter()
            .map(|&i| (results[i].metrics[mi], out.variants[i].draw.weight, i))
            .filter(|x| x.0.is_finite())
            .collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.2.cmp(&b.2)));
        let total: f64 = v.iter().map(|x| x.1).sum();
        if out.study.design.rare_event.is_some() && total > 0.0 {
            let mut c = 0.0;
            for x in &v {
                c += x.1;
                if c / total >= p {
                    return Some(x.2);
                }
            }
            return v.last().map(|x| x.2);
        }
        let h = (v.len() - 1) as f64 * p.clamp(0.0, 1.0);
        Some(v[(h.round() as usize).min(v.len() - 1)].2)
    };
    for c in &out.study.criteria {
        if !c.speeds_camshaft_rpm.is_empty()
            && !c.speeds_camshaft_rpm.iter().any(|s| (s - rpm).abs() < 1e-9)
        {
            continue;
        }
        match &c.target {
            CriterionTarget::Quantile { metric, quantile } => {
                if let Some(i) = layout.index(metric).and_then(|mi| at_level(mi, *quantile)) {
                    picks.push((
                        i,
                        TrainRole {
                            criterion: Some(c.name.clone()),
                            why: format!(
                                "its P{} of {metric}",
                                crate::stats::quantile_key(*quantile)
                                    .trim_start_matches('p')
                                    .replace('_', ".")
                            ),
                        },
                    ));
                }
            }
            CriterionTarget::Probability { event } => {
                let Some(mi) = layout.index(event) else {
                    continue;
                };
                let with: Vec<usize> = ok
                    .iter()
                    .copied()
                    .filter(|&i| results[i].metrics[mi] == 1.0)
                    .collect();
                if let Some(&i) = with.first() {
                    picks.push((
                        i,
                        TrainRole {
                            criterion: Some(c.name.clone()),
                            why: format!("the first of the {} variants with {event}", with.len()),
                        },
                    ));
                }
            }
        }
    }
    if out.study.criteria.is_empty() {
        let cam = cam_contact_name(out).unwrap_or_default();
        for (metric, p, why) in [
            (
                metric::CONTACT_FORCE_MIN.of(&cam),
                0.0,
                format!("smallest {cam} force"),
            ),
            (
                metric::CONTACT_FORCE_MAX.of(&cam),
                1.0,
                format!("peak {cam} force"),
            ),
        ] {
            if let Some(i) = layout.index(&metric).and_then(|mi| at_level(mi, p)) {
                picks.push((
                    i,
                    TrainRole {
                        criterion: None,
                        why,
                    },
                ));
            }
        }
    }
    let mut merged: Vec<(usize, Vec<TrainRole>)> = Vec::new();
    for (i, role) in picks {
        if let Some(k) = merged.iter().position(|(j, _)| *j == i) {
            merged[k].1.push(role);
        } else if merged.len() < MAX_DRAWN_VARIANTS {
            merged.push((i, vec![role]));
        }
    }
    merged
}

/// The band's variants at speed `si`: all ok variants when there are at most `limit`,
/// else `limit` of them evenly spread over the sample (variant order).
pub fn band_variants(out: &RunOutput, si: usize, limit: usize) -> Vec<usize> {
    let ok: Vec<usize> = (0..out.variants.len())
        .filter(|&i| {
            out.results[si][i].status == Status::Ok && out.variants[i].setup_error.is_none()
        })
        .collect();
    if ok.len() <= limit {
        return ok;
    }
    (0..limit).map(|k| ok[k * ok.len() / limit]).collect()
}

fn metrics_map(out: &RunOutput, metrics: &[f64]) -> BTreeMap<String, Option<f64>> {
    out.layout
        .metrics
        .iter()
        .zip(metrics)
        .map(|(d, v)| (d.name.clone(), v.is_finite().then_some(*v)))
        .collect()
}

/// The channels of one recording (see [`channels`]), as `f32`.
fn series_of(net: &Network, ids: &[Channel], r: &Recording) -> Vec<Vec<f32>> {
    let valve = net.valve;
    let kv = net.coordinates[valve].kinematic_ratio;
    ids.iter()
        .map(|c| {
            let s: Vec<f64> = match c.id.as_str() {
                "valve_lift_mm" => r.position.iter().map(|p| p[valve] * 1e3).collect(),
                "lift_deviation_um" => r
                    .position
                    .iter()
                    .zip(&r.cam_lift)
                    .map(|(p, h)| (p[valve] - (kv * h - net.valve_lash).max(0.0)) * 1e6)
                    .collect(),
                "valve_velocity_m_s" => r.velocity.iter().map(|v| v[valve]).collect(),
                "valve_acceleration_m_s2" => r.acceleration.iter().map(|a| a[valve]).collect(),
                id => match id
                    .strip_suffix("_force_n")
                    .and_then(|name| net.find_element(name))
                {
                    Some(e) => r.force.iter().map(|f| f[e]).collect(),
                    None => vec![f64::NAN; r.time.len()],
                },
            };
            s.into_iter().map(|x| x as f32).collect()
        })
        .collect()
}

/// Fills the cam angle, the kinematic reference of `net`'s rigid train and its spring
/// margin into `speed`, at its samples' cam points: sample m is step settle + m·every,
/// whose excitation point is 2·SUBSTEPS·(m·every mod N) (the settling steps are whole
/// revolutions).
fn kinematic_reference(
    speed: &mut SpeedHistories,
    net: &Network,
    exc: &crate::integrate::plan::Excitation,
) {
    let plan = &exc.plan;
    let every = speed.record_every_steps.max(1);
    let kv = net.coordinates[net.valve].kinematic_ratio;
    let law = SpringMarginLaw::of(net);
    let step_angle_deg = plan.step_angle().to_degrees();
    for m in 0..speed.samples {
        let p = exc.step_points(m * every)[0];
        // Off its seat only where the cam has taken up the clearance.
        let open = kv * p.lift - net.valve_lash > 0.0;
        let lift = (kv * p.lift - net.valve_lash).max(0.0);
        speed
            .cam_angle_deg
            .push(((m * every) as f64 * step_angle_deg) as f32);
        speed.kinematic_lift_mm.push((lift * 1e3) as f32);
        speed
            .kinematic_velocity_m_s
            .push(if open { kv * p.lift_rate } else { 0.0 } as f32);
        speed
            .kinematic_acceleration_m_s2
            .push(if open { kv * p.lift_accel } else { 0.0 } as f32);
        // The inertia force asks for spring force only where the train decelerates.
        let (fs, fi) = match law.map(|l| l.at(p)).filter(|x| x.lift > 0.0) {
            Some(x) if x.inertia_force > 0.0 => (x.spring_force as f32, x.inertia_force as f32),
            Some(x) => (x.spring_force as f32, f32::NAN),
            None => (f32::NAN, f32::NAN),
        };
        speed.spring_force_n.push(fs);
        speed.inertia_force_n.push(fi);
    }
}

/// The histories of one train alone (`valvetol trace`): `trace` recorded at `every`
/// steps, with the kinematic reference of the nominal train; no band.
///
/// # Errors
/// A speed the step rule rejects.
pub fn single(
    study: &crate::study::Study,
    model: &crate::model::Model,
    trace: &crate::integrate::trace::Trace,
) -> anyhow::Result<Histories> {
    let plan = crate::integrate::plan::plan_for_study(study, model, trace.camshaft_rpm)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let exc = model.excitation(&plan, study.profile_error_order);
    let layout = &crate::metrics::MetricLayout::of_model(study, model);
    let ids = channel_list(model, layout);
    let series = series_of(&trace.network, &ids, &trace.recording);
    let samples = trace.recording.time.len();
    let metrics = layout
        .metrics
        .iter()
        .zip(&trace.metrics)
        .map(|(d, v)| (d.name.clone(), v.is_finite().then_some(*v)))
        .collect();
    let mut speed = SpeedHistories {
        camshaft_rpm: trace.camshaft_rpm,
        record_every_steps: trace.recording.every.max(1),
        samples,
        trains: vec![TrainHistory {
            variant: trace.variant,
            roles: Vec::new(),
            status: trace.status.as_str().into(),
            metrics,
            series,
        }],
        ..Default::default()
    };
    kinematic_reference(&mut speed, &model.nominal, &exc);
    Ok(Histories {
        format: HISTORIES_FORMAT,
        valve_coordinate: model.nominal.coordinates[model.nominal.valve].name.clone(),
        cam_contact: cam_contact_of(model, layout).unwrap_or_default(),
        contacts: contact_names(model, layout),
        orders: layout.orders,
        channels: ids,
        band_variants_asked: 0,
        speeds: vec![speed],
    })
}

/// What `valvetol trace` records of one train: its CSV (every coordinate and force,
/// [`crate::integrate::trace::trace_csv`]), its histories ([`single`]) and what was asked.
#[derive(Debug, Clone)]
pub struct SingleTrace {
    /// The trace CSV.
    pub csv: Vec<u8>,
    /// The histories of the train alone.
    pub histories: Histories,
    /// Integration steps between samples.
    pub every: usize,
    /// `ok` / `diverged`.
    pub status: String,
}

/// Integrates one train (`variant` None: nominal) at `camshaft_rpm`, recording every
/// `every` steps (None: [`SAMPLES_PER_REVOLUTION`] a revolution), for `valvetol trace`.
///
/// # Errors
/// A model that cannot be built, a speed the step rule rejects, a variant that cannot be
/// set up.
pub fn trace_one(
    study: &crate::study::Study,
    variant: Option<u64>,
    camshaft_rpm: f64,
    every: Option<usize>,
) -> anyhow::Result<SingleTrace> {
    let model = crate::model::Model::new(study).map_err(|e| anyhow::anyhow!("{e}"))?;
    let every = match every {
        Some(e) => e,
        None => {
            let p = crate::integrate::plan::plan_for_study(study, &model, camshaft_rpm)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            record_every(p.steps_per_revolution)
        }
    };
    let t = crate::integrate::trace::trace(study, &model, variant, camshaft_rpm, every)
        .map_err(|e| anyhow::anyhow!(e))?;
    Ok(SingleTrace {
        csv: crate::integrate::trace::trace_csv(&t)?,
        histories: single(study, &model, &t)?,
        every,
        status: t.status.as_str().into(),
    })
}

fn contact_names(
    model: &crate::model::Model,
    layout: &crate::metrics::MetricLayout,
) -> Vec<String> {
    layout
        .contacts
        .iter()
        .map(|c| model.nominal.elements[c.element].name.clone())
        .collect()
}

/// One train to integrate: a variant (index into `out.variants`) or the nominal train.
type Job = Option<usize>;

/// Records the histories of `out` (see the module contract).
///
/// # Errors
/// [`super::interrupt::Interrupted`] when a signal asked the run to stop (checked
/// between speeds).
pub fn record(out: &RunOutput) -> anyhow::Result<Histories> {
    let model = &out.model;
    let layout = &out.layout;
    let ids = channels(out);
    let limit = out
        .study
        .history_band_variants
        .unwrap_or(DEFAULT_BAND_VARIANTS);
    let mut speeds = Vec::new();
    for si in history_speeds(out) {
        super::interrupt::check()?;
        let plan = &out.plans[si];
        let exc = out.table(si);
        let every = record_every(plan.steps_per_revolution);
        let deciding = deciding_variants(out, si);
        let band = if limit >= 2 {
            band_variants(out, si, limit)
        } else {
            Vec::new()
        };
        let mut jobs: Vec<Job> = vec![None];
        for i in deciding.iter().map(|d| d.0).chain(band.iter().copied()) {
            if !jobs.contains(&Some(i)) {
                jobs.push(Some(i));
            }
        }
        // The recorded variants set up again (the run keeps only their draws).
        let prepared: std::collections::HashMap<usize, crate::integrate::PreparedVariant> = jobs
            .par_iter()
            .filter_map(|j| j.map(|i| (i, out.prepared(i))))
            .collect();
        let recorded: Vec<(Job, Status, Vec<f64>, Recording)> = jobs
            .par_chunks(cpu::block_width(&model.nominal))
            .flat_map_iter(|block| {
                let net_of = |j: &Job| match j {
                    None => &model.nominal,
                    Some(i) => &prepared[i].network,
                };
                let nets: Vec<&Network> = block.iter().map(net_of).collect();
                let errs: Vec<CamErrors> = block
                    .iter()
                    .map(|j| j.map_or_else(CamErrors::default, |i| prepared[&i].errors))
                    .collect();
                let init: Vec<&[f64]> = block
                    .iter()
                    .map(|j| match j {
                        None => model.equilibrium.u.as_slice(),
                        Some(i) => prepared[i].initial_u.as_slice(),
                    })
                    .collect();
                let mut recs: Vec<Recording> = block
                    .iter()
                    .map(|_| Recording {
                        every,
                        ..Default::default()
                    })
                    .collect();
                let r = cpu::integrate_block_recorded(&nets, &errs, &init, &exc, layout, &mut recs);
                block
                    .iter()
                    .copied()
                    .zip(r)
                    .zip(recs)
                    .map(|((j, (s, m)), rec)| (j, s, m, rec))
                    .collect::<Vec<_>>()
            })
            .collect();
        // Every recording of the speed has the same samples unless one diverged and
        // stopped early; the band and the drawn series are cut to the shortest ok one.
        let samples = recorded
            .iter()
            .filter(|r| r.1 == Status::Ok)
            .map(|r| r.3.time.len())
            .min()
            .unwrap_or(0);
        let find = |j: Job| recorded.iter().find(|r| r.0 == j);
        let train = |j: Job, roles: Vec<TrainRole>| -> Option<TrainHistory> {
            let (_, status, metrics, rec) = find(j)?;
            let net = j.map_or(&model.nominal, |i| &prepared[&i].network);
            let metrics = match j {
                // The run's own metrics: what the verdicts were made from.
                Some(i) => out.results[si][i].metrics.clone(),
                None => {
                    let mut m = metrics.clone();
                    if *status == Status::Ok {
                        m[layout.safety_factor] =
                            crate::integrate::spring_safety_factor(&model.nominal, &exc);
                    }
                    m
                }
            };
            let status = match j {
                Some(i) => out.results[si][i].status,
                None => *status,
            };
            let mut series = series_of(net, &ids, rec);
            for s in &mut series {
                s.resize(samples, f32::NAN);
            }
            Some(TrainHistory {
                variant: j.map(|i| out.variants[i].draw.index),
                roles,
                status: status.as_str().into(),
                metrics: metrics_map(out, &metrics),
                series,
            })
        };
        let mut trains: Vec<TrainHistory> = train(None, Vec::new()).into_iter().collect();
        trains.extend(
            deciding
                .into_iter()
                .filter_map(|(i, roles)| train(Some(i), roles)),
        );
        // The band: P1 and P99 per sample over the band variants' recordings.
        let band_recs: Vec<Vec<Vec<f32>>> = band
            .iter()
            .filter_map(|&i| {
                let r = find(Some(i))?;
                (r.1 == Status::Ok).then(|| series_of(&prepared[&i].network, &ids, &r.3))
            })
            .collect();
        let band_n = if band_recs.len() >= 2 {
            band_recs.len()
        } else {
            0
        };
        let band_edges: Vec<(Vec<f32>, Vec<f32>)> = if band_n > 0 {
            (0..ids.len())
                .map(|c| {
                    let mut lo = Vec::with_capacity(samples);
                    let mut hi = Vec::with_capacity(samples);
                    let mut col = Vec::with_capacity(band_n);
                    for k in 0..samples {
                        col.clear();
                        col.extend(
                            band_recs
                                .iter()
                                .map(|s| f64::from(s[c][k]))
                                .filter(|x| x.is_finite()),
                        );
                        col.sort_by(f64::total_cmp);
                        let q = |p| crate::stats::quantile_sorted(&col, p) as f32;
                        lo.push(q(BAND_PERCENTILES.0));
                        hi.push(q(BAND_PERCENTILES.1));
                    }
                    (lo, hi)
                })
                .collect()
        } else {
            Vec::new()
        };
        let mut speed = SpeedHistories {
            camshaft_rpm: plan.camshaft_rpm,
            record_every_steps: every,
            samples,
            trains,
            band_variants: band_n,
            band: band_edges,
            ..Default::default()
        };
        kinematic_reference(&mut speed, &model.nominal, &exc);
        speeds.push(speed);
    }
    speeds.sort_by(|a, b| a.camshaft_rpm.total_cmp(&b.camshaft_rpm));
    Ok(Histories {
        format: HISTORIES_FORMAT,
        valve_coordinate: model.nominal.coordinates[model.nominal.valve].name.clone(),
        cam_contact: cam_contact_name(out).unwrap_or_default(),
        contacts: contact_names(model, layout),
        orders: layout.orders,
        channels: ids,
        band_variants_asked: limit,
        speeds,
    })
}
