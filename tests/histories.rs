//! The time histories a run records for its report (`valvetol::pipeline::histories`):
//! what they hold, that the band and the kinematic reference mean what they say, that the
//! report renders them from the run folder without integrating, and the results workbook.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use valvetol::pipeline::histories::{self, Histories};

fn exe() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_valvetol"))
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("histories_{name}"));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The stiff direct-acting train at 1500 rpm with a toleranced preload and valve mass, a
/// quantile and an event criterion.
fn toleranced(samples: u64) -> String {
    common::stiff_direct_acting(
        "1500",
        "{ nominal = 300, tol = 30 }",
        r#"
[[criteria]]
name = "seating velocity"
metric = "seating_velocity_m_s"
quantile = 0.9
below = 5

[[criteria]]
name = "no cam contact loss"
event = "cam_contact_loss"
below = 0.5
"#,
    )
    .replace("samples = 16", &format!("samples = {samples}"))
    .replace("mass_g = 60", "mass_g = { nominal = 60, tol = 3 }")
}

#[test]
fn histories_hold_the_nominal_train_the_deciding_variants_and_a_band() {
    let out = common::run(&toleranced(24));
    let h = histories::record(&out).expect("histories");
    assert_eq!(h.speeds.len(), 1);
    let sp = &h.speeds[0];
    assert!(sp.samples > 1000, "a revolution of samples: {}", sp.samples);
    assert!(sp.trains[0].variant.is_none(), "the nominal train first");
    // The quantile criterion is decided by the variant at its level: the order statistic
    // nearest to P90 of the 24 ok values (index round(0.9 × 23) = 21 of the sorted ones).
    let mi = out.layout.index("seating_velocity_m_s").unwrap();
    let mut vals: Vec<(f64, u64)> = out.results[0]
        .iter()
        .zip(&out.variants)
        .map(|(r, v)| (r.metrics[mi], v.draw.index))
        .collect();
    vals.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let decider = sp
        .trains
        .iter()
        .find(|t| {
            t.roles
                .iter()
                .any(|r| r.criterion.as_deref() == Some("seating velocity"))
        })
        .expect("the seating-velocity criterion has its deciding variant drawn");
    assert_eq!(decider.variant, Some(vals[21].1));
    // Its metrics are the run's own (bit for bit: the verdicts were made from them).
    assert_eq!(
        decider.metrics["seating_velocity_m_s"],
        Some(vals[21].0),
        "the drawn variant carries the run's metrics"
    );
    // All 24 variants are ok and fewer than the default 64: the band holds them all.
    assert_eq!(sp.band_variants, 24);
    assert_eq!(sp.band.len(), h.channels.len());
}

#[test]
fn the_band_of_identical_variants_is_the_nominal_trace() {
    // No tolerance: every variant is the nominal train, so each sample's P1 and P99 over
    // the variants are the nominal value itself, exactly (same network, same start, same
    // integrator; one lane's results do not depend on the others in its block).
    let out = common::run(&common::stiff_direct_acting("1500", "300", ""));
    let h = histories::record(&out).expect("histories");
    let sp = &h.speeds[0];
    assert_eq!(sp.band_variants, 16);
    let nominal = &sp.trains[0];
    for (c, (lo, hi)) in sp.band.iter().enumerate() {
        assert_eq!(lo, &nominal.series[c], "P1 of {}", h.channels[c].id);
        assert_eq!(hi, &nominal.series[c], "P99 of {}", h.channels[c].id);
    }
}

#[test]
fn the_band_contains_the_nominal_trace() {
    // With tolerances the nominal train is a central member of the sample: its lift lies
    // inside the P1–P99 band of 48 variants wherever the valve is open. A sample may fall
    // outside by the band's own sampling error only where the curves cross steeply (the
    // seating impact, whose timing the tolerances shift), so at least 99 % of the open
    // samples are required inside, with 1 µm for the f32 storage.
    let out = common::run(&toleranced(48));
    let h = histories::record(&out).expect("histories");
    let sp = &h.speeds[0];
    assert_eq!(sp.band_variants, 48);
    for id in [
        "valve_lift_mm",
        "valve_velocity_m_s",
        "valve_acceleration_m_s2",
    ] {
        let c = h.channel(id).unwrap();
        let (lo, hi) = &sp.band[c];
        let nominal = &sp.trains[0].series[c];
        let open: Vec<usize> = (0..sp.samples)
            .filter(|&k| sp.kinematic_lift_mm[k] > 0.5)
            .collect();
        let span = hi.iter().zip(lo).map(|(a, b)| a - b).fold(0.0f32, f32::max);
        let inside = open
            .iter()
            .filter(|&&k| {
                let tol = 1e-3 * span.max(1e-3);
                nominal[k] >= lo[k] - tol && nominal[k] <= hi[k] + tol
            })
            .count();
        assert!(
            inside as f64 >= 0.99 * open.len() as f64,
            "{id}: nominal inside the band at {inside} of {} open samples",
            open.len()
        );
        assert!(
            lo.iter().zip(hi).all(|(a, b)| a <= b),
            "{id}: P1 ≤ P99 everywhere"
        );
    }
}

