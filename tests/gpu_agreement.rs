//! The GPU backend (f32, WGSL) against the CPU reference (f64) on the same variants of
//! every shipped study, and a long integration that must not come back truncated.
//!
//! Needs a wgpu adapter (in CI: Mesa's lavapipe). With `CI=true` a missing adapter fails
//! the test; otherwise the test prints why it skips and passes.
//! Hydraulic lash adjusters included: their chamber pressure is a state of its own in
//! both integrators.

mod common;

use std::path::PathBuf;

use valvetol::integrate::gpu::{self, GpuContext};
use valvetol::integrate::plan::Excitation;
use valvetol::integrate::{self, PreparedVariant, VariantResult};
use valvetol::metrics::registry::{self, Quantity};
use valvetol::metrics::{MetricLayout, Status};
use valvetol::model::Model;
use valvetol::runner;
use valvetol::study::Study;

fn context() -> Option<GpuContext> {
    common::gpu_context()
}

fn studies() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("toml"))
        .collect();
    v.sort();
    v
}

struct Case {
    name: String,
    layout: valvetol::metrics::MetricLayout,
    variants: Vec<PreparedVariant>,
    excitations: Vec<Excitation>,
}

fn case(path: &std::path::Path, samples: u64, revolutions: u32, settling: u32) -> Case {
    let study = Study::load(path).unwrap();
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    case_of(study, name, samples, revolutions, settling)
}

fn case_of(mut study: Study, name: String, samples: u64, revolutions: u32, settling: u32) -> Case {
    study.samples = samples;
    study.revolutions = revolutions;
    study.settling_revolutions = settling;
    let model = Model::new(&study).unwrap();
    let plans = runner::plans(&study, &model).unwrap();
    let tol = study.tolerances();
    let variants = integrate::prepare(&study, &model, &tol, 0..samples);
    let excitations = plans
        .iter()
        .map(|p| model.excitation(p, study.profile_error_order))
        .collect();
    Case {
        name,
        layout: valvetol::metrics::MetricLayout::for_study(&study, &model).unwrap(),
        variants,
        excitations,
    }
}

fn run_both(
    ctx: &GpuContext,
    c: &Case,
    exc: &Excitation,
) -> (Vec<VariantResult>, Vec<VariantResult>) {
    let cpu = integrate::run_speed_cpu(&c.variants, exc, &c.layout, &|_| {});
    let t = std::time::Instant::now();
    let gpu = gpu::run_speed_gpu(ctx, &c.variants, exc, &c.layout, &|_| {}).unwrap();
    eprintln!(
        "  {} at {} rpm: {} variants × {} steps on the GPU in {:.2} s",
        c.name,
        exc.plan.camshaft_rpm,
        c.variants.len(),
        exc.plan.total_steps(),
        t.elapsed().as_secs_f64()
    );
    (cpu, gpu)
}

fn rel(g: f64, c: f64, floor: f64) -> f64 {
    (g - c).abs() / c.abs().max(floor)
}

/// Print every metric's worst relative difference (information for the report).
fn report_all(layout: &MetricLayout, cpu: &[VariantResult], gpu: &[VariantResult]) {
    for (mi, m) in layout.metrics.iter().enumerate() {
        let mut worst = 0.0f64;
        for (c, g) in cpu.iter().zip(gpu) {
            if c.status != Status::Ok || g.status != Status::Ok {
                continue;
            }
            let (a, b) = (c.metrics[mi], g.metrics[mi]);
            if a.is_nan() && b.is_nan() {
                continue;
            }
            worst = worst.max(rel(b, a, 1e-12));
        }
        eprintln!("    {:<34} max rel diff {:.2e}", m.name, worst);
    }
}

