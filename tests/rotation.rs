//! Friction and rotation (seed 001) against closed forms: the spin-up of a free tappet
//! under a constant normal force and offset, the stick–slip transition of the regularised
//! Coulomb law, and the absence of any feedback of rotation into the axial motion.
//!
//! The networks are written by hand, like tests/single_dof.rs, so every force is known
//! exactly: a "load" spring of zero rate whose preload is the normal force, a cam friction
//! element whose slip is the cam surface's `ω·r_b` (no lift), and rotational coordinates.

mod common;

use std::f64::consts::PI;

use valvetol::integrate::cpu::{self, Recording};
use valvetol::integrate::plan::{CamErrors, Excitation, ExcitationPoint, SpeedPlan};
use valvetol::metrics::{MetricLayout, Status};
use valvetol::model::friction::FrictionLaw;
use valvetol::model::network::{
    Coordinate, CoordinateKind, Element, ElementLaw, FollowerGeometry, Network, Projection, Role,
    SpringLaw, Term,
};

const PERIOD: f64 = 0.06; // s: 1000 rpm camshaft
const STEPS: usize = 6000; // 10 µs
const BASE_RADIUS: f64 = 0.017; // m: cam surface slides at ω·r_b = 1.78 m/s
const J: f64 = 9e-6; // kg·m², a bucket tappet about its axis
const MU_S: f64 = 0.23; // seed 001 table 1, lubricated steel–steel
const MU_D: f64 = 0.16;
const V_S: f64 = 1e-3; // m/s

fn coordinate(name: &str, kind: CoordinateKind, mass: f64) -> Coordinate {
    Coordinate {
        name: name.into(),
        kind,
        mass,
        kinematic_ratio: 0.0,
    }
}

fn element(name: &str, terms: &[(usize, f64)], law: ElementLaw) -> Element {
    Element {
        name: name.into(),
        terms: terms
            .iter()
            .map(|&(coordinate, coefficient)| Term {
                coordinate,
                coefficient,
                projection: Projection::One,
            })
            .collect(),
        lift_coefficient: 0.0,
        lift_projection: Projection::One,
        gap: 0.0,
        law,
        role: Role::Structure,
        hertz: None,
    }
}

/// A constant force `n` (N): a spring of zero rate whose deflection is 0·(coordinate 0).
fn load(name: &str, n: f64) -> Element {
    element(
        name,
        &[(0, 0.0)],
        ElementLaw::Spring(SpringLaw {
            preload: n,
            stiffness: 0.0,
            damping: 0.0,
        }),
    )
}

fn friction(normal_element: usize, mu_s: f64, mu_d: f64, cam: bool) -> FrictionLaw {
    FrictionLaw {
        normal_element,
        normal_ratio: 1.0,
        normal_offset: 0.0,
        static_coefficient: mu_s,
        dynamic_coefficient: mu_d,
        static_velocity: V_S,
        cam_drive_radius: cam.then_some(BASE_RADIUS),
        cam_width: 0.0,
        axial: None,
    }
}

/// Coordinate 0 a translation nothing moves (it carries the loads), 1 the tappet's
/// rotation: the cam friction pressed by `n_cam` at offset `e`, and optionally a brake
/// (a friction of lever `r` pressed by `n_brake`, no drive).
fn tappet(n_cam: f64, e: f64, brake: Option<(f64, f64)>) -> Network {
    let mut elements = vec![
        load("cam_load", n_cam),
        element(
            "cam_friction",
            &[(1, -e)],
            ElementLaw::Friction(friction(0, MU_S, MU_D, true)),
        ),
    ];
    if let Some((n, r)) = brake {
        elements.push(load("brake_load", n));
        elements.push(element(
            "brake",
            &[(1, r)],
            ElementLaw::Friction(friction(2, MU_S, MU_D, false)),
        ));
    }
    Network {
        topology: "rotation_test".into(),
        coordinates: vec![
            coordinate("carrier", CoordinateKind::Translation, 0.05),
            coordinate("tappet_rotation", CoordinateKind::Rotation, J),
        ],
        elements,
        valve: 0,
        valve_lash: 0.0,
        follower: FollowerGeometry::Flat,
        cam_drive: None,
    }
}

