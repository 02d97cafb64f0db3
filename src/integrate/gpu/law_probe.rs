//! The shader's element laws against the Rust laws they are the f32 twins of.
//!
//! Contract under test: `force_spring`, `force_contact`, `force_gas` and `force_hydraulic`
//! of `shaders/integrate.wgsl` — the very functions both the generic and the specialised
//! shader call — compute, in f32, the laws of [`crate::model::law`] (the f64 laws both
//! CPU paths evaluate), from the element parameters the host packs for them
//! ([`super::element_params`]). A probe entry point is appended to the shader source and
//! dispatched over a grid of deflections, deflection rates, chamber and gas pressures
//! that opens and closes the contacts (elastic part alone, inside the damping's fade-in
//! depth, pulled back to zero by separation damping), opens the check valve in both its
//! branches and shuts it, and squeezes the chamber to its volume floor.
//!
//! Tolerances (`U = 2⁻²⁴`, f32's unit roundoff; one WGSL ULP is `2U`). Every parameter
//! and input is an f32 value, widened exactly for the f64 reference, so the only
//! difference is the shader's own rounding. WGSL's `+ − ×` round correctly (1 U); `/` is
//! within 2.5 ULP (5 U), `sqrt` inherits `1/inverseSqrt` (≤ 9 U), `pow(x, y)` inherits
//! `exp2(y·log2 x)` (≤ (9|t| + 8) U with `t = y·log2 x`: `log2`'s 3 ULP scaled by |t|,
//! then `exp2`'s 3 + 2|t| ULP). Each law's bound adds these along its longest chain and
//! is stated on the sum of the magnitudes of the terms it adds (`scale`), because terms
//! of opposite sign cancel (damping against elasticity, a contact pulled back to zero,
//! leakage against refill):
//! - spring `F0 + k δ + c δ̇`: three roundings → 4 U·scale;
//! - contact: the elastic products (≤ 3 U), the fade-in `s²(3 − 2s)` from `s = x·(1/d)`
//!   (≤ 12 U, 1/d rounded to f32 on the host) times `c·δ̇` (≤ 14 U), the sums → 16 U·scale,
//!   plus the Hertz power's own error on its term (10 U for `x·sqrt(x)`, the `pow` bound
//!   above for a general exponent);
//! - gas `A·Δp`: 2 U of the force; hydraulic force `F_s + A·max(P, 0)`: 4 U·scale;
//! - pressure rate `β/V·(A ẋ + Q_cv + Q_l)`: the laminar check-valve cubic is the longest
//!   chain (a division, a square root, five products: ≤ 40 U of the flow), the volume
//!   `V0 − A δ` loses `U·|A δ|/V` to cancellation near its floor, and `β/V` adds a
//!   division → `U·β/V·flows·(48 + 8·|A δ|/V)`, `flows = |A ẋ| + |Q_cv| + |Q_l|`.
//!
//!
//! The friction law (seed 001) has its own probe, because `force_friction` reads the
//! state around it — the pressing element's force, the axial and spin coordinates' speeds,
//! the camshaft speed of the uniform `params` — and leaves the dissipated power that
//! `friction_metrics` adds, with the cam friction's drive moment, to the measured stage's
//! drive: each case sets that state, and
//! the four outputs are held to [`crate::model::law::Friction`] at slips on, inside and
//! either side of the regularisation's `v_s` and `v_d`, of both signs, with and without
//! cross slip, under no normal force and under the guide's normal-force offset alone
//! (the bound is stated at `friction_reference`). The camshaft drive's friction levers
//! (`drive_friction_lever`, `closing_friction_lever`, which `rotation_sample` calls) are
//! probed against their [`crate::model::law`] twins too.
//!
//! These are the WGSL specification's worst cases; a law that differs by a wrong
//! constant, a swapped coefficient slot or a missed branch differs by far more.
//!
//! Needs a wgpu adapter (lavapipe will do). With `CI=true` a missing adapter fails the
//! test; otherwise it says why it skips and passes.

use bytemuck::{Pod, Zeroable};

use super::layout::{self, ElementParams};
use super::{element_params, power_code, GpuContext};
use crate::model::friction::FrictionLaw;
use crate::model::law::{Contact, Friction, Gas, HertzPower, Hydraulic, Spring};
use crate::model::network::{
    ContactLaw, Coordinate, CoordinateKind, Element, ElementLaw, FollowerGeometry, GasLaw,
    HydraulicLaw, Network, Projection, Role, SpringLaw, Term,
};

/// f32's unit roundoff.
const U: f64 = 1.0 / 16_777_216.0;

/// One evaluation: which law, its packed parameters and the state.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct LawCase {
    law: u32,
    power: u32,
    exponent: f32,
    pressure: f32,
    d: f32,
    dd: f32,
    gas: f32,
    pad: f32,
    p: ElementParams,
}

/// The probe: each invocation evaluates one case with the shader's own law functions and
/// writes (force, pressure rate).
const PROBE: &str = r#"
struct LawCase {
    law: u32,
    power: u32,
    exponent: f32,
    pressure: f32,
    d: f32,
    dd: f32,
    gas: f32,
    pad: f32,
    p: ElementParams,
}