// Tolerances, GPU f32 against CPU f64 (both fixed-step RK4 on the same grid, so the only
// difference is rounding: f32 carries ~7 digits, and the state is a deviation from the
// kinematic motion updated with compensated sums, so it keeps them over 10^5 steps;
// measured differences on lavapipe are 1e-5–1e-4, see the test output):
/// Peak contact, seat and spring forces: the peak of a smooth force history at the same
/// step; 0.2 % leaves 20× the worst measured difference.
const TOL_FORCE_MAX: f64 = 2e-3;
/// Smallest contact force on the event, relative to that contact's peak force: the
/// minimum is a near-cancellation of spring and inertia forces, so its rounding error
/// scales with the forces that cancel, not with the (possibly tiny) minimum.
const TOL_FORCE_MIN_OF_PEAK: f64 = 2e-3;
/// Seating velocity: 1 %, or the velocity change of one step at the peak acceleration
/// (first impact detected one step apart), whichever is larger.
const TOL_SEATING_VELOCITY: f64 = 1e-2;
/// RMS valve acceleration: a sum over every measured step; 0.1 %.
const TOL_ACCEL_RMS: f64 = 1e-3;
/// Peak valve acceleration: taken at an impact, where the stiff contact amplifies the
/// deflection's rounding; 0.5 %.
const TOL_ACCEL_PEAK: f64 = 5e-3;
/// Flag margins: a contact-loss disagreement is excused when the side that kept contact
/// had a minimum force under 1 % of the contact's peak, or the side that lost it had a
/// largest gap under 0.1 µm; a bounce disagreement when the largest lift after seating
/// is within 0.1 µm of the bounce threshold (`cpu::BOUNCE_LIFT`).
const LOSS_FORCE_MARGIN: f64 = 1e-2;
const LOSS_GAP_MARGIN_UM: f64 = 0.1;
const BOUNCE_MARGIN_UM: f64 = 0.1;

#[derive(Default)]
struct Tally {
    worst: std::collections::BTreeMap<&'static str, f64>,
    borderline: usize,
    flags: usize,
}

impl Tally {
    fn see(&mut self, what: &'static str, r: f64) {
        let w = self.worst.entry(what).or_insert(0.0);
        *w = w.max(r);
    }
}