/// `revolutions` of a cam with no lift at `PERIOD`.
fn no_lift(revolutions: u32) -> Excitation {
    let omega = 2.0 * PI / PERIOD;
    let plan = SpeedPlan {
        camshaft_rpm: 60.0 / PERIOD,
        omega,
        steps_per_revolution: STEPS,
        step: PERIOD / STEPS as f64,
        revolutions,
        settling_revolutions: 0,
        theta_start: 0.0,
    };
    let points = common::table_times(&plan)
        .map(|t| {
            let theta = omega * t;
            ExcitationPoint {
                lift: 0.0,
                lift_rate: 0.0,
                lift_accel: 0.0,
                cos_pressure: 1.0,
                sin_pressure: 0.0,
                inv_pitch_radius: 0.0,
                cam_radius: 1.0,
                sin_theta: theta.sin(),
                cos_theta: theta.cos(),
                sin_n_theta: 0.0,
                cos_n_theta: 0.0,
                after_peak: 0.0,
                gas_pressure: 0.0,
            }
        })
        .collect();
    Excitation::from_points(plan, points, 1.0, 0.0)
}

fn record(net: &Network, exc: &Excitation) -> Recording {
    net.check().expect("test network is well formed");
    let layout = MetricLayout::new(net, 1);
    let mut rec = Recording {
        every: 1,
        ..Default::default()
    };
    let u0 = vec![0.0; net.coordinates.len()];
    let (status, _) =
        cpu::integrate_recorded(net, &CamErrors::default(), &u0, exc, &layout, &mut rec);
    assert_eq!(status, Status::Ok);
    rec
}

/// A free tappet under a constant normal force N at offset e: the cam surface slides at
/// `ω·r_b ≫ v_s`, so the friction is `μ_d·N` and its moment `e·μ_d·N` spins the tappet
/// up at `φ̈ = e·μ_d·N/J` — while the slip `ω·r_b − e·φ̇` stays above `2·v_s` (here
/// e·φ̇ reaches 0.3 m/s against 1.78 m/s). RK4 integrates a constant acceleration
/// exactly, so the angle must match `½·φ̈·t²` to rounding (1e-9 relative).
#[test]
fn free_tappet_spins_up_at_the_friction_moment_over_its_inertia() {
    let (n, e) = (300.0, 1.0e-3);
    let rec = record(&tappet(n, e, None), &no_lift(1));
    let alpha = e * MU_D * n / J;
    for (k, t) in rec.time.iter().enumerate().skip(1) {
        let exact = 0.5 * alpha * t * t;
        let got = rec.position[k][1];
        assert!(
            ((got - exact) / exact).abs() < 1e-9,
            "t = {t} s: angle {got} rad, closed form {exact} rad"
        );
        let rate = rec.velocity[k][1];
        assert!(((rate - alpha * t) / (alpha * t)).abs() < 1e-9);
    }
    // The slip stayed in the dynamic regime the closed form assumes.
    let last = rec.velocity.last().unwrap()[1];
    assert!(2.0 * PI / PERIOD * BASE_RADIUS - e * last > 2.0 * V_S);
}