@group(0) @binding(11) var<storage, read> probe_cases: array<LawCase>;
@group(0) @binding(12) var<storage, read_write> probe_out: array<vec2<f32>>;

@compute @workgroup_size(64)
fn law_probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&probe_cases) {
        return;
    }
    let c = probe_cases[i];
    var cam: Cam;
    cam.gas = c.gas;
    prt[0] = c.pressure;
    prate[0] = 0.0;
    var f: f32;
    if c.law == LAW_SPRING {
        f = force_spring(c.p, c.d, c.dd);
    } else if c.law == LAW_GAS {
        f = force_gas(c.p, cam);
    } else if c.law == LAW_HYDRAULIC {
        f = force_hydraulic(c.p, c.d, c.dd, 0u);
    } else {
        f = force_contact(c.p, c.d, c.dd, c.power, c.exponent);
    }
    probe_out[i] = vec2<f32>(f, prate[0]);
}
"#;

/// `x` rounded to f32 and widened back: a value both sides hold exactly.
fn f32_exact(x: f64) -> f64 {
    x as f32 as f64
}

/// The probe's network: one coordinate, one element per law under test.
fn probe_network() -> Network {
    let contact = |linear, quadratic, hertz, hertz_exponent, pen, sep, depth| {
        ElementLaw::Contact(ContactLaw {
            linear: f32_exact(linear),
            quadratic: f32_exact(quadratic),
            hertz: f32_exact(hertz),
            hertz_exponent,
            penetration_damping: f32_exact(pen),
            separation_damping: f32_exact(sep),
            damping_depth: f32_exact(depth),
        })
    };
    let laws = [
        ElementLaw::Spring(SpringLaw {
            preload: 300.0,
            stiffness: 40_000.0,
            damping: 5.0,
        }),
        // A roller's cam contact, Hertz 3/2 (the shipped studies' kh ≈ 4.7e10 N/m^1.5).
        contact(0.0, 0.0, 4.7e10, 1.5, 2000.0, 500.0, 5e-6),
        // A seat: linear only.
        contact(2e8, 0.0, 0.0, 1.5, 1500.0, 1500.0, 10e-6),
        // A line contact with every elastic part, general exponent.
        contact(1e7, 1e11, 5e9, 1.1, 800.0, 800.0, 2e-6),
        contact(0.0, 0.0, 1e12, 2.0, 300.0, 900.0, 3e-6),
        contact(5e7, 0.0, 1e8, 1.0, 300.0, 300.0, 1e-6),
        ElementLaw::Gas(GasLaw {
            area: f32_exact(8e-4),
        }),
        // The shipped lash adjuster's defaults (`[lash_adjuster]`, seed 004).
        ElementLaw::Hydraulic(HydraulicLaw {
            area: f32_exact(std::f64::consts::PI * 11e-3 * 11e-3 / 4.0),
            volume: f32_exact(400e-9),
            bulk_modulus: 1e9,
            supply_pressure: 3e5,
            spring_preload: 10.0,
            check_valve_coefficient: f32_exact(0.7 * 0.25e-6 * (2.0f64 / 850.0).sqrt()),
            laminar_pressure: 5e4,
            leakage_conductance: f32_exact(
                std::f64::consts::PI * 11e-3 * 4e-6f64.powi(3) / (12.0 * 10e-3 * 6e-3),
            ),
        }),
    ];
    Network {
        topology: "law_probe".into(),
        coordinates: vec![Coordinate {
            name: "mass".into(),
            kind: CoordinateKind::Translation,
            mass: 0.1,
            kinematic_ratio: 1.0,
        }],
        elements: laws
            .into_iter()
            .enumerate()
            .map(|(i, law)| Element {
                name: format!("element_{i}"),
                terms: vec![Term {
                    coordinate: 0,
                    coefficient: 1.0,
                    projection: Projection::One,
                }],
                lift_coefficient: 0.0,
                lift_projection: Projection::One,
                gap: 0.0,
                law,
                role: Role::Structure,
                hertz: None,
            })
            .collect(),
        valve: 0,
        valve_lash: 0.0,
        follower: FollowerGeometry::Flat,
        cam_drive: None,
    }
}

/// The states each law is evaluated at (f32 values): (d, dd, pressure, gas).
fn states(law: &ElementLaw) -> Vec<[f32; 4]> {
    let mut out = Vec::new();
    match law {
        ElementLaw::Spring(_) => {
            for d in [-1e-3, 0.0, 2e-4, 4e-3, 1e-2] {
                for dd in [-5.0, -0.1, 0.0, 0.7, 5.0] {
                    out.push([d, dd, 0.0, 0.0]);
                }
            }
        }
        ElementLaw::Contact(_) => {
            let ds = [
                -2e-5, -1e-6, 0.0, 1e-9, 3e-7, 1e-6, 2.5e-6, 5e-6, 7.5e-6, 1e-5, 2e-5, 4e-5, 6e-5,
            ];
            for d in ds {
                for dd in [-3.0, -1.0, -0.3, -0.05, 0.0, 0.05, 0.3, 1.0, 3.0] {
                    out.push([d, dd, 0.0, 0.0]);
                }
            }
        }
        ElementLaw::Gas(_) => {
            for gas in [-1e5, 0.0, 3e5, 5e6] {
                out.push([0.0, 0.0, 0.0, gas]);
            }
        }
        ElementLaw::Hydraulic(_) => {
            let pressures = [
                -2e5, 0.0, 1e5, 2.4e5, 2.6e5, 2.8e5, 2.95e5, 2.999e5, 3e5, 3.2e5, 1e6, 5e6, 2e7,
            ];
            for p in pressures {
                for d in [-1e-4, 0.0, 5e-5, 1e-3, 4.1e-3, 4.3e-3, 6e-3] {
                    for dd in [-0.5, 0.0, 0.2] {
                        out.push([d, dd, p, 0.0]);
                    }
                }
            }
        }
        ElementLaw::Friction(_) => {}
    }
    out
}