fn check(
    case: &str,
    exc: &Excitation,
    layout: &MetricLayout,
    cpu: &[VariantResult],
    gpu: &[VariantResult],
    t: &mut Tally,
) {
    let rpm = exc.plan.camshaft_rpm;
    let m = |r: &VariantResult, i: usize| r.metrics[i];
    // Every column these checks read, by what it measures (the registry's quantities).
    let at = |q: Quantity, instance: usize| {
        layout
            .column(q, instance)
            .unwrap_or_else(|| panic!("{case}: no {q:?} column for instance {instance}"))
    };
    for (vi, (c, g)) in cpu.iter().zip(gpu).enumerate() {
        assert_eq!(c.status, g.status, "{case} {rpm} rpm variant {vi}: status");
        if c.status != Status::Ok {
            continue;
        }
        let here = format!("{case} at {rpm} rpm, variant {vi}");
        for ci in 0..layout.contacts.len() {
            let (opened, gap) = (
                at(Quantity::ContactOpened, ci),
                at(Quantity::ContactGapMax, ci),
            );
            let (f_max, f_min) = (
                at(Quantity::ContactForceMax, ci),
                at(Quantity::ContactForceMin, ci),
            );
            let name = &layout.metrics[opened].name;
            let (fc, fg) = (m(c, f_max), m(g, f_max));
            let r = rel(fg, fc, 1e-9);
            t.see("contact force max", r);
            assert!(
                r <= TOL_FORCE_MAX,
                "{here}: {name} peak force cpu {fc} gpu {fg}"
            );
            let (nc, ng) = (m(c, f_min), m(g, f_min));
            if !(nc.is_nan() && ng.is_nan()) {
                let r = (ng - nc).abs() / fc.max(1e-9);
                t.see("contact force min (of peak)", r);
                assert!(
                    r <= TOL_FORCE_MIN_OF_PEAK,
                    "{here}: {name} min force cpu {nc} gpu {ng} (peak {fc})"
                );
            }
            let (lc, lg) = (m(c, opened), m(g, opened));
            t.flags += 1;
            if lc != lg {
                let kept = if lc == 0.0 { nc } else { ng };
                let gap = if lc == 1.0 { m(c, gap) } else { m(g, gap) };
                let near = kept < LOSS_FORCE_MARGIN * fc || gap < LOSS_GAP_MARGIN_UM;
                eprintln!(
                    "    borderline: {here}: {name} cpu {lc} gpu {lg} (min force of the \
                     side in contact {kept:.3} N, gap of the other {gap:.4} µm)"
                );
                assert!(near, "{here}: {name} differs away from the threshold");
                t.borderline += 1;
            }
        }
        for hi in 0..layout.hydraulics.len() {
            // Force extremes as every peak force; the chamber pressure extremes relative
            // to the peak pressure (the lowest is a near-balance of the check valve's and
            // the plunger's flows, its rounding set by the pressures around it).
            let forces = [
                at(Quantity::HydraulicForceMax, hi),
                at(Quantity::HydraulicForceMin, hi),
            ];
            let pressures = [
                at(Quantity::ChamberPressureMax, hi),
                at(Quantity::ChamberPressureMin, hi),
            ];
            let name = &layout.metrics[forces[0]].name;
            for k in forces {
                let r = rel(m(g, k), m(c, k), 1e-9);
                t.see("lash adjuster force", r);
                assert!(
                    r <= TOL_FORCE_MAX,
                    "{here}: {} cpu {} gpu {}",
                    layout.metrics[k].name,
                    m(c, k),
                    m(g, k)
                );
            }
            let peak = m(c, pressures[0]).abs().max(1e-9);
            for k in pressures {
                let r = (m(g, k) - m(c, k)).abs() / peak;
                t.see("chamber pressure (of peak)", r);
                assert!(
                    r <= TOL_FORCE_MAX,
                    "{here}: {name}: {} cpu {} gpu {}",
                    layout.metrics[k].name,
                    m(c, k),
                    m(g, k)
                );
            }
        }
        if layout.seat.is_some() {
            let i = at(Quantity::SeatingVelocity, 0);
            let (vc, vg) = (m(c, i), m(g, i));
            let one_step = m(c, at(Quantity::ValveAccelPeak, 0)) * exc.plan.step;
            let tol = (TOL_SEATING_VELOCITY * vc.abs()).max(one_step);
            t.see("seating velocity", rel(vg, vc, 1e-9));
            assert!(
                (vg - vc).abs() <= tol,
                "{here}: seating velocity cpu {vc} gpu {vg}"
            );
            let i = at(Quantity::SeatForceMax, 0);
            let (fc, fg) = (m(c, i), m(g, i));
            t.see("seat force max", rel(fg, fc, 1e-9));
            assert!(
                rel(fg, fc, 1e-9) <= TOL_FORCE_MAX,
                "{here}: seat force cpu {fc} gpu {fg}"
            );
            let i = at(Quantity::SeatingForcePeak, 0);
            let (fc, fg) = (m(c, i), m(g, i));
            t.see("seating force peak", rel(fg, fc, 1e-9));
            assert!(
                rel(fg, fc, 1e-9) <= TOL_FORCE_MAX,
                "{here}: seating force peak cpu {fc} gpu {fg}"
            );
            let flag = layout
                .column_of(&registry::VALVE_BOUNCE, 0)
                .expect("valve_bounce");
            let height = at(Quantity::BounceHeight, 0);
            let (bc, bg) = (m(c, flag), m(g, flag));
            t.flags += 1;
            if bc != bg {
                let h = if bc == 1.0 {
                    m(c, height)
                } else {
                    m(g, height)
                };
                eprintln!(
                    "    borderline: {here}: valve_bounce cpu {bc} gpu {bg} (bounce height {h:.4} µm)"
                );
                assert!(
                    h < BOUNCE_MARGIN_UM,
                    "{here}: valve bounce differs, {h} µm high"
                );
                t.borderline += 1;
            }
        }
        if layout.spring.is_some() {
            let i = at(Quantity::SpringForceMax, 0);
            let r = rel(m(g, i), m(c, i), 1e-9);
            t.see("spring force max", r);
            assert!(r <= TOL_FORCE_MAX, "{here}: spring force");
        }
        let i = at(Quantity::ValveAccelPeak, 0);
        let r = rel(m(g, i), m(c, i), 1e-9);
        t.see("valve accel peak", r);
        assert!(
            r <= TOL_ACCEL_PEAK,
            "{here}: accel peak cpu {} gpu {}",
            m(c, i),
            m(g, i)
        );
        let i = at(Quantity::ValveAccelRms, 0);
        let r = rel(m(g, i), m(c, i), 1e-9);
        t.see("valve accel rms", r);
        assert!(
            r <= TOL_ACCEL_RMS,
            "{here}: accel rms cpu {} gpu {}",
            m(c, i),
            m(g, i)
        );
    }
}