/// Stick–slip: the cam friction's constant moment `T = e·μ_d·N_cam` against a brake of
/// lever r pressed by N_b, static capacity `C_s = μ_s·N_b·r`, dynamic `C_d = μ_d·N_b·r`.
/// - At `T = 0.95·C_s` the tappet sticks: it creeps at the slip where the regularised
///   law's rising branch carries T, `μ_s·y(3 − y²)/2 = T/(N_b·r)`, `y = r·φ̇/v_s` — a
///   creep below v_s, which the integration must reach (1e-6 relative once settled).
/// - At `T = 1.05·C_s` it breaks away: past `2·v_s` the brake holds only `C_d`, and the
///   tappet accelerates at `(T − C_d)/J` (exact for RK4 once in the dynamic regime).
#[test]
fn stick_slip_transition_at_the_static_capacity() {
    let (e, r, n_b) = (1.0e-3, 0.015, 10.0);
    let c_s = MU_S * n_b * r;
    let c_d = MU_D * n_b * r;
    // Sticking.
    let n_cam = 0.95 * c_s / (e * MU_D);
    let rec = record(&tappet(n_cam, e, Some((n_b, r))), &no_lift(1));
    let share = 0.95;
    // Solve μ_s·y(3 − y²)/2 = share·μ_s on [0, 1] by bisection (monotonic branch).
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid * (3.0 - mid * mid) / 2.0 < share {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let creep = lo * V_S / r;
    let last = rec.velocity.last().unwrap()[1];
    assert!(
        ((last - creep) / creep).abs() < 1e-6,
        "sticking tappet creeps at {last} rad/s; the law's rising branch gives {creep} rad/s"
    );
    assert!(last * r < V_S, "a sticking contact slips below v_s");
    // Slipping.
    let n_cam = 1.05 * c_s / (e * MU_D);
    let rec = record(&tappet(n_cam, e, Some((n_b, r))), &no_lift(1));
    let t_drive = e * MU_D * n_cam;
    let expected = (t_drive - c_d) / J;
    let k1 = rec.time.len() / 2;
    let k2 = rec.time.len() - 1;
    assert!(rec.velocity[k1][1] * r > 2.0 * V_S, "broke away by mid-run");
    let accel = (rec.velocity[k2][1] - rec.velocity[k1][1]) / (rec.time[k2] - rec.time[k1]);
    assert!(
        ((accel - expected) / expected).abs() < 1e-9,
        "slipping tappet accelerates at {accel} rad/s², (T − C_d)/J = {expected} rad/s²"
    );
}

/// Rotation does not feed back into the axial motion: a one-mass train driven by the
/// lift through a spring, with and without a rotating tappet pressed by that spring's
/// force, gives bit-identical axial histories (no axial element reads a rotation, and the
/// friction acts on the rotation only) — and the rotation does turn.
#[test]
fn rotation_does_not_feed_back_into_axial_motion() {
    let drive = |terms: &[(usize, f64)]| {
        let mut e = element(
            "drive",
            terms,
            ElementLaw::Spring(SpringLaw {
                preload: 50.0,
                stiffness: 4.0e5,
                damping: 20.0,
            }),
        );
        e.lift_coefficient = 1.0;
        e
    };
    let axial = Network {
        topology: "rotation_test".into(),
        coordinates: vec![coordinate("carrier", CoordinateKind::Translation, 0.1)],
        elements: vec![drive(&[(0, -1.0)])],
        valve: 0,
        valve_lash: 0.0,
        follower: FollowerGeometry::Flat,
        cam_drive: None,
    };
    let mut rotating = axial.clone();
    rotating
        .coordinates
        .push(coordinate("tappet_rotation", CoordinateKind::Rotation, J));
    rotating.elements.push(element(
        "cam_friction",
        &[(1, -1.0e-3)],
        ElementLaw::Friction(friction(0, MU_S, MU_D, true)),
    ));
    // A lift h = 1 mm·sin(2θ): the spring force, the normal force, varies.
    let flat = no_lift(1);
    let omega = flat.plan.omega;
    let times: Vec<f64> = common::table_times(&flat.plan).collect();
    let mut points = flat.points.to_vec();
    for (p, &t) in points.iter_mut().zip(&times) {
        let w = 2.0 * omega;
        p.lift = 1e-3 * (w * t).sin();
        p.lift_rate = 1e-3 * w * (w * t).cos();
        p.lift_accel = -1e-3 * w * w * (w * t).sin();
    }
    let exc = Excitation::from_points(flat.plan.clone(), points, 1.0, 0.0);
    let a = record(&axial, &exc);
    let b = record(&rotating, &exc);
    for k in 0..a.time.len() {
        assert_eq!(a.position[k][0].to_bits(), b.position[k][0].to_bits());
        assert_eq!(a.velocity[k][0].to_bits(), b.velocity[k][0].to_bits());
        assert_eq!(a.force[k][0].to_bits(), b.force[k][0].to_bits());
    }
    assert!(b.position.last().unwrap()[1] > 0.1, "the tappet turned");
}

/// Camshaft drive torque against the quasi-static closed form: a tappet (45 g) pressed on
/// a cam `h = A(1 − cos θ)/2` by a spring `F0 + k·q` through a contact of rate `k_c`, at
/// 60 rpm (inertia `m·ḧ` is 4e-5 of the load), no offset (the tappet does not turn), the
/// cam friction `μ_d·F_c` at the cam radius `r_b + h`. Quasi-statically
/// `F_c = (F0 + k·h)·k_c/(k_c + k)` (spring and contact in series), and
/// `T(θ) = F_c·(h'(θ) + μ_d·(r_b + h))`; over a revolution `F_c·h'` averages to 0 (the
/// spring's energy comes back), so the mean torque is `μ_d·mean(F_c·(r_b + h))`. The
/// tolerance 1e-3 covers the inertia (4e-5), the contact damping (~1e-4) and the sampled
/// peak (1e-7).
#[test]
fn camshaft_drive_torque_matches_the_quasi_static_closed_form() {
    let (m, f0, k, k_c, c_c, lift) = (0.045, 200.0, 40e3, 1e7, 130.0, 8e-3);
    let spring = |name: &str, terms: &[(usize, f64)], preload, stiffness, damping| {
        element(
            name,
            terms,
            ElementLaw::Spring(SpringLaw {
                preload,
                stiffness,
                damping,
            }),
        )
    };
    let mut cam = spring("cam_contact", &[(0, -1.0)], 0.0, k_c, c_c);
    cam.lift_coefficient = 1.0;
    let net = Network {
        topology: "rotation_test".into(),
        coordinates: vec![
            Coordinate {
                kinematic_ratio: 1.0,
                ..coordinate("tappet", CoordinateKind::Translation, m)
            },
            coordinate("tappet_rotation", CoordinateKind::Rotation, J),
            coordinate("valve_rotation", CoordinateKind::Rotation, 4e-6),
        ],
        elements: vec![
            cam,
            spring("valve_spring", &[(0, 1.0)], f0, k, 0.0),
            element(
                "cam_friction",
                &[(1, 0.0)],
                ElementLaw::Friction(friction(0, MU_S, MU_D, true)),
            ),
        ],
        valve: 0,
        valve_lash: 0.0,
        follower: FollowerGeometry::Flat,
        cam_drive: None,
    };
    net.check().expect("well formed");
    let steps = 20_000;
    let omega = 2.0 * PI;
    let plan = SpeedPlan {
        camshaft_rpm: 60.0,
        omega,
        steps_per_revolution: steps,
        step: 1.0 / steps as f64,
        revolutions: 2,
        settling_revolutions: 1,
        theta_start: 0.0,
    };
    let points = common::table_times(&plan)
        .map(|t| {
            let th = omega * t;
            ExcitationPoint {
                lift: lift * (1.0 - th.cos()) / 2.0,
                lift_rate: lift * omega * th.sin() / 2.0,
                lift_accel: lift * omega * omega * th.cos() / 2.0,
                cos_pressure: 1.0,
                sin_pressure: 0.0,
                inv_pitch_radius: 0.0,
                cam_radius: 1.0,
                sin_theta: th.sin(),
                cos_theta: th.cos(),
                sin_n_theta: 0.0,
                cos_n_theta: 0.0,
                after_peak: 0.0,
                gas_pressure: 0.0,
            }
        })
        .collect();
    let exc = Excitation::from_points(plan, points, 1.0, 0.0);
    let layout = MetricLayout::new(&net, 1);
    assert!(layout.rotation.is_some(), "rotation metrics laid out");
    // Static equilibrium on the base circle: the contact carries F0·k_c/(k_c + k).
    let f_static = f0 * k_c / (k_c + k);
    let u0 = [-f_static / k_c, 0.0, 0.0];
    let mut rec = Recording {
        every: 1000,
        ..Default::default()
    };
    let (status, metrics) =
        cpu::integrate_recorded(&net, &CamErrors::default(), &u0, &exc, &layout, &mut rec);
    assert_eq!(status, Status::Ok);
    let at = |name: &str| metrics[layout.index(name).expect(name)];
    let (mut t_max, mut t_min, mut t_sum) = (f64::NEG_INFINITY, f64::INFINITY, 0.0);
    let n = 200_000;
    for i in 0..n {
        let th = 2.0 * PI * i as f64 / n as f64;
        let h = lift * (1.0 - th.cos()) / 2.0;
        let h1 = lift * th.sin() / 2.0;
        let f = (f0 + k * h) * k_c / (k_c + k);
        let t = f * (h1 + MU_D * (BASE_RADIUS + h));
        t_max = t_max.max(t);
        t_min = t_min.min(t);
        t_sum += t;
    }
    let t_mean = t_sum / n as f64;
    for (name, want) in [
        ("camshaft_torque_max_nm", t_max),
        ("camshaft_torque_min_nm", t_min),
        ("camshaft_torque_mean_nm", t_mean),
    ] {
        let got = at(name);
        assert!(
            ((got - want) / want).abs() < 1e-3,
            "{name}: {got} N·m, quasi-static closed form {want} N·m"
        );
    }
    // The friction power is the cam friction's `μ_d·F_c·ω·(r_b + h)`: the mean torque
    // times ω, the spring's share averaging out.
    let p = at("cam_friction_power_mean_w");
    assert!(((p - t_mean * omega) / (t_mean * omega)).abs() < 1e-3);
    assert_eq!(
        at("valve_rotation_deg_per_rev"),
        0.0,
        "no offset, no rotation"
    );
}

/// Camshaft drive torque of a roller train (seed 000's rocker-roller study, the
/// `[camshaft_drive]` section) against the quasi-static power balance. At 50 rpm camshaft
/// the train's inertia and damping forces are negligible, so the torque is the rate at
/// which the train stores elastic energy, `T = dV/dθ = Σ_e F_e·dδ_e/dθ`, with every
/// element's force and deflection from the static equilibrium at each cam angle
/// (`model::statics`, central differences over 0.05°) — for a rigid train
/// `F_s·dL/dθ`, the valve-spring force times the valve lift's slope. This path never
/// uses the lever `(r_b + r_r + h)·sin α = s_h·cos α·h'` the metric is computed with,
/// so the pressure angle's projection and the roller geometry are what is tested. (The
/// rigid-train form alone is 1.9 % off here: the Hertz contact and the rocker chain,
/// seen at the valve through the 2.5 ratio, give some 5 N/µm against the 94 N/mm
/// spring, and the chain's elastic energy is part of the balance.) The cam friction adds
/// `μ·F_n·((r_b + r_r + h)·cos α − r_r)`, `F_n` the static cam-contact force; over a
/// revolution the elastic part averages to 0, so the mean torque is the friction's
/// alone and the friction power is that mean times ω.
///
/// Tolerances: peak and lowest torque to 0.5 %. Measured: both 0.23 % below the power
/// balance at 50 rpm and 0.20 % at 25 rpm, so the inertia's share (the valve's
/// 1.4 kg × 2.5·h''·ω², a few N against 1.6 kN) is 0.03 %; the rest is static. The
/// balance equals `Σ F_e·∂δ_e/∂θ` at fixed absolute coordinates (checked numerically
/// to 1e-6 while writing this test), and that differs from the lever form
/// `s_h·P(α)·h'` only by the cam contact's `∂P(α)/∂θ` terms — the pressure angle turning
/// the contact's projected coordinate terms — which the model's deflection rate, and so
/// the lever, leave out (±0.2 %, out of phase with the torque on either flank); the
/// sampled peaks differ by less than 1e-5. Mean torque and
/// friction power to 1 % of the mean: the elastic part cancels over the revolution to
/// the damping's hysteresis, and the mean is a 1 % share of the peak, so 1e-4 of the
/// peak is 1 % of the mean.
#[test]
fn camshaft_drive_torque_of_a_roller_train_matches_the_power_balance() {
    use valvetol::integrate;
    use valvetol::model::statics::{equilibrium, CamState};
    let path =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies/seed000_healthy.toml");
    let mu = 0.01;
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("camshaft_rpm = 800", "camshaft_rpm = 50")
        + &format!("\n[camshaft_drive]\ncam_friction = {mu}\n");
    let mut study = valvetol::study::Study::parse(&text, &path).unwrap();
    study.samples = 1;
    study.revolutions = 2;
    study.settling_revolutions = 1;
    let model = valvetol::model::Model::new(&study).unwrap();
    let plans = valvetol::runner::plans(&study, &model).unwrap();
    let exc = model.excitation(&plans[0], study.profile_error_order);
    let tol = study.tolerances();
    let variants = integrate::prepare(&study, &model, &tol, 0..1);
    let layout = &valvetol::metrics::MetricLayout::for_study(&study, &model).unwrap();
    // The drive alone lays out its four columns together, in this order, and none of
    // the [rotation] section's.
    let first = layout
        .index("camshaft_torque_max_nm")
        .expect("drive torque column");
    let names: Vec<&str> = layout.metrics[first..first + 4]
        .iter()
        .map(|m| m.name.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "camshaft_torque_max_nm",
            "camshaft_torque_min_nm",
            "camshaft_torque_mean_nm",
            "cam_friction_power_mean_w"
        ]
    );
    assert_eq!(layout.index("friction_power_mean_w"), None);
    assert_eq!(layout.index("valve_rotation_deg_per_rev"), None);
    let r = integrate::run_speed_cpu(&variants, &exc, layout, &|_| {});
    assert_eq!(r[0].status, Status::Ok);
    let at = |name: &str| r[0].metrics[layout.index(name).expect(name)];

    // The variant's own network (its tolerances are drawn); seed 000's cam: base radius
    // 9 mm, roller 4 mm.
    let net = &variants[0].network;
    assert_eq!(net.follower, FollowerGeometry::Roller { radius: 4e-3 });
    let (rb, rr) = (9e-3, 4e-3);
    let cam = net.find_element("cam_contact").unwrap();
    let n = 7200;
    let dtheta = 2.0 * PI / n as f64;
    let states: Vec<_> = (0..n)
        .map(|i| {
            let p = model.cam.evaluate(i as f64 * dtheta);
            let a = (p.d1 / (rb + rr + p.lift)).atan();
            let st = equilibrium(
                net,
                &CamState {
                    lift: p.lift,
                    cos_pressure: a.cos(),
                    sin_pressure: a.sin(),
                    gas_pressure: 0.0,
                },
            )
            .expect("static equilibrium");
            (p.lift, a.cos(), st)
        })
        .collect();
    let (mut t_max, mut t_min, mut tf_sum) = (f64::NEG_INFINITY, f64::INFINITY, 0.0);
    for i in 0..n {
        let (lift, cos_a, st) = &states[i];
        let (before, after) = (&states[(i + n - 1) % n].2, &states[(i + 1) % n].2);
        let elastic: f64 = (0..net.elements.len())
            .map(|e| st.forces[e] * (after.deflections[e] - before.deflections[e]) / (2.0 * dtheta))
            .sum();
        let friction = mu * st.forces[cam].abs() * ((rb + rr + lift) * cos_a - rr);
        let t = elastic + friction;
        t_max = t_max.max(t);
        t_min = t_min.min(t);
        tf_sum += friction;
    }
    let tf_mean = tf_sum / n as f64;
    eprintln!(
        "power balance: T max {t_max:.5} min {t_min:.5} mean {tf_mean:.6} N·m; metrics: {:.5} {:.5} {:.6}, power {:.6} W",
        at("camshaft_torque_max_nm"),
        at("camshaft_torque_min_nm"),
        at("camshaft_torque_mean_nm"),
        at("cam_friction_power_mean_w")
    );
    for (name, want) in [
        ("camshaft_torque_max_nm", t_max),
        ("camshaft_torque_min_nm", t_min),
    ] {
        let got = at(name);
        assert!(
            ((got - want) / want).abs() < 5e-3,
            "{name}: {got} N·m, quasi-static power balance {want} N·m"
        );
    }
    let mean = at("camshaft_torque_mean_nm");
    assert!(
        ((mean - tf_mean) / tf_mean).abs() < 1e-2,
        "mean torque {mean} N·m, the friction's {tf_mean} N·m"
    );
    let omega = exc.plan.omega;
    let p = at("cam_friction_power_mean_w");
    assert!(
        ((p - tf_mean * omega) / (tf_mean * omega)).abs() < 1e-2,
        "friction power {p} W, closed form {} W",
        tf_mean * omega
    );
}