/// Runs the cases on the device through the entry point `entry` of `probe` (appended to
/// the shader): its outputs per case, `W` floats each. `params` is bound as the shader's
/// uniform `params` for a probe that reads it.
fn dispatch<C: Pod, const W: usize>(
    ctx: &GpuContext,
    probe: &str,
    entry: &str,
    cases: &[C],
    params: Option<&layout::Params>,
) -> Vec<[f32; W]>
where
    [f32; W]: Pod,
{
    let dev = &ctx.device;
    let source = format!("{}\n{probe}", super::SHADER);
    let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("law probe"),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("law probe"),
        layout: None,
        module: &module,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    });
    use wgpu::BufferUsages as B;
    let input = super::faults::upload(ctx, "cases", bytemuck::cast_slice(cases), B::STORAGE);
    // Prefilled with NaN, so an invocation that writes nothing shows.
    let sentinel = vec![[f32::NAN; W]; cases.len()];
    let output = super::faults::upload(
        ctx,
        "out",
        bytemuck::cast_slice(&sentinel),
        B::STORAGE | B::COPY_SRC,
    );
    let size = std::mem::size_of_val(sentinel.as_slice()) as u64;
    let staging = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size,
        usage: B::MAP_READ | B::COPY_DST,
        mapped_at_creation: false,
    });
    let uniform =
        params.map(|p| super::faults::upload(ctx, "params", bytemuck::bytes_of(p), B::UNIFORM));
    let mut entries = vec![
        wgpu::BindGroupEntry {
            binding: 11,
            resource: input.as_entire_binding(),
        },
        wgpu::BindGroupEntry {
            binding: 12,
            resource: output.as_entire_binding(),
        },
    ];
    if let Some(u) = &uniform {
        entries.push(wgpu::BindGroupEntry {
            binding: 0,
            resource: u.as_entire_binding(),
        });
    }
    let group = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("law probe"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &entries,
    });
    let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
        label: Some("law probe"),
    });
    {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("law probe"),
            timestamp_writes: None,
        });
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &group, &[]);
        pass.dispatch_workgroups((cases.len() as u32).div_ceil(64), 1, 1);
    }
    enc.copy_buffer_to_buffer(&output, 0, &staging, 0, size);
    ctx.queue.submit([enc.finish()]);
    let slice = staging.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    dev.poll(wgpu::PollType::wait_indefinitely())
        .expect("device poll");
    rx.recv().expect("map callback").expect("map");
    let view = staging.get_mapped_range(..).expect("mapped range");
    bytemuck::pod_collect_to_vec::<u8, [f32; W]>(&view)
}

/// The f64 reference of one case and the tolerance of each output: (force, force
/// tolerance, pressure rate, rate tolerance), with what the case exercises.
fn reference(law: &ElementLaw, s: [f32; 4], seen: &mut Seen) -> [f64; 4] {
    let [d, dd, pressure, gas] = s.map(f64::from);
    match law {
        ElementLaw::Spring(l) => {
            let f = Spring::of(l).force(d, dd);
            let scale = l.preload.abs() + (l.stiffness * d).abs() + (l.damping * dd).abs();
            [f, 4.0 * U * scale, 0.0, 0.0]
        }
        ElementLaw::Contact(l) => {
            let c = Contact::of(l);
            let f = c.force(d, dd);
            let x = d.max(0.0);
            let xp = c.power.of_penetration(x);
            let hertz_term = (c.hertz * xp).abs();
            let fade = c.damping_fade(x);
            let damping = if dd > 0.0 {
                c.penetration_damping
            } else {
                c.separation_damping
            } * fade
                * dd;
            let scale = (c.linear * x).abs() + (c.quadratic * x * x).abs() + hertz_term;
            let scale = scale + damping.abs();
            let power_error = match c.power {
                HertzPower::One | HertzPower::Two => 0.0,
                HertzPower::ThreeHalves => 10.0 * U,
                HertzPower::General(p) => {
                    let t = if x > 0.0 { (p * x.log2()).abs() } else { 0.0 };
                    (9.0 * t + 8.0) * U
                }
            };
            if d > 0.0 {
                seen.closed += 1;
                if fade > 0.0 && fade < 1.0 && dd != 0.0 {
                    seen.fading += 1;
                }
                if f == 0.0 {
                    seen.pulled_to_zero += 1;
                }
            } else {
                seen.open += 1;
            }
            [f, 16.0 * U * scale + power_error * hertz_term, 0.0, 0.0]
        }
        ElementLaw::Gas(l) => {
            let f: f64 = Gas::of(l).force(gas);
            [f, 2.0 * U * f.abs(), 0.0, 0.0]
        }
        ElementLaw::Hydraulic(l) => {
            let h = Hydraulic::of(l);
            let f = h.force(pressure);
            let f_tol = 4.0 * U * (h.spring_preload.abs() + (h.area * pressure.max(0.0)).abs());
            let rate = h.pressure_rate(pressure, d, dd);
            let dp = h.supply_pressure - pressure;
            let cv = h.check_valve_flow(dp);
            if dp <= 0.0 {
                seen.valve_shut += 1;
            } else if dp < h.laminar_pressure {
                seen.laminar += 1;
            } else {
                seen.orifice += 1;
            }
            let v = h.chamber_volume(d);
            if v == h.min_volume {
                seen.volume_floor += 1;
            }
            let flows = (h.area * dd).abs() + cv.abs() + h.leakage_flow(dp).abs();
            let rate_tol = U * h.bulk_modulus / v * flows * (48.0 + 8.0 * (h.area * d).abs() / v);
            [f, f_tol, rate, rate_tol]
        }
        ElementLaw::Friction(_) => unreachable!("friction has its own probe, below"),
    }
}