#[test]
fn gpu_matches_cpu_on_every_study() {
    let Some(ctx) = context() else { return };
    let mut tally = Tally::default();
    for path in studies() {
        // Small samples; two revolutions, one of them settling, keep CI time low.
        let c = case(&path, 24, 2, 1);
        for exc in &c.excitations {
            let (cpu, gpu) = run_both(&ctx, &c, exc);
            if std::env::var("VALVETOL_AGREEMENT_ALL").is_ok() {
                report_all(&c.layout, &cpu, &gpu);
            }
            check(&c.name, exc, &c.layout, &cpu, &gpu, &mut tally);
            check_rotation(&c.name, exc, &c.layout, &cpu, &gpu, &mut tally);
        }
    }
    eprintln!(
        "GPU ({}) against CPU f64, max relative difference:",
        ctx.describe()
    );
    for (k, v) in &tally.worst {
        eprintln!("  {k:<28} {v:.2e}");
    }
    eprintln!(
        "  flags compared: {}, differing within the threshold margins: {}",
        tally.flags, tally.borderline
    );
}

/// Drive torque extremes and mean, relative to the peak |torque|: the torque is a contact
/// force times its lever, so it carries the peak forces' rounding (TOL_FORCE_MAX); the
/// mean is a near-cancellation of the opening and closing flanks (the losses, a few % of
/// the peak), so its rounding scales with the peak, not with the small mean.
const TOL_TORQUE_OF_PEAK: f64 = 2e-3;
/// Mean friction powers: sums over every measured step of N·μ·|S|² (the normal force
/// carries the contact forces' rounding); 0.5 %.
const TOL_FRICTION_POWER: f64 = 5e-3;
/// Rotation per revolution (deg): the angle integrates the friction's slip rate over some
/// 10⁴ steps; 1 % or 0.05°, whichever is larger (the f32 state carries the angle to
/// ~1e-7 rad with its compensated sum, far below that).
const TOL_ROTATION: f64 = 1e-2;
const TOL_ROTATION_DEG: f64 = 0.05;

/// The rotation and camshaft-drive metrics (`[rotation]` or `[camshaft_drive]`).
fn check_rotation(
    case: &str,
    exc: &Excitation,
    layout: &MetricLayout,
    cpu: &[VariantResult],
    gpu: &[VariantResult],
    t: &mut Tally,
) {
    let Some(slots) = &layout.rotation else {
        return;
    };
    let rpm = exc.plan.camshaft_rpm;
    let col = |name: &str| {
        layout
            .index(name)
            .unwrap_or_else(|| panic!("{case}: no {name} column"))
    };
    let torque = [
        col("camshaft_torque_max_nm"),
        col("camshaft_torque_min_nm"),
        col("camshaft_torque_mean_nm"),
    ];
    let mut power = vec![col("cam_friction_power_mean_w")];
    if slots.tappet.is_some() {
        power.push(col("friction_power_mean_w"));
    }
    for (vi, (c, g)) in cpu.iter().zip(gpu).enumerate() {
        if c.status != Status::Ok {
            continue;
        }
        let here = format!("{case} at {rpm} rpm, variant {vi}");
        let m = |r: &VariantResult, k: usize| r.metrics[k];
        let peak = m(c, torque[0]).abs().max(m(c, torque[1]).abs()).max(1e-9);
        for k in torque {
            let r = (m(g, k) - m(c, k)).abs() / peak;
            t.see("drive torque (of peak)", r);
            assert!(
                r <= TOL_TORQUE_OF_PEAK,
                "{here}: {} cpu {} gpu {}",
                layout.metrics[k].name,
                m(c, k),
                m(g, k)
            );
        }
        for &k in &power {
            let r = rel(m(g, k), m(c, k), 1e-9);
            t.see("friction power", r);
            assert!(
                r <= TOL_FRICTION_POWER || (m(g, k) - m(c, k)).abs() < 1e-9,
                "{here}: {} cpu {} gpu {}",
                layout.metrics[k].name,
                m(c, k),
                m(g, k)
            );
        }
        if slots.tappet.is_some() {
            for k in [
                col("tappet_rotation_deg_per_rev"),
                col("valve_rotation_deg_per_rev"),
            ] {
                let (a, b) = (m(c, k), m(g, k));
                t.see("rotation per revolution", rel(b, a, 1e-9));
                assert!(
                    (b - a).abs() <= (TOL_ROTATION * a.abs()).max(TOL_ROTATION_DEG),
                    "{here}: {} cpu {a} gpu {b}",
                    layout.metrics[k].name
                );
            }
            let k = col("valve_not_rotating");
            assert_eq!(m(c, k), m(g, k), "{here}: valve_not_rotating");
        }
    }
}