/// The friction levers about the camshaft against the envelope geometry they come from.
/// A circular pad (or roller) of radius r whose centre rides at `R(θ)` on a fixed line
/// touches, in the cam's frame, the envelope of its circles `C(θ) = R(θ)·(cos θ, −sin θ)`:
/// the contact point is `P = C + r·u` with `u ⟂ dC/dθ` (on the shaft's side), and the
/// friction force along the tangent at P has the lever `|P·u|` about the camshaft. That is
/// computed here from `dC/dθ` by central differences, never from a pressure angle, and the
/// levers the drive torque uses — `(r_b + r_r + h)·cos α − r_r` for the lobe and
/// `R·cos α_c − r_c` with `R = R_0 + r_c − s·h` for a desmodromic closing cam — must match
/// it to 1e-9 m (the differences' truncation, ~1e-12 m at a 1e-5 rad step, and their
/// rounding, ~1e-10 m, lie below), over a whole revolution of the lift
/// `h = A(1 − cos θ)/2`.
#[test]
fn cam_friction_levers_match_the_envelope_of_the_follower_circles() {
    use valvetol::integrate::rotation::{closing_friction_lever, drive_friction_lever};
    let a = 12e-3; // lift, m (seed 002's 12 mm)
    let lift = |t: f64| a * (1.0 - t.cos()) / 2.0;
    let slope = |t: f64| a * t.sin() / 2.0;
    let envelope_lever = |centre: &dyn Fn(f64) -> f64, r: f64, t: f64| {
        let c = |t: f64| {
            let rr = centre(t);
            (rr * t.cos(), -rr * t.sin())
        };
        let d = 1e-5;
        let (p, m) = (c(t + d), c(t - d));
        let (dx, dy) = ((p.0 - m.0) / (2.0 * d), (p.1 - m.1) / (2.0 * d));
        let norm = (dx * dx + dy * dy).sqrt();
        let (cx, cy) = c(t);
        // Of the two normals to dC/dθ, the one pointing towards the shaft.
        let (mut ux, mut uy) = (-dy / norm, dx / norm);
        if ux * cx + uy * cy > 0.0 {
            (ux, uy) = (-ux, -uy);
        }
        let (px, py) = (cx + r * ux, cy + r * uy);
        (px * ux + py * uy).abs()
    };
    // Seed 002's opening pad (base radius 18 mm, pad 20 mm) and closing pad (27.5 mm, on
    // a closing cam of 30 mm with the valve closed, lift ratio 1).
    let (rb, rr) = (18e-3, 20e-3);
    let (r0, rc, s) = (30e-3, 27.5e-3, 1.0);
    let mut worst: f64 = 0.0;
    for i in 0..720 {
        let t = i as f64 * 2.0 * PI / 720.0;
        let (h, h1) = (lift(t), slope(t));
        let r_open = rb + rr + h;
        let cos_a = r_open / (r_open * r_open + h1 * h1).sqrt();
        let open = drive_friction_lever(rb, rr, h, cos_a);
        let open_env = envelope_lever(&|t| rb + rr + lift(t), rr, t);
        let close = closing_friction_lever(r0 + rc, rc, s, h, h1);
        let close_env = envelope_lever(&|t| r0 + rc - s * lift(t), rc, t);
        for (what, got, want) in [("lobe", open, open_env), ("closing cam", close, close_env)] {
            assert!(
                (got - want).abs() < 1e-9,
                "{what} at {:.1}°: lever {got} m, envelope {want} m",
                t.to_degrees()
            );
            worst = worst.max((got - want).abs());
        }
    }
    eprintln!("largest lever difference {worst:.2e} m");
}