/// How many cases exercised each side of each law.
#[derive(Debug, Default)]
struct Seen {
    open: usize,
    closed: usize,
    fading: usize,
    pulled_to_zero: usize,
    valve_shut: usize,
    laminar: usize,
    orifice: usize,
    volume_floor: usize,
}

#[test]
fn the_shader_laws_agree_with_the_rust_laws_to_f32_rounding() {
    let ctx = match GpuContext::new() {
        Ok(c) => c,
        Err(e) => {
            assert!(
                std::env::var("CI").map_or(true, |v| v != "true"),
                "CI=true and no GPU adapter: {e}"
            );
            eprintln!("skipping: {e}");
            return;
        }
    };
    eprintln!("GPU adapter: {}", ctx.describe());
    let net = probe_network();
    net.check().expect("probe network");
    let mut cases = Vec::new();
    let mut which = Vec::new();
    for (ei, e) in net.elements.iter().enumerate() {
        let p = element_params(&net, ei, 1e-5);
        let (law, power, exponent) = match e.law {
            ElementLaw::Spring(_) => (layout::LAW_SPRING, 0, 0.0),
            ElementLaw::Gas(_) => (layout::LAW_GAS, 0, 0.0),
            ElementLaw::Hydraulic(_) => (layout::LAW_HYDRAULIC, 0, 0.0),
            ElementLaw::Contact(c) => (
                layout::LAW_CONTACT,
                power_code(c.hertz_exponent),
                c.hertz_exponent as f32,
            ),
            ElementLaw::Friction(_) => unreachable!("friction has its own probe, below"),
        };
        for s in states(&e.law) {
            let [d, dd, pressure, gas] = s;
            cases.push(LawCase {
                law,
                power,
                exponent,
                pressure,
                d,
                dd,
                gas,
                pad: 0.0,
                p,
            });
            which.push((ei, s));
        }
    }
    let out: Vec<[f32; 2]> = dispatch(&ctx, PROBE, "law_probe", &cases, None);
    assert_eq!(out.len(), cases.len());
    let mut seen = Seen::default();
    let mut worst = [0.0f64; 2];
    for (k, ((ei, s), g)) in which.iter().zip(&out).enumerate() {
        let law = &net.elements[*ei].law;
        let [f, f_tol, rate, rate_tol] = reference(law, *s, &mut seen);
        let what = format!("case {k}: element {ei} ({law:?}) at (d, dd, P, gas) = {s:?}");
        for (i, (gpu, cpu, tol)) in [(g[0], f, f_tol), (g[1], rate, rate_tol)]
            .into_iter()
            .enumerate()
        {
            let gpu = f64::from(gpu);
            assert!(gpu.is_finite(), "{what}: the shader gave {gpu}");
            let err = (gpu - cpu).abs();
            assert!(
                err <= tol,
                "{what}: {} {gpu:e} on the GPU against {cpu:e} in f64: off by {err:.3e}, \
                 tolerance {tol:.3e}",
                ["force", "pressure rate"][i]
            );
            if tol > 0.0 {
                worst[i] = worst[i].max(err / tol);
            }
        }
    }
    eprintln!(
        "{} cases; worst error / tolerance: force {:.3}, pressure rate {:.3}; {seen:?}",
        cases.len(),
        worst[0],
        worst[1]
    );
    // The grid really reached every branch of the laws.
    assert!(seen.open > 50 && seen.closed > 200, "{seen:?}");
    assert!(seen.fading > 20 && seen.pulled_to_zero > 10, "{seen:?}");
    assert!(
        seen.valve_shut > 20 && seen.laminar > 20 && seen.orifice > 20,
        "{seen:?}"
    );
    assert!(seen.volume_floor > 20, "{seen:?}");
}