#[test]
fn the_kinematic_reference_is_the_rigid_train_lift() {
    // The reference is max(0, κ_v·h − lash) of the nominal cam, the same lift the trace of
    // the nominal train records (its cam lift through the same rule), to f32 rounding.
    let text = common::stiff_direct_acting("500", "300", "");
    let study = common::parse(&text);
    let t = histories::trace_one(&study, None, 500.0, None).expect("trace");
    let sp = &t.histories.speeds[0];
    let model = valvetol::model::Model::new(&study).unwrap();
    let trace =
        valvetol::integrate::trace::trace(&study, &model, None, 500.0, sp.record_every_steps)
            .expect("trace");
    let kin = trace.kinematic_valve_lift();
    assert_eq!(kin.len(), sp.samples);
    for (k, (a, b)) in kin.iter().zip(&sp.kinematic_lift_mm).enumerate() {
        assert!(
            ((a * 1e3) as f32 - b).abs() <= 1e-6 * 8.0,
            "sample {k}: trace {} mm vs reference {b} mm",
            a * 1e3
        );
    }
    // A stiff train at 500 rpm follows its cam: the dynamic lift is the kinematic one but
    // for the static compression of the contacts under the spring force (≤ 600 N over
    // two contacts of 1e9 N/m, ≈ 1.2 µm) and small ringing: within 10 µm of 8 mm.
    let lift = t.histories.channel("valve_lift_mm").unwrap();
    let dynamic = &sp.trains[0].series[lift];
    let worst = dynamic
        .iter()
        .zip(&sp.kinematic_lift_mm)
        .map(|(d, k)| (d - k).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 0.010, "dynamic vs kinematic lift: {worst} mm");
    // Velocity and acceleration references are the derivatives of the lift reference:
    // a central difference over two samples agrees with them to 1 % of their peak away
    // from the event's ends (where the cycloidal law's acceleration jumps).
    let every = sp.record_every_steps as f64;
    let dt = every * out_step(&study, &model);
    let vmax = sp
        .kinematic_velocity_m_s
        .iter()
        .fold(0.0f32, |a, v| a.max(v.abs()));
    for k in 1..sp.samples - 1 {
        if sp.kinematic_lift_mm[k - 1] > 0.1 && sp.kinematic_lift_mm[k + 1] > 0.1 {
            let fd = f64::from(sp.kinematic_lift_mm[k + 1] - sp.kinematic_lift_mm[k - 1]) * 1e-3
                / (2.0 * dt);
            assert!(
                (fd - f64::from(sp.kinematic_velocity_m_s[k])).abs() < 0.01 * f64::from(vmax),
                "sample {k}: d(lift)/dt {fd} vs velocity {}",
                sp.kinematic_velocity_m_s[k]
            );
        }
    }
}

fn out_step(study: &valvetol::study::Study, model: &valvetol::model::Model) -> f64 {
    valvetol::integrate::plan::plan_for_study(study, model, 500.0)
        .unwrap()
        .step
}