/// Seed 001's rotation study (friction elements pressed by the cam and stem contacts,
/// the tappet and valve rotations) at its lowest and highest speed, with the specialised
/// and the generic shader: the rotation, drive-torque and friction-power metrics, and
/// every other metric, within the tolerances of every study. The valve does turn (a
/// shader that lost the friction would give 0° per revolution).
#[test]
fn gpu_matches_cpu_on_the_rotation_study() {
    let Some(mut ctx) = context() else { return };
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies/seed001_rotation.toml");
    let mut c = case(&path, 8, 2, 1);
    let n = c.excitations.len();
    c.excitations = vec![c.excitations[0].clone(), c.excitations[n - 1].clone()];
    let layout = &c.layout;
    let mut tally = Tally::default();
    for specialize in [true, false] {
        ctx.options.specialize = specialize;
        for exc in &c.excitations {
            let (cpu, gpu) = run_both(&ctx, &c, exc);
            report_all(layout, &cpu, &gpu);
            check(&c.name, exc, layout, &cpu, &gpu, &mut tally);
            check_rotation(&c.name, exc, layout, &cpu, &gpu, &mut tally);
            let v = layout.index("valve_rotation_deg_per_rev").unwrap();
            assert!(cpu[0].metrics[v].abs() > 0.5, "{}", cpu[0].metrics[v]);
        }
    }
    for (k, v) in &tally.worst {
        eprintln!("  {k:<28} {v:.2e}");
    }
}

/// The camshaft drive of a roller train (seed 000's rocker-roller study with a
/// `[camshaft_drive]` section and a rolling friction coefficient): torque and friction
/// power on both backends.
#[test]
fn gpu_matches_cpu_on_the_camshaft_drive_of_a_roller_train() {
    let Some(ctx) = context() else { return };
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies/seed000_healthy.toml");
    let text =
        std::fs::read_to_string(&path).unwrap() + "\n[camshaft_drive]\ncam_friction = 0.005\n";
    let study = Study::parse(&text, &path).unwrap();
    let c = case_of(study, "seed000 with camshaft drive".into(), 8, 2, 1);
    let layout = &c.layout;
    let mut tally = Tally::default();
    let exc = &c.excitations[0];
    let (cpu, gpu) = run_both(&ctx, &c, exc);
    report_all(layout, &cpu, &gpu);
    check(&c.name, exc, layout, &cpu, &gpu, &mut tally);
    check_rotation(&c.name, exc, layout, &cpu, &gpu, &mut tally);
    let p = layout.index("cam_friction_power_mean_w").unwrap();
    assert!(cpu[0].metrics[p] > 0.0, "{}", cpu[0].metrics[p]);
    for (k, v) in &tally.worst {
        eprintln!("  {k:<28} {v:.2e}");
    }
}