/// One friction evaluation: the element's structure (`source` its pressing element,
/// `axial` its axial coordinate or NONE, `spin` its first term's coordinate, `flags`),
/// its packed parameters and the state.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct FrictionCase {
    source: u32,
    axial: u32,
    spin: u32,
    flags: u32,
    /// The pressing element's force, N.
    pressing: f32,
    /// The slip from the coordinates, m/s.
    dd: f32,
    /// The axial coordinate's deviation speed, m/s, and its kinematic ratio.
    axial_speed: f32,
    axial_kappa: f32,
    /// The spin coordinate's speed, rad/s.
    spin_speed: f32,
    /// Cam lift h (m) and lift rate ḣ (m/s).
    lift: f32,
    rate: f32,
    pad: f32,
    p: ElementParams,
}

/// The friction probe: each invocation sets the state `force_friction` reads (the pressing
/// force in `ef`, the speeds in `vt`, `kappa`), calls it, then `friction_metrics` on what
/// it left, as the measured stage does, and writes (force, the spin coordinate's
/// generalised force, dissipated power, drive moment).
const FRICTION_PROBE: &str = r#"
struct FrictionCase {
    source: u32,
    axial: u32,
    spin: u32,
    flags: u32,
    pressing: f32,
    dd: f32,
    axial_speed: f32,
    axial_kappa: f32,
    spin_speed: f32,
    lift: f32,
    rate: f32,
    pad: f32,
    p: ElementParams,
}

@group(0) @binding(11) var<storage, read> friction_cases: array<FrictionCase>;
@group(0) @binding(12) var<storage, read_write> friction_out: array<vec4<f32>>;

@compute @workgroup_size(64)
fn friction_probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&friction_cases) {
        return;
    }
    let c = friction_cases[i];
    ef[c.source] = c.pressing;
    if c.axial != NONE {
        vt[c.axial] = c.axial_speed;
        kappa[c.axial] = c.axial_kappa;
    }
    vt[c.spin] = c.spin_speed;
    a[c.spin] = 0.0;
    var cam: Cam;
    cam.lift = c.lift;
    cam.rate = c.rate;
    rotation_stage_start();
    let f = force_friction(c.p, c.source, c.axial, c.flags, c.dd, c.spin, cam);
    friction_metrics(c.p.k4, c.flags, f, friction_power, cam);
    friction_out[i] = vec4<f32>(f, a[c.spin], rot_power, rot_torque);
}
"#;

/// Camshaft speed of the friction probe, rad/s (an f32 value).
const PROBE_OMEGA: f64 = 200.0;

/// The friction probe's network: three translations and a rotation, a pressing spring
/// and friction elements like `add_rotation`'s (every coefficient an f32 value), plus
/// one whose dynamic coefficient exceeds the static (the transition rising).
fn friction_network() -> Network {
    let coordinate = |name: &str, kind| Coordinate {
        name: name.into(),
        kind,
        mass: 1e-5,
        kinematic_ratio: 0.0,
    };
    let law = |mu_s: f64, mu_d: f64, v_s: f64| FrictionLaw {
        normal_element: 0,
        normal_ratio: 1.0,
        normal_offset: 0.0,
        static_coefficient: f32_exact(mu_s),
        dynamic_coefficient: f32_exact(mu_d),
        static_velocity: f32_exact(v_s),
        cam_drive_radius: None,
        cam_width: 0.0,
        axial: None,
    };
    let friction = [
        // cam_friction: the cam surface slides under the tappet at ω(r_b + h).
        (
            2,
            -1e-3,
            FrictionLaw {
                cam_drive_radius: Some(f32_exact(0.015)),
                cam_width: f32_exact(0.012),
                ..law(0.23, 0.16, 1e-3)
            },
        ),
        // bore_friction: across it the tappet's axial speed.
        (
            2,
            0.015,
            FrictionLaw {
                axial: Some(0),
                ..law(0.11, 0.075, 1e-3)
            },
        ),
        // tip_friction.
        (2, 2.0 / 3.0 * 3.5e-3, law(0.23, 0.16, 1e-3)),
        // guide_friction: a side-load share of the spring's force plus its lateral force.
        (
            3,
            3.5e-3,
            FrictionLaw {
                axial: Some(1),
                normal_ratio: f32_exact(0.05),
                normal_offset: f32_exact(6.5),
                ..law(0.11, 0.075, 1e-3)
            },
        ),
        // μ_d > μ_s, another slip scale.
        (3, 1e-3, law(0.1, 0.2, 5e-4)),
    ];
    let element = |name: String, coordinate: usize, coefficient: f64, law| Element {
        name,
        terms: vec![Term {
            coordinate,
            coefficient,
            projection: Projection::One,
        }],
        lift_coefficient: 0.0,
        lift_projection: Projection::One,
        gap: 0.0,
        law,
        role: Role::Structure,
        hertz: None,
    };
    let mut elements = vec![element(
        "load".into(),
        0,
        1.0,
        ElementLaw::Spring(SpringLaw {
            preload: 300.0,
            stiffness: 40_000.0,
            damping: 0.0,
        }),
    )];
    for (i, (spin, lever, law)) in friction.into_iter().enumerate() {
        elements.push(element(
            format!("friction_{i}"),
            spin,
            lever,
            ElementLaw::Friction(law),
        ));
    }
    Network {
        topology: "friction_probe".into(),
        coordinates: vec![
            coordinate("tappet", CoordinateKind::Translation),
            coordinate("valve", CoordinateKind::Translation),
            coordinate("tappet_rotation", CoordinateKind::Rotation),
            coordinate("valve_rotation", CoordinateKind::Rotation),
        ],
        elements,
        valve: 1,
        valve_lash: 0.0,
        follower: FollowerGeometry::Flat,
        cam_drive: None,
    }
}