/// A desmodromic train's closing cam rubs too (`[camshaft_drive]`, seed 002's medium
/// train at its 6000 rpm): moving the closing cam out by Δ = 10 mm (its radius under the
/// pad with the valve closed, 30 → 40 mm) lengthens its friction lever by
/// `d(R·cos α_c)/dR·Δ`, between 0 and 1.09·Δ (`R·cos α = R²/sqrt(R² + a²)`, whose
/// derivative `R(R² + 2a²)/(R² + a²)^{3/2}` lies in (0, 1.09]), and nothing else changes
/// (the drive friction does not act on the train). So the mean torque must rise, by at
/// most `μ·1.09·Δ·F_c,max`, and the power by that times ω; a closing cam whose friction
/// were left out would not move it at all. Without cam friction the radius is not asked
/// for; with it, it is required (a clear error naming the key).
#[test]
fn desmodromic_closing_cam_friction_counts_in_the_drive_torque() {
    use valvetol::integrate;
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("studies/seed002_desmodromic_medium.toml");
    let base = std::fs::read_to_string(&path).unwrap();
    let mu = 0.05;
    let missing = base.clone() + &format!("\n[camshaft_drive]\ncam_friction = {mu}\n");
    let study = valvetol::study::Study::parse(&missing, &path).unwrap();
    let Err(err) = valvetol::model::Model::new(&study) else {
        panic!("a desmodromic train with cam friction needs closing_cam_radius_mm");
    };
    assert!(
        err.to_string().contains("closing_cam_radius_mm"),
        "the error names the key: {err}"
    );
    let run = |radius_mm: f64| {
        let text = base.clone()
            + &format!(
                "\n[camshaft_drive]\ncam_friction = {mu}\nclosing_cam_radius_mm = {radius_mm}\n"
            );
        let mut study = valvetol::study::Study::parse(&text, &path).unwrap();
        study.samples = 1;
        study.revolutions = 2;
        study.settling_revolutions = 1;
        let model = valvetol::model::Model::new(&study).unwrap();
        let plans = valvetol::runner::plans(&study, &model).unwrap();
        let exc = model.excitation(&plans[0], study.profile_error_order);
        let tol = study.tolerances();
        let variants = integrate::prepare(&study, &model, &tol, 0..1);
        let layout = &valvetol::metrics::MetricLayout::for_study(&study, &model).unwrap();
        let r = integrate::run_speed_cpu(&variants, &exc, layout, &|_| {});
        assert_eq!(r[0].status, Status::Ok);
        let at = |name: &str| r[0].metrics[layout.index(name).expect(name)];
        (
            at("camshaft_torque_mean_nm"),
            at("cam_friction_power_mean_w"),
            at("closing_cam_contact_force_max_n"),
            exc.plan.omega,
        )
    };
    let (t30, p30, f_max, omega) = run(30.0);
    let (t40, p40, f40, _) = run(40.0);
    assert_eq!(f_max, f40, "the drive friction does not act on the train");
    let bound = mu * 1.09 * 10e-3 * f_max;
    eprintln!(
        "mean torque {t30:.5} → {t40:.5} N·m (rise {:.5}, bound {bound:.5}); power {p30:.2} → {p40:.2} W",
        t40 - t30
    );
    assert!(t40 > t30 && t40 - t30 <= bound, "rise {} N·m", t40 - t30);
    let dp = p40 - p30;
    assert!(
        ((dp - (t40 - t30) * omega) / dp).abs() < 1e-9,
        "power rise {dp} W against torque rise × ω {} W",
        (t40 - t30) * omega
    );
}