/// The camshaft drive of a desmodromic train (seed 002's medium study with a
/// `[camshaft_drive]` section): the closing cam's friction at its own lever, read from
/// its contact's force, on both backends.
#[test]
fn gpu_matches_cpu_on_the_camshaft_drive_of_a_desmodromic_train() {
    let Some(ctx) = context() else { return };
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies/seed002_desmodromic_medium.toml");
    let text = std::fs::read_to_string(&path).unwrap()
        + "\n[camshaft_drive]\ncam_friction = 0.05\nclosing_cam_radius_mm = 30\n";
    let study = Study::parse(&text, &path).unwrap();
    let c = case_of(study, "seed002 with camshaft drive".into(), 8, 2, 1);
    let layout = &c.layout;
    let mut tally = Tally::default();
    let exc = &c.excitations[0];
    let (cpu, gpu) = run_both(&ctx, &c, exc);
    report_all(layout, &cpu, &gpu);
    check(&c.name, exc, layout, &cpu, &gpu, &mut tally);
    check_rotation(&c.name, exc, layout, &cpu, &gpu, &mut tally);
    let p = layout.index("cam_friction_power_mean_w").unwrap();
    assert!(cpu[0].metrics[p] > 0.0, "{}", cpu[0].metrics[p]);
    for (k, v) in &tally.worst {
        eprintln!("  {k:<28} {v:.2e}");
    }
}

/// A tiny train on a hydraulic tappet (the `[lash_adjuster]` defaults: 22.6 N/µm oil
/// column, 3 bar gallery): the chamber pressure carries the whole valve-train load (some
/// MPa), so a pressure state that were lost, reset or badly rounded would show in every
/// force. Integrated with the specialised shader (the default) with the default
/// dispatches and with 7 steps per dispatch, so the pressure must also survive hundreds of
/// dispatch boundaries, and with the generic shader; all within the tolerances of every
/// study.
#[test]
fn gpu_matches_cpu_with_a_hydraulic_lash_adjuster() {
    let Some(mut ctx) = context() else { return };
    let text = common::stiff_direct_acting("1500", "150", "\n[lash_adjuster]\n");
    let c = case_of(
        common::parse(&text),
        "hydraulic tappet train".into(),
        8,
        2,
        1,
    );
    let mut tally = Tally::default();
    for (specialize, chunk) in [(true, None), (true, Some(7)), (false, None)] {
        ctx.options.specialize = specialize;
        ctx.options.chunk_steps = chunk;
        for exc in &c.excitations {
            let (cpu, gpu) = run_both(&ctx, &c, exc);
            report_all(&c.layout, &cpu, &gpu);
            check(&c.name, exc, &c.layout, &cpu, &gpu, &mut tally);
        }
    }
    for (k, v) in &tally.worst {
        eprintln!("  {k:<28} {v:.2e}");
    }
    // The oil does carry the load: the plunger–stem force peak is far above what the
    // plunger spring and the gallery pressure alone could push with (F_s + A·p_s =
    // 10 N + 95 mm² × 3 bar ≈ 38 N), so the force came from the chamber pressure state.
    let layout = &c.layout;
    let i = layout.index("stem_contact_force_max_n").unwrap();
    let cpu = integrate::run_speed_cpu(&c.variants, &c.excitations[0], layout, &|_| {});
    assert!(cpu[0].metrics[i] > 200.0, "{}", cpu[0].metrics[i]);
}

/// A tiny train whose valve is loaded by a large gas force while it is open (up to
/// 1.4 kN, 20 bar on a scattered 30 mm head, against a 150 N preload): the gas column of
/// the excitation table and the gas law must agree on both backends, within the same
/// tolerances as every study (the shipped turbocharged study loads mostly the seat).
#[test]
fn gpu_matches_cpu_with_gas_force() {
    let Some(mut ctx) = context() else { return };
    let gas = r#"
[lash]
clearance_mm = 0.1

[gas]
valve_head_diameter_mm = { nominal = 30, tol = 0.3 }
port_pressure_bar = 1
peak_lift_crank_deg = 360
crank_deg = [0, 360, 720]
pressure_bar = [1, 21, 1]
"#;
    let text = common::stiff_direct_acting("1500", "150", gas);
    let c = case_of(common::parse(&text), "gas force train".into(), 8, 2, 1);
    let mut tally = Tally::default();
    // Specialised and generic shader.
    for specialize in [true, false] {
        ctx.options.specialize = specialize;
        for exc in &c.excitations {
            let (cpu, gpu) = run_both(&ctx, &c, exc);
            report_all(&c.layout, &cpu, &gpu);
            check(&c.name, exc, &c.layout, &cpu, &gpu, &mut tally);
        }
    }
    // The gas force must have reached the metrics: the cam force peak exceeds what the
    // spring and inertia alone give by far (1.4 kN of gas at full lift).
    let i = c.layout.index("cam_contact_force_max_n").unwrap();
    let cpu = integrate::run_speed_cpu(&c.variants, &c.excitations[0], &c.layout, &|_| {});
    assert!(cpu[0].metrics[i] > 1400.0, "{}", cpu[0].metrics[i]);
}