/// A friction state: (pressing force, dd, axial speed, axial κ, spin speed, lift, rate).
type FrictionState = [f32; 7];

/// The states a friction element is evaluated at: slips on, inside and either side of
/// `v_s` and `v_d = 2·v_s`, of both signs, at rest and sliding fast, with and without a
/// cross slip, under no normal force, a pulling (negative) and a pushing one; for the cam
/// contact, slips `dd` that the cam surface's `ω(r_b + h)` brings back near zero.
fn friction_states(law: &FrictionLaw) -> Vec<FrictionState> {
    let v_s = law.static_velocity;
    let near = [
        0.0, 0.01, -0.01, 0.5, -0.5, 0.999, -0.999, 1.0, -1.0, 1.001, -1.001, 1.5, -1.5, 1.999,
        -1.999, 2.0, -2.0, 2.001, -2.001, 30.0, -30.0,
    ];
    let slips: Vec<f64> = near.iter().map(|k| k * v_s).chain([3.0, -3.0]).collect();
    let pressing = [0.0, 40.0, -350.0, 900.0];
    let mut out = Vec::new();
    let state = |n: f64, dd: f64, v: f64, kappa: f64, spin: f64, lift: f64, rate: f64| {
        [n, dd, v, kappa, spin, lift, rate].map(|x| x as f32)
    };
    if let Some(r_b) = law.cam_drive_radius {
        for lift in [0.0, 4e-3] {
            for rate in [0.0, 1.5] {
                let surface = PROBE_OMEGA * (r_b + lift);
                for k in [0.0, 0.5, -0.5, 1.0, -1.0, 1.5, -1.5, 2.0, -2.0, 10.0, -10.0] {
                    for spin in [0.0, 0.05, -0.3] {
                        for n in &pressing[..3] {
                            out.push(state(*n, k * v_s - surface, 0.0, 0.0, spin, lift, rate));
                        }
                    }
                }
            }
        }
    } else {
        let cross: &[(f64, f64)] = if law.axial.is_some() {
            &[(0.0, 0.0), (7e-4, 0.0), (0.3, 1.2)]
        } else {
            &[(0.0, 0.0)]
        };
        for &(v, rate) in cross {
            for dd in &slips {
                for n in pressing {
                    out.push(state(n, *dd, v, 0.8, 0.0, 0.0, rate));
                }
            }
        }
    }
    out
}

/// How many friction cases exercised each part of the law.
#[derive(Debug, Default)]
struct FrictionSeen {
    sticking: usize,
    transition: usize,
    sliding: usize,
    negative: usize,
    positive: usize,
    no_normal_force: usize,
    offset_only: usize,
    cross_slip: usize,
    cam: usize,
}