/// The valve spring's lateral force (`spring_eccentricity_mm`, seed 001 §3.4) on the
/// guide: `spring_lateral_rate_ratio × k × |e|` is added to the guide friction's normal
/// force whatever the spring's load, so with the same eccentricity a stiffer spring
/// presses the guide harder. Checked on the built network of seed 001's study at 36 and
/// 48 N/mm, with the rate given and with the rate from the wire geometry
/// (`G d⁴/(8 D³ n)`: 4 mm wire, 24 mm mean diameter, 4.75 active coils, 39.2 N/mm), and
/// in motion: a brake pressed by `N_b + N_0` against a constant friction moment lets a
/// slipping tappet accelerate at `(T − μ_d·(N_b + N_0)·r)/J` (exact for RK4, 1e-9).
#[test]
fn spring_eccentricity_adds_a_rate_proportional_side_load_on_the_guide() {
    let path =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("studies/seed001_rotation.toml");
    let base = std::fs::read_to_string(&path).unwrap();
    let guide_offset = |text: &str| {
        let study = valvetol::study::Study::parse(text, &path).unwrap();
        let v = valvetol::model::nominal_values(&study);
        let net = study.topology.build(&v).unwrap();
        let g = net.find_element("guide_friction").unwrap();
        match net.elements[g].law {
            ElementLaw::Friction(f) => f.normal_offset,
            _ => panic!("guide_friction is a friction element"),
        }
    };
    let with = |rate: &str, e: f64, chi: f64| {
        base.replace(
            "rate_n_per_mm = { nominal = 42, tol = 2.1 }",
            &format!("rate_n_per_mm = {rate}"),
        )
        .replace(
            "spring_eccentricity_mm = { nominal = 1.0, tol = 0.5 }\nspring_lateral_rate_ratio = 1.0",
            &format!("spring_eccentricity_mm = {e}\nspring_lateral_rate_ratio = {chi}"),
        )
    };
    assert_eq!(
        guide_offset(&with("36", 0.0, 1.0)),
        0.0,
        "no eccentricity, no lateral force"
    );
    for (rate, k) in [("36", 36e3), ("48", 48e3)] {
        let (e, chi) = (-1.5, 0.9); // the sign of e does not matter
        let n0 = guide_offset(&with(rate, e, chi));
        let want = chi * k * 1.5e-3;
        assert!(
            (n0 - want).abs() < 1e-9 * want,
            "{rate} N/mm: {n0} N against {want} N"
        );
    }
    let geometry = with("0", 1.0, 1.0)
        .replace("rate_n_per_mm = 0\n", "")
        .replace(
            "mass_g = 15\n",
            "mass_g = 15\nwire_diameter_mm = 4\nmean_diameter_mm = 24\nactive_coils = 4.75\n",
        );
    let k = 79.3e9 * 4e-3f64.powi(4) / (8.0 * 24e-3f64.powi(3) * 4.75);
    let n0 = guide_offset(&geometry);
    assert!(
        (n0 - k * 1e-3).abs() < 1e-9 * n0,
        "{n0} N against {} N",
        k * 1e-3
    );

    // In motion: the brake's normal force is its load plus the offset.
    let (e, r, n_b, n_0) = (1.0e-3, 0.015, 10.0, 4.0);
    let n_cam = 1.05 * MU_S * (n_b + n_0) * r / (e * MU_D);
    let mut net = tappet(n_cam, e, Some((n_b, r)));
    if let ElementLaw::Friction(f) = &mut net.elements[3].law {
        f.normal_offset = n_0;
    }
    let rec = record(&net, &no_lift(1));
    let expected = (e * MU_D * n_cam - MU_D * (n_b + n_0) * r) / J;
    let (k1, k2) = (rec.time.len() / 2, rec.time.len() - 1);
    assert!(rec.velocity[k1][1] * r > 2.0 * V_S, "broke away by mid-run");
    let accel = (rec.velocity[k2][1] - rec.velocity[k1][1]) / (rec.time[k2] - rec.time[k1]);
    assert!(
        ((accel - expected) / expected).abs() < 1e-9,
        "slipping tappet accelerates at {accel} rad/s², (T − μ_d·(N_b + N_0)·r)/J = {expected} rad/s²"
    );
}