fn run_folder(name: &str, text: &str) -> PathBuf {
    let dir = scratch(name);
    let study = dir.join("study.toml");
    std::fs::write(&study, text).unwrap();
    let out = dir.join("run");
    let o = Command::new(exe())
        .arg("run")
        .arg(&study)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "run: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

#[test]
fn the_report_renders_the_recorded_histories_without_integrating() {
    let out = run_folder("report", &toleranced(8));
    let h = Histories::read(&out)
        .unwrap()
        .expect("traces/ holds the histories");
    let first = std::fs::read_to_string(out.join("report.html")).unwrap();
    // The run rendered its report from the histories in memory; the folder's copy
    // renders the same page (the time it was rendered aside).
    let o = Command::new(exe())
        .arg("report")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let again = std::fs::read_to_string(out.join("report.html")).unwrap();
    let strip = |s: &str| {
        s.lines()
            .filter(|l| !l.contains("Rendered") && !l.contains("rendered"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(
        strip(&first),
        strip(&again),
        "the page from traces/ is the run's page"
    );
    // Rendering integrates nothing: with the study file gone, the recorded valve lift
    // replaced by a constant 123.25 mm and the nominal seating velocity by 9.875 m/s, the
    // lift chart's axis reaches past 120 mm and the table shows 9.875 — the page draws
    // what the folder holds, whatever the study would give.
    std::fs::remove_file(out.parent().unwrap().join("study.toml")).unwrap();
    let mut edited = h.clone();
    let c = edited.channel("valve_lift_mm").unwrap();
    for t in &mut edited.speeds[0].trains {
        t.series[c].iter_mut().for_each(|v| *v = 123.25);
    }
    edited.speeds[0].trains[0]
        .metrics
        .insert("seating_velocity_m_s".into(), Some(9.875));
    edited.speeds[0].band_variants = 0;
    edited.write(&out).unwrap();
    let o = Command::new(exe())
        .arg("report")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    let start = page.find("id=\"trace-valve_lift-").expect("lift chart");
    let chart = &page[start..start + page[start..].find("</figure>").unwrap()];
    // The axis reaches the edited lift (the study's lift is 8 mm).
    let ticks: Vec<f64> = chart
        .split('>')
        .filter_map(|t| t.split('<').next()?.trim().parse().ok())
        .collect();
    assert!(
        ticks.iter().any(|t| *t >= 120.0),
        "the edited lift is drawn: ticks {ticks:?}"
    );
    assert!(
        page.contains("data-v=\"9.875\""),
        "the nominal train's metrics are the folder's"
    );
    // And a folder without histories says so instead of recording them.
    std::fs::remove_dir_all(out.join("traces")).unwrap();
    let o = Command::new(exe())
        .arg("report")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(page.contains("No time histories were recorded"));
    assert!(!out.join("traces").exists(), "the report recorded nothing");
    // An older valvetol's trace index (a list of CSV files) renders the same way.
    std::fs::create_dir_all(out.join("traces")).unwrap();
    std::fs::write(
        out.join("traces/index.json"),
        r#"{"valve_coordinate": "valve", "cam_contact": "cam_contact", "contacts": [], "orders": 12, "traces": []}"#,
    )
    .unwrap();
    let o = Command::new(exe())
        .arg("report")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(page.contains("written by an older valvetol"));
}

#[test]
fn history_files_that_do_not_belong_together_are_refused() {
    let out = run_folder("damaged", &common::stiff_direct_acting("1500", "300", ""));
    let data = out.join("traces").join("series.f32");
    let mut bytes = std::fs::read(&data).unwrap();
    bytes.truncate(bytes.len() - 4);
    std::fs::write(&data, bytes).unwrap();
    let o = Command::new(exe())
        .arg("report")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("series.f32") && err.contains("index.json"),
        "names both files: {err}"
    );
}

#[test]
fn chart_titles_name_each_train_once() {
    let out = run_folder("titles", &toleranced(8));
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    for cap in page.split("<figcaption>").skip(1) {
        let cap = &cap[..cap.find("</figcaption>").unwrap()];
        for w in cap.split("variant ").skip(1) {
            let n: String = w.chars().take_while(char::is_ascii_digit).collect();
            if !n.is_empty() {
                assert!(
                    cap.matches(&format!("variant {n}")).count() == 1,
                    "caption repeats variant {n}: {cap}"
                );
            }
        }
    }
    // The spring-margin chart is drawn at every history speed.
    assert!(page.contains("id=\"trace-spring_margin-"));
}

#[test]
fn the_results_workbook_is_written_and_holds_the_results() {
    let out = run_folder("xlsx", &toleranced(8));
    let f = std::fs::File::open(out.join("results.xlsx")).expect("results.xlsx");
    let mut z = zip::ZipArchive::new(f).expect("an xlsx is a zip archive");
    let mut read = |name: &str| {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut z.by_name(name).expect(name), &mut s).unwrap();
        s
    };
    let wb = read("xl/workbook.xml");
    for sheet in ["Criteria", "Statistics", "Tolerances", "Variants"] {
        assert!(
            wb.contains(&format!("name=\"{sheet}\"")),
            "sheet {sheet}: {wb}"
        );
    }
    let strings = read("xl/sharedStrings.xml");
    assert!(
        strings.contains("seating velocity"),
        "criterion names are in the workbook"
    );
    assert!(strings.contains("valve.mass_g"), "tolerance paths too");
    // The Variants sheet holds variants.csv's numbers: 8 rows after the header, its first
    // variant index 0 and speed 1500 as numbers.
    let variants = read("xl/worksheets/sheet4.xml");
    assert_eq!(variants.matches("<row ").count(), 9, "header and 8 rows");
    assert!(variants.contains("<v>1500</v>"), "speeds are numbers");
    // The same folder renders the same workbook (its time is the run's).
    let first = std::fs::read(out.join("results.xlsx")).unwrap();
    let o = Command::new(exe())
        .arg("report")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(std::fs::read(out.join("results.xlsx")).unwrap() == first);
}