/// The f64 reference of one friction case — [`Friction`], the law both CPU paths run —
/// as (force, spin moment, power, drive moment), and the tolerance of each.
///
/// The tolerance, from the f32 operations (`U` as above): with `G = 1.5·max(μ_s, μ_d)/v_s`,
/// the bound of `μ(x)/x` over every `x`, `|x·d(μ/x)/dx| <= 2G` (the transition's slope is
/// at most `1.5·|μ_d − μ_s|/v_s`), so the force `N·g(x)·s` moves by at most
/// `N·G·(3|δs| + |δw|)` for slip errors `δs`, `δw`. The slip `dd + ω(r_b + h)` is good to
/// 3 U of `Σs = |dd| + ω(r_b + h)` (which a cam contact's near-zero slip cancels down
/// from), the cross slip `v + κ·ḣ` to 2 U of `Σw = |v| + |κ·ḣ|`, or the cam contact's
/// `ρ·φ̇` to 16 U of itself (`ḣ/ω` a division, the square root 9 U); `|S|` adds 12 U,
/// which moves `g` by 24 U·G, and `g`'s own chain (two divisions and the cubic) 19 U·G,
/// the products 4 U: in all under `56 U·N·G·Σs + 16 U·N·G·Σw`. Every output is stated
/// against `B = 64 U·N·G·(Σs + Σw)` times its own lever: 1 for the force, `ρ` (15 U more,
/// within the margin) for the spin moment, `r_b + h` for the drive moment, and
/// `(Σs + Σw)` for the power `N·g·|S|²` (its derivative in `|S|` is at most `2N·G·|S|`).
/// Under no normal force every output is exactly 0.
fn friction_reference(
    law: &FrictionLaw,
    s: FrictionState,
    seen: &mut FrictionSeen,
) -> [(f64, f64); 4] {
    let [pressing, dd, v, kappa, spin, lift, rate] = s.map(f64::from);
    let f = Friction::of(law);
    let n = f.normal_force(pressing);
    let sl = f.slip(dd, PROBE_OMEGA, lift);
    let axial = if law.axial.is_some() {
        v + kappa * rate
    } else {
        0.0
    };
    let (w, rho) = f.cross_slip(axial, spin, PROBE_OMEGA, rate);
    let ng = f.force_per_slip(n, sl, w);
    let force = ng * sl;
    let moment = rho.map_or(0.0, |r| -(r * ng * w));
    let power = f.power(n, sl, w);
    let drive = f.drive_lever(lift).map_or(0.0, |r| force * r);
    let sum_s = dd.abs() + f.drive_radius.map_or(0.0, |r| PROBE_OMEGA * (r + lift));
    let sum_w = if rho.is_some() {
        w.abs()
    } else {
        v.abs() + (kappa * rate).abs()
    };
    let g = 1.5 * law.static_coefficient.max(law.dynamic_coefficient) / law.static_velocity;
    let b = 64.0 * U * n * g * (sum_s + sum_w);
    let x = (sl * sl + w * w).sqrt();
    let v_s = law.static_velocity;
    if x <= v_s {
        seen.sticking += 1;
    } else if x < 2.0 * v_s {
        seen.transition += 1;
    } else {
        seen.sliding += 1;
    }
    if sl < 0.0 {
        seen.negative += 1;
    } else if sl > 0.0 {
        seen.positive += 1;
    }
    if n == 0.0 {
        seen.no_normal_force += 1;
    } else if pressing == 0.0 {
        seen.offset_only += 1;
    }
    if w != 0.0 {
        seen.cross_slip += 1;
    }
    if rho.is_some() {
        seen.cam += 1;
    }
    [
        (force, b),
        (moment, b * rho.unwrap_or(0.0)),
        (power, b * (sum_s + sum_w)),
        (drive, b * f.drive_lever(lift).unwrap_or(0.0)),
    ]
}

#[test]
fn the_shader_friction_law_agrees_with_the_rust_law_to_f32_rounding() {
    let ctx = match GpuContext::new() {
        Ok(c) => c,
        Err(e) => {
            assert!(
                std::env::var("CI").map_or(true, |v| v != "true"),
                "CI=true and no GPU adapter: {e}"
            );
            eprintln!("skipping: {e}");
            return;
        }
    };
    eprintln!("GPU adapter: {}", ctx.describe());
    let net = friction_network();
    net.check().expect("probe network");
    let mut cases = Vec::new();
    let mut which = Vec::new();
    for (ei, e) in net.elements.iter().enumerate() {
        let ElementLaw::Friction(law) = e.law else {
            continue;
        };
        let p = element_params(&net, ei, 1e-5);
        let flags = if law.cam_drive_radius.is_some() {
            layout::FLAG_CAM_FRICTION
        } else {
            0
        };
        for s in friction_states(&law) {
            let [pressing, dd, axial_speed, axial_kappa, spin_speed, lift, rate] = s;
            cases.push(FrictionCase {
                source: law.normal_element as u32,
                axial: law.axial.map_or(layout::NONE, |a| a as u32),
                spin: e.terms[0].coordinate as u32,
                flags,
                pressing,
                dd,
                axial_speed,
                axial_kappa,
                spin_speed,
                lift,
                rate,
                pad: 0.0,
                p,
            });
            which.push((law, s));
        }
    }
    let params = layout::Params {
        omega: PROBE_OMEGA as f32,
        ..Default::default()
    };
    let out: Vec<[f32; 4]> = dispatch(
        &ctx,
        FRICTION_PROBE,
        "friction_probe",
        &cases,
        Some(&params),
    );
    assert_eq!(out.len(), cases.len());
    let mut seen = FrictionSeen::default();
    let mut worst = [0.0f64; 4];
    for (k, ((law, s), g)) in which.iter().zip(&out).enumerate() {
        let expected = friction_reference(law, *s, &mut seen);
        let what = format!("case {k}: {law:?} at (N source, dd, v, κ, φ̇, h, ḣ) = {s:?}");
        for (i, ((cpu, tol), gpu)) in expected.into_iter().zip(g).enumerate() {
            let gpu = f64::from(*gpu);
            assert!(gpu.is_finite(), "{what}: the shader gave {gpu}");
            let err = (gpu - cpu).abs();
            assert!(
                err <= tol,
                "{what}: {} {gpu:e} on the GPU against {cpu:e} in f64: off by {err:.3e}, \
                 tolerance {tol:.3e}",
                ["force", "spin moment", "power", "drive moment"][i]
            );
            if tol > 0.0 {
                worst[i] = worst[i].max(err / tol);
            }
        }
    }
    eprintln!(
        "{} friction cases; worst error / tolerance: force {:.3}, spin moment {:.3}, \
         power {:.3}, drive moment {:.3}; {seen:?}",
        cases.len(),
        worst[0],
        worst[1],
        worst[2],
        worst[3]
    );
    // The grid really reached every part of the law.
    assert!(
        seen.sticking > 100 && seen.transition > 100 && seen.sliding > 100,
        "{seen:?}"
    );
    assert!(seen.negative > 100 && seen.positive > 100, "{seen:?}");
    assert!(
        seen.no_normal_force > 50 && seen.offset_only > 10,
        "{seen:?}"
    );
    assert!(seen.cross_slip > 100 && seen.cam > 100, "{seen:?}");
}

