//! The metric registry is the one definition of a metric: a row added to it appears in
//! the layout, the `variants.csv` header and rows, `summary.json` (its definitions and
//! per-speed statistics) and both backends' finished metric vectors, with no other code
//! changed; and the rows themselves obey the naming rules the columns promise.

mod common;

use std::path::PathBuf;

use valvetol::analysis;
use valvetol::integrate::{self, gpu};
use valvetol::metrics::registry::{
    self, Finish, MetricSpec, Observed, Quantity, Reduce, Scope, Unit, REGISTRY,
};
use valvetol::metrics::{MetricKind, MetricLayout, Status};
use valvetol::report;
use valvetol::runner::{self, RunOutput};
use valvetol::study::{BackendChoice, Study};

/// A row the shipped registry does not have, reading a quantity the integrators already
/// reduce: the largest valve lift in micrometres.
const VALVE_LIFT_MAX_UM: MetricSpec = MetricSpec {
    scope: Scope::Valve,
    name: "valve_lift_max_um",
    unit: Unit::UM,
    kind: MetricKind::Continuous,
    reduce: Reduce::Max,
    quantity: Quantity::ValveLiftMax,
    finish: Finish::Value,
    observed: Observed::Always,
    doc: "largest valve lift, in micrometres",
};

/// A per-element row: each monitored contact's largest gap in millimetres.
const CONTACT_GAP_MAX_MM: MetricSpec = MetricSpec {
    scope: Scope::Contact,
    name: "{c}_gap_max_mm",
    unit: Unit::MM,
    kind: MetricKind::Continuous,
    reduce: Reduce::Max,
    quantity: Quantity::ContactGapMax,
    finish: Finish::Value,
    observed: Observed::Always,
    doc: "largest gap at the {c} on the event, in millimetres",
};

/// The healthy direct-acting seed study, shortened: 8 variants (one CPU block), its
/// first speed, 2 revolutions with 1 settling, on the CPU.
fn short_run() -> RunOutput {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies/seed000_healthy.toml");
    let mut s = Study::load(&path).expect("seed 000 study");
    s.samples = 8;
    s.auto_samples = None;
    s.sobol_base_samples = None;
    s.backend = BackendChoice::Cpu;
    s.revolutions = 2;
    s.settling_revolutions = 1;
    s.speeds_camshaft_rpm.truncate(1);
    runner::run(s, &|_, _| {}).expect("run")
}

/// The shipped registry plus the two test rows.
fn extended() -> Vec<MetricSpec> {
    let mut reg = REGISTRY.to_vec();
    reg.push(VALVE_LIFT_MAX_UM);
    reg.push(CONTACT_GAP_MAX_MM);
    reg
}

/// `layout` with the shipped layout's spring shear column, where it has one.
fn like(out: &RunOutput, layout: MetricLayout) -> MetricLayout {
    match out.layout.shear_stress_per_newton {
        Some(pa) => layout.with_spring_shear_stress(pa),
        None => layout,
    }
}

