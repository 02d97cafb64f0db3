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
//! These are the WGSL specification's worst cases; a law that differs by a wrong
//! constant, a swapped coefficient slot or a missed branch differs by far more.
//!
//! Needs a wgpu adapter (lavapipe will do). With `CI=true` a missing adapter fails the
//! test; otherwise it says why it skips and passes.

use bytemuck::{Pod, Zeroable};

use super::layout::{self, ElementParams};
use super::{element_params, power_code, GpuContext};
use crate::model::law::{Contact, Gas, HertzPower, Hydraulic, Spring};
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

/// Runs the cases on the device: (force, pressure rate) per case.
fn dispatch(ctx: &GpuContext, cases: &[LawCase]) -> Vec<[f32; 2]> {
    let dev = &ctx.device;
    let source = format!("{}\n{PROBE}", super::SHADER);
    let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("law probe"),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("law probe"),
        layout: None,
        module: &module,
        entry_point: Some("law_probe"),
        compilation_options: Default::default(),
        cache: None,
    });
    use wgpu::BufferUsages as B;
    let input = super::faults::upload(ctx, "cases", bytemuck::cast_slice(cases), B::STORAGE);
    // Prefilled with NaN, so an invocation that writes nothing shows.
    let sentinel = vec![[f32::NAN; 2]; cases.len()];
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
    let group = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("law probe"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 11,
                resource: input.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 12,
                resource: output.as_entire_binding(),
            },
        ],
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
    bytemuck::pod_collect_to_vec::<u8, [f32; 2]>(&view)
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
        ElementLaw::Friction(_) => unreachable!("friction is not probed here"),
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
            ElementLaw::Friction(_) => unreachable!(),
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
    let out = dispatch(&ctx, &cases);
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