/// The `[camshaft_drive]` friction levers at one cam state: the lobe's (base radius,
/// roller radius, lift, cos α) and a desmodromic closing cam's (pad centre with the valve
/// closed, pad radius, lift ratio, lift slope h').
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct LeverCase {
    base_radius: f32,
    roller_radius: f32,
    lift: f32,
    cos_p: f32,
    centre_closed: f32,
    pad_radius: f32,
    lift_ratio: f32,
    lift_slope: f32,
}

/// The lever probe: the shader's two lever functions, which `rotation_sample` calls.
const LEVER_PROBE: &str = r#"
struct LeverCase {
    base_radius: f32,
    roller_radius: f32,
    lift: f32,
    cos_p: f32,
    centre_closed: f32,
    pad_radius: f32,
    lift_ratio: f32,
    lift_slope: f32,
}

@group(0) @binding(11) var<storage, read> lever_cases: array<LeverCase>;
@group(0) @binding(12) var<storage, read_write> lever_out: array<vec2<f32>>;

@compute @workgroup_size(64)
fn lever_probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&lever_cases) {
        return;
    }
    let c = lever_cases[i];
    lever_out[i] = vec2<f32>(
        drive_friction_lever(c.base_radius, c.roller_radius, c.lift, c.cos_p),
        closing_friction_lever(c.centre_closed, c.pad_radius, c.lift_ratio, c.lift,
                               c.lift_slope));
}
"#;

/// The drive friction's levers against [`crate::model::law::drive_friction_lever`] and
/// [`crate::model::law::closing_friction_lever`], the functions the CPU runs. Bounds: the
/// lobe's lever is three roundings on `(r_b + r_r + h)·cos α` and one on the difference,
/// `4 U·((r_b + r_r + h) + r_r)`; the closing cam's `R = R_0 + r_c − s·h` is good to
/// `2 U·(R_0 + r_c + s·h)`, which `R²/sqrt(R² + (s·h')²)` carries at most doubled, plus
/// that chain's own 24 U (a square root, a division, four products, a sum) and the
/// difference: under `40 U·(R_0 + r_c + s·h + r_c)`.
#[test]
fn the_shader_drive_friction_levers_agree_with_the_rust_levers_to_f32_rounding() {
    let ctx = match GpuContext::new() {
        Ok(c) => c,
        Err(e) => {
            assert!(
                std::env::var("CI").map_or(true, |v| v != "true"),
                "CI=true and no GPU adapter: {e}"
            );
            eprintln!("skipping: {e}");
            return;
        }
    };
    let mut cases = Vec::new();
    for roller_radius in [0.0f32, 0.011] {
        for lift in [0.0f32, 1e-3, 4.5e-3, 10e-3] {
            for cos_p in [1.0f32, 0.95, 0.8] {
                for lift_ratio in [0.9f32, 1.1] {
                    for lift_slope in [-0.02f32, 0.0, 0.015] {
                        cases.push(LeverCase {
                            base_radius: 0.018,
                            roller_radius,
                            lift,
                            cos_p,
                            centre_closed: 0.038,
                            pad_radius: 0.008,
                            lift_ratio,
                            lift_slope,
                        });
                    }
                }
            }
        }
    }
    let out: Vec<[f32; 2]> = dispatch(&ctx, LEVER_PROBE, "lever_probe", &cases, None);
    assert_eq!(out.len(), cases.len());
    let mut worst = [0.0f64; 2];
    for (c, g) in cases.iter().zip(&out) {
        let [rb, rr, h, cos_p, centre, pad, s, slope] = [
            c.base_radius,
            c.roller_radius,
            c.lift,
            c.cos_p,
            c.centre_closed,
            c.pad_radius,
            c.lift_ratio,
            c.lift_slope,
        ]
        .map(f64::from);
        let lobe = crate::model::law::drive_friction_lever(rb, rr, h, cos_p);
        let closing = crate::model::law::closing_friction_lever(centre, pad, s, h, slope);
        let tolerances = [
            4.0 * U * (rb + 2.0 * rr + h),
            40.0 * U * (centre + s * h + pad),
        ];
        for (i, (cpu, tol)) in [lobe, closing].into_iter().zip(tolerances).enumerate() {
            let gpu = f64::from(g[i]);
            let err = (gpu - cpu).abs();
            assert!(
                err <= tol,
                "{c:?}: {} lever {gpu:e} on the GPU against {cpu:e}: off by {err:.3e}, \
                 tolerance {tol:.3e}",
                ["lobe", "closing cam"][i]
            );
            worst[i] = worst[i].max(err / tol);
        }
    }
    eprintln!(
        "{} lever cases; worst error / tolerance: lobe {:.3}, closing cam {:.3}",
        cases.len(),
        worst[0],
        worst[1]
    );
}