/// Relative difference.
fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn a_new_row_reaches_the_layout_both_finishes_variants_csv_and_the_summary() {
    let out = short_run();
    let shipped = &out.layout;
    let reg = extended();
    let layout = like(
        &out,
        MetricLayout::from_registry(&out.model.nominal, out.study.orders, &reg),
    );
    let contacts: Vec<String> = shipped
        .contacts
        .iter()
        .map(|c| out.model.nominal.elements[c.element].name.clone())
        .collect();
    let monitored = shipped
        .contacts
        .iter()
        .filter(|c| c.scope == Scope::Contact)
        .count();
    assert!(monitored >= 1, "the seed study has a cam contact");

    // The layout: one column for the valve row, one per monitored contact, each with the
    // row's unit and its doc expanded for the element; every shipped column kept.
    assert_eq!(layout.len(), shipped.len() + 1 + monitored);
    let lift_um = layout
        .index("valve_lift_max_um")
        .expect("valve_lift_max_um column");
    assert_eq!(layout.metrics[lift_um].unit, "µm");
    let cam_gap_mm = layout
        .index("cam_contact_gap_max_mm")
        .expect("cam_contact_gap_max_mm column");
    assert_eq!(
        layout.metrics[cam_gap_mm].doc,
        "largest gap at the cam_contact on the event, in millimetres"
    );
    for m in &shipped.metrics {
        assert!(layout.index(&m.name).is_some(), "{} kept", m.name);
    }
    assert!(contacts.iter().any(|c| c == "cam_contact"));

    // The CPU finish: the new columns are the existing quantities in the new units; the
    // shipped columns are bit for bit the shipped run's (the same integration).
    let exc = out
        .model
        .excitation(&out.plans[0], out.study.profile_error_order);
    // The run keeps only the draws: the variants set up again, as the run set them up.
    let prepared: Vec<_> = (0..out.variants.len()).map(|i| out.prepared(i)).collect();
    let mut results = integrate::run_speed_cpu(&prepared, &exc, &layout, &|_| {});
    let lift_mm = layout.index("valve_lift_max_mm").unwrap();
    let cam_gap_um = layout.index("cam_contact_max_gap_um").unwrap();
    let mut ok = 0;
    for (vi, (r, shipped_r)) in results.iter_mut().zip(&out.results[0]).enumerate() {
        assert_eq!(r.status, shipped_r.status, "variant {vi}");
        if r.status != Status::Ok {
            continue;
        }
        ok += 1;
        r.metrics[layout.safety_factor] = shipped_r.metrics[shipped.safety_factor];
        for (si, m) in shipped.metrics.iter().enumerate() {
            let v = r.metrics[layout.index(&m.name).unwrap()];
            assert!(
                v.to_bits() == shipped_r.metrics[si].to_bits(),
                "variant {vi}: {} {v} against {}",
                m.name,
                shipped_r.metrics[si]
            );
        }
        // One rounding each way (m → µm, and m → mm → µm): a few ulp apart at most.
        let (um, mm) = (r.metrics[lift_um], r.metrics[lift_mm]);
        assert!(um > 1000.0, "variant {vi}: the valve lifted ({um} µm)");
        assert!(
            rel(um, mm * 1e3) < 1e-14,
            "variant {vi}: {um} µm vs {mm} mm"
        );
        let (gap_mm, gap_um) = (r.metrics[cam_gap_mm], r.metrics[cam_gap_um]);
        assert!(
            (gap_mm * 1e3 - gap_um).abs() <= 1e-14 * gap_um.abs(),
            "variant {vi}: gap {gap_mm} mm vs {gap_um} µm"
        );
    }
    assert!(ok >= 6, "{ok} of 8 variants ok");

    // The GPU finish, where a device is found: the same rows, finished the same way.
    if let Some(ctx) = common::gpu_context() {
        let g = gpu::run_speed_gpu(&ctx, &prepared, &exc, &layout, &|_| {}).expect("gpu");
        for (vi, r) in g.iter().enumerate().filter(|(_, r)| r.status == Status::Ok) {
            let (um, mm) = (r.metrics[lift_um], r.metrics[lift_mm]);
            assert!(um > 1000.0, "variant {vi}: gpu lift {um} µm");
            assert!(
                rel(um, mm * 1e3) < 1e-14,
                "variant {vi}: gpu {um} µm vs {mm} mm"
            );
        }
    }

    // variants.csv and summary.json of a run with this layout carry the new columns.
    let mut run = out.clone();
    run.layout = layout;
    run.results = vec![results];
    let header = report::csv_header(&run);
    let csv = String::from_utf8(report::variants_csv(&run).unwrap()).unwrap();
    let mut rows = csv.lines();
    let first: Vec<&str> = rows.next().unwrap().split(',').collect();
    assert_eq!(first, header);
    let col = header
        .iter()
        .position(|h| h == "valve_lift_max_um")
        .unwrap();
    assert!(header.iter().any(|h| h == "cam_contact_gap_max_mm"));
    let status = header.iter().position(|h| h == "status").unwrap();
    for row in rows {
        let cells: Vec<&str> = row.split(',').collect();
        if cells[status] == "ok" {
            let v: f64 = cells[col].parse().expect("a number in valve_lift_max_um");
            assert!(v > 1000.0);
        }
    }
    let summary = analysis::analyse(&run);
    let stats = serde_json::to_value(
        summary.speeds[0]
            .metrics
            .get("valve_lift_max_um")
            .expect("valve_lift_max_um in the summary's statistics"),
    )
    .unwrap();
    // Its statistics are those of the lift column in mm, a thousand times larger.
    let of_mm = serde_json::to_value(&summary.speeds[0].metrics["valve_lift_max_mm"]).unwrap();
    let (a, b) = (stats["mean"].as_f64(), of_mm["mean"].as_f64());
    assert!(a.is_some() && b.is_some(), "means: {stats} / {of_mm}");
    assert!(rel(a.unwrap(), b.unwrap() * 1e3) < 1e-12, "{a:?} vs {b:?}");
    let file = report::summary_json(&run, &summary, "test");
    let def = file["metrics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == "valve_lift_max_um")
        .expect("valve_lift_max_um in summary.json metrics");
    assert_eq!(def["unit"], "µm");
    assert_eq!(def["kind"], "continuous");
    assert_eq!(def["doc"], "largest valve lift, in micrometres");
}

/// The unit a column name ends with, as `variants.csv` promises ("names carry their
/// unit"), for each unit of the registry.
fn suffixes(unit: &str) -> &'static [&'static str] {
    match unit {
        "-" => &[""],
        "deg" => &["_deg", "_deg_per_rev"],
        "µm" => &["_um"],
        "mm" => &["_mm"],
        "N" => &["_n"],
        "N·m" => &["_nm"],
        "bar" => &["_bar"],
        "MPa" => &["_mpa"],
        "m/s" => &["_m_s"],
        "m/s²" => &["_m_s2"],
        "dB" => &["_db"],
        "rev/min" => &["_rpm"],
        "W" => &["_w"],
        other => panic!("unit {other} has no naming rule here"),
    }
}