/// Lavapipe ends an invocation's loops after 65 535 iterations in total and returns
/// plausible numbers. An integration far longer than that must come back whole: the
/// dispatches are short and every lane's step counter is checked.
#[test]
fn long_integration_is_not_truncated() {
    let Some(ctx) = context() else { return };
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies/seed000_healthy.toml");
    let c = case(&path, 8, 2, 1);
    let exc = &c.excitations[0];
    assert!(
        exc.plan.total_steps() > 65_535,
        "{} steps",
        exc.plan.total_steps()
    );
    let (cpu, gpu) = run_both(&ctx, &c, exc);
    let i = c.layout.single(Quantity::ValveAccelRms).expect("accel rms");
    for (a, b) in cpu.iter().zip(&gpu) {
        // A truncated run would miss its last steps: the RMS over the measured revolution
        // and the peak forces of its second half would be off.
        assert!(rel(b.metrics[i], a.metrics[i], 1e-9) <= TOL_ACCEL_RMS);
    }
}

/// The step-counter check itself: one dispatch for the whole long integration must be
/// reported as truncated on lavapipe (never returned as results), and must match the CPU
/// where the driver has no loop cap.
#[test]
fn truncation_is_detected() {
    let Some(mut ctx) = context() else { return };
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies/seed000_healthy.toml");
    let c = case(&path, 8, 2, 1);
    let exc = &c.excitations[0];
    ctx.options.chunk_steps = Some(exc.plan.total_steps() as u32);
    let r = gpu::run_speed_gpu(&ctx, &c.variants, exc, &c.layout, &|_| {});
    let name = ctx.info().name.to_lowercase();
    if name.contains("llvmpipe") {
        match r {
            Err(gpu::GpuError::Truncated(m)) => eprintln!("detected: {m}"),
            other => panic!(
                "lavapipe ran {} steps in one dispatch: {other:?}",
                exc.plan.total_steps()
            ),
        }
    } else if let Ok(gpu) = r {
        let cpu = integrate::run_speed_cpu(&c.variants, exc, &c.layout, &|_| {});
        let i = c.layout.single(Quantity::ValveAccelRms).expect("accel rms");
        for (a, b) in cpu.iter().zip(&gpu) {
            assert!(rel(b.metrics[i], a.metrics[i], 1e-9) <= TOL_ACCEL_RMS);
        }
    }
}

/// The 8-degree-of-freedom direct-acting train of the independent check at 3000 rpm,
/// where the follower leaves the cam over the nose and the tappet, stem and seat contacts
/// switch some ten times a revolution: the steps in which a contact switches are
/// integrated again as substeps (plan.rs `SUBSTEPS`) in both integrators. Without the
/// substeps the peak valve acceleration and the seat force peaks move by 0.6 % (what
/// `tests/trust_metrics.rs` measures against a sixteenth of the step), so a shader that
/// skipped or mis-indexed them would leave the tolerances of every study here.
#[test]
fn gpu_matches_cpu_where_contacts_switch_inside_steps() {
    let Some(ctx) = context() else { return };
    let text = include_str!("data/direct_acting_8dof.toml")
        .replace("damping_depth_um = 0\n", "")
        .replace("hold_force_n = 0", "hold_force_n = 5")
        .replace("width_mm = 17.5", "width_mm = 17.5\neccentricity_um = 10");
    let c = case_of(common::parse(&text), "8-DOF train".into(), 8, 3, 1);
    let mut tally = Tally::default();
    for exc in &c.excitations {
        let (cpu, gpu) = run_both(&ctx, &c, exc);
        check(&c.name, exc, &c.layout, &cpu, &gpu, &mut tally);
    }
    for (k, v) in &tally.worst {
        eprintln!("  {k:<28} {v:.2e}");
    }
}