#[test]
fn every_row_is_named_for_its_unit_and_summarised_as_its_reduction_says() {
    for s in REGISTRY {
        assert!(
            suffixes(s.unit.symbol).iter().any(|x| s.name.ends_with(x)),
            "{}: unit {} not in its name",
            s.name,
            s.unit.symbol
        );
        // An event is a flag; a flag is an event or (open by design) counted.
        if s.kind == MetricKind::Event {
            assert!(
                matches!(s.reduce, Reduce::Flag | Reduce::Derived),
                "{}: an event reduced as {:?}",
                s.name,
                s.reduce
            );
            assert_eq!(s.unit.symbol, "-", "{}", s.name);
        }
        if s.reduce == Reduce::Flag {
            assert_ne!(s.kind, MetricKind::Continuous, "{}", s.name);
        }
        // A scope's template is the one its instances are named by.
        let per_element = matches!(
            s.scope,
            Scope::Contact | Scope::CoilGap | Scope::DriveContact | Scope::Hydraulic
        );
        assert_eq!(s.name.contains("{c}"), per_element, "{}", s.name);
        assert_eq!(
            s.name.contains("{k}"),
            s.scope == Scope::Order,
            "{}",
            s.name
        );
        // The report finds a column's row again by its name.
        let column = s.of("cam_contact").replace("{k}", "3");
        assert!(s.names(&column), "{column}");
    }
    // Within a scope, no two rows give the same column.
    for (i, a) in REGISTRY.iter().enumerate() {
        for b in &REGISTRY[i + 1..] {
            assert!(
                a.scope != b.scope || a.name != b.name,
                "{} twice in {:?}",
                a.name,
                a.scope
            );
        }
    }
}

#[test]
fn the_report_finds_rows_by_column_name() {
    assert_eq!(
        registry::spec_of("cam_contact_force_min_n").map(|s| s.name),
        Some("{c}_force_min_n")
    );
    assert_eq!(
        registry::CONTACT_FORCE_MIN.element_of("stem_contact_force_min_n"),
        Some("stem_contact")
    );
    // A singleton that matches a template's suffix is found as itself.
    assert_eq!(
        registry::spec_of("valve_spring_force_max_n").map(|s| s.quantity),
        Some(Quantity::SpringForceMax)
    );
    assert_eq!(
        registry::spec_of("order_2_accel_m_s2").map(|s| s.quantity),
        Some(Quantity::OrderAmplitude)
    );
    assert!(!registry::ORDER_ACCEL.names("order_x_accel_m_s2"));
    assert_eq!(registry::spec_of("no_such_metric"), None);
}

/// Finishing as the rows say, on a record made by hand for a direct-acting network (seed
/// 003, which has a seat): the unit conversions, the quantities derived at the finish
/// (RMS, dB, order amplitude, not following the cam) and what is left empty (NaN) when
/// not observed.
#[test]
fn the_finish_converts_units_and_leaves_the_unobserved_empty() {
    use valvetol::metrics::{ContactRecord, OrderRecord, Reduced, SeatRecord, ValveRecord};
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies/seed003_direct_acting_na.toml");
    let mut study = Study::load(&path).expect("seed 003 study");
    study.orders = 2;
    let model = valvetol::model::Model::new(&study).expect("model");
    let layout = &valvetol::metrics::MetricLayout::for_study(&study, &model).expect("layout");
    let names: Vec<&str> = layout.metrics.iter().map(|m| m.name.as_str()).collect();
    assert!(layout.seat.is_some(), "{names:?}");
    assert!(layout.orders >= 1, "{names:?}");
    assert!(layout.hydraulics.is_empty(), "{names:?}");
    let mut r = Reduced {
        contacts: vec![
            ContactRecord {
                opened: 1.0,
                open_duration_deg: 2.5,
                openings: 2.0,
                gap_max: 12e-6,
                force_max: 800.0,
                // The event never seen: no smallest force.
                force_min: f64::INFINITY,
            };
            layout.contacts.len()
        ],
        hertz_stress_max: 6.5e8,
        seat: SeatRecord {
            revolutions_seated: 0.0,
            seating_velocity: 0.4,
            bounces: 1.0,
            bounce_height: 30e-6,
            seat_force_max: 0.0,
            seating_force_peak: 900.0,
        },
        spring_force_max: 500.0,
        valve: ValveRecord {
            accel_peak: 1e4,
            accel_square_sum: 8.0,
            samples: 2.0,
            lift_deviation_max: 1e-4,
            velocity_max: 3.0,
            lift_max: 9e-3,
            kinematic_lift_max: 9.1e-3,
            measured_revolutions: 1.0,
        },
        orders: vec![
            OrderRecord {
                cos_sum: 3.0,
                sin_sum: 4.0
            };
            layout.orders
        ],
        ..Default::default()
    };
    let get = |m: &[f64], name: &str| m[layout.index(name).unwrap_or_else(|| panic!("{name}"))];
    // Conversions are one multiplication: exact to a rounding (1e-12 relative).
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
    let m = layout.finish(&r);
    assert!(close(get(&m, "cam_contact_max_gap_um"), 12.0));
    assert_eq!(get(&m, "cam_contact_loss"), 1.0);
    assert_eq!(get(&m, "cam_contact_loss_duration_deg"), 2.5);
    assert!(get(&m, "cam_contact_force_min_n").is_nan());
    assert!(close(get(&m, "cam_hertz_stress_max_mpa"), 650.0));
    // RMS = sqrt(8 / 2) = 2; in dB re 1 µm/s²: 20·log10(2e6).
    assert_eq!(get(&m, "valve_accel_rms_m_s2"), 2.0);
    assert!(close(get(&m, "valve_accel_rms_db"), 20.0 * 2e6f64.log10()));
    assert!(close(get(&m, "lift_deviation_max_mm"), 0.1));
    // Order amplitude (2/N)·|Σ a e^{-ikθ}| = (2/2)·5.
    assert_eq!(get(&m, "order_1_accel_m_s2"), 5.0);
    // Never seated: no seating velocity, bounce or seating force; the seat never
    // touched: no seat force; and a valve that never returned did not follow its cam.
    for name in [
        "seating_velocity_m_s",
        "bounce_count",
        "bounce_height_um",
        "valve_bounce",
        "seat_force_max_n",
        "seating_force_peak_n",
    ] {
        assert!(get(&m, name).is_nan(), "{name}");
    }
    assert_eq!(get(&m, "valve_not_following_cam"), 1.0);
    // The kinematic safety factor is the pipeline's to fill.
    assert!(get(&m, "spring_safety_factor").is_nan());

    r.seat.revolutions_seated = 1.0;
    r.seat.seat_force_max = 1200.0;
    let m = layout.finish(&r);
    assert_eq!(get(&m, "seating_velocity_m_s"), 0.4);
    assert!(close(get(&m, "bounce_height_um"), 30.0));
    assert_eq!(get(&m, "valve_bounce"), 1.0);
    assert_eq!(get(&m, "seat_force_max_n"), 1200.0);
    assert_eq!(get(&m, "valve_not_following_cam"), 0.0);
    // Less than half the kinematic lift: it did not open.
    r.valve.lift_max = 4e-3;
    assert_eq!(get(&layout.finish(&r), "valve_not_following_cam"), 1.0);
}
