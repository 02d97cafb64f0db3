//! The integrator shader specialised to one network structure.
//!
//! Contract: [`shader_for`] returns the WGSL of `shaders/integrate.wgsl` with every block
//! between `// specialize:begin NAME` and `// specialize:end NAME` replaced by
//! straight-line code for one [`NetworkCode`]: the coordinate, chamber and contact counts,
//! the valve coordinate, and each element's law, terms, projections, chamber, contact
//! slot and metric flags become constants. The element laws, the metric code and every
//! struct and binding stay the template's own (the generated code only calls them), so
//! the specialised shader computes the generic one's numbers in the same order; no
//! topology appears here, only the element table.
//!
//! Why: the generic shader indexes its per-invocation arrays (`u`, `v`, `ut`, `a`, …)
//! with coordinates read from the element table, so a compiler must keep them in
//! addressable memory (on a GPU: thread-local memory, not registers). With every index a
//! constant, and no loop left but the step loop and the camshaft-order loop, they can
//! live in registers. The measured stage's metrics (`measure_stage`) become straight-line
//! too, so the specialised shader's loop count per step does not depend on the network. The speed-up is measured by `benches/throughput.rs` (`gpu` against
//! `gpu-generic`).

use std::fmt::Write as _;

use super::layout::{self, ElementShape};

/// One element as the generated code needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct ElementCode {
    /// `LAW_*` code.
    pub law: u32,
    /// `POWER_*` code (contacts).
    pub power: u32,
    /// Hertz exponent (contacts with `POWER_GENERAL`).
    pub exponent: f32,
    /// Chamber index (hydraulic elements) or `NONE`.
    pub chamber: u32,
    /// `ContactAcc` slot or `NONE`.
    pub contact_slot: u32,
    /// `FLAG_*` bits.
    pub flags: u32,
    /// (coordinate, projection code) of each term, in term order.
    pub terms: Vec<(u32, u32)>,
    /// [`layout::LAW_FRICTION`]: the normal force's element and the cross-slip
    /// coordinate (or `NONE`).
    pub source: u32,
    /// Cross-slip coordinate of a friction element, or `NONE`.
    pub axial: u32,
    /// Whether a friction law or the drive torque reads this element's force back.
    pub store_force: bool,
}

/// The structure of one network, everything the generated code fixes.
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkCode {
    /// Coordinates.
    pub coordinates: u32,
    /// Hydraulic chambers.
    pub chambers: u32,
    /// Monitored contacts (`ContactAcc` slots).
    pub contacts: u32,
    /// The valve coordinate.
    pub valve: u32,
    /// Elements, in element order.
    pub elements: Vec<ElementCode>,
    /// Whether the network has rotation or camshaft-drive metrics (`rotation_sample`).
    pub rotation: bool,
}

impl NetworkCode {
    /// From the host's element shapes and each element's term count.
    pub(crate) fn new(
        shapes: &[ElementShape],
        terms: &[usize],
        coordinates: usize,
        chambers: usize,
        contacts: usize,
        valve: usize,
    ) -> NetworkCode {
        let elements = shapes
            .iter()
            .zip(terms)
            .map(|(s, &n)| {
                let all = [
                    (s.coord0, s.proj0),
                    (s.coord1, s.proj1),
                    (s.coord2, s.proj2),
                    (s.coord3, s.proj3),
                ];
                ElementCode {
                    law: s.law,
                    power: s.power,
                    exponent: s.exponent,
                    chamber: s.chamber,
                    contact_slot: s.contact_slot,
                    flags: s.flags,
                    terms: all[..n.min(all.len())].to_vec(),
                    source: s.source,
                    axial: s.axial,
                    store_force: false,
                }
            })
            .collect();
        NetworkCode {
            coordinates: coordinates as u32,
            chambers: chambers as u32,
            contacts: contacts as u32,
            valve: valve as u32,
            elements,
            rotation: false,
        }
    }
}

/// Loop-header executions of one step in a specialised shader: the step loop's trip, the
/// camshaft-order loop (entered once, `orders` trips) and, in a step where a contact
/// switches, the substep loop (entered once, [`SUBSTEPS`](crate::integrate::plan::SUBSTEPS)
/// trips); nothing else loops.
pub fn loop_iterations_per_step(orders: usize) -> u32 {
    (1 + orders + 1 + crate::integrate::plan::SUBSTEPS + 1) as u32
}

/// Steps per dispatch of a specialised shader under the loop budget: no loop runs
/// outside the step loop (prologue, epilogue and end of revolution are straight-line).
pub fn chunk_steps_for(orders: usize) -> u32 {
    (super::LOOP_BUDGET / loop_iterations_per_step(orders)).clamp(1, super::MAX_CHUNK_STEPS)
}

/// The template's blocks, each replaced by the generated code for `net`.
///
/// # Panics
/// Never for the shipped template: every block it names is generated here
/// (`tests/shader_validation.rs` validates the result for every shipped study).
pub fn shader_for(net: &NetworkCode) -> String {
    let mut out = super::SHADER.to_string();
    for (name, code) in blocks(net) {
        out = replace_block(&out, name, &code)
            .unwrap_or_else(|| panic!("integrate.wgsl lacks the block `{name}`"));
    }
    out
}

fn replace_block(src: &str, name: &str, code: &str) -> Option<String> {
    let begin = format!("// specialize:begin {name}\n");
    let end = format!("// specialize:end {name}\n");
    let a = src.find(&begin)?;
    let b = a + src[a..].find(&end)?;
    Some(format!(
        "{}// specialized: {name}\n{code}{}",
        &src[..a],
        &src[b + end.len()..]
    ))
}

/// A function `signature` whose body is `prologue`, one line per coordinate, one per
/// chamber, then `epilogue`: the straight-line form of a generic block's two loops.
fn straight(
    net: &NetworkCode,
    signature: &str,
    prologue: &str,
    coordinate: &dyn Fn(u32) -> String,
    chamber: &dyn Fn(u32) -> String,
    epilogue: &str,
) -> String {
    let mut s = format!("fn {signature} {{\n{prologue}");
    for j in 0..net.coordinates {
        s.push_str(&coordinate(j));
    }
    for i in 0..net.chambers {
        s.push_str(&chamber(i));
    }
    s.push_str(epilogue);
    s.push_str("}\n");
    s
}

fn blocks(net: &NetworkCode) -> Vec<(&'static str, String)> {
    let nc = net.coordinates;
    // Load and store: each coordinate's and chamber's slot of the lane's buffers.
    let transfer = |what: &str| {
        straight(
            net,
            &format!("{what}_state()"),
            "    let lanes = params.lanes;\n",
            &|j| format!("    {what}_coordinate({j}u, {j}u * lanes + lane_id);\n"),
            &|i| format!("    {what}_chamber({i}u, {}u * lanes + lane_id);\n", nc + i),
            "",
        )
    };
    let mut end_revolution = String::from("fn end_contact_revolutions() {\n");
    for c in 0..net.contacts {
        end_revolution.push_str(&format!("    end_contact_revolution({c}u);\n"));
    }
    end_revolution.push_str("}\n");
    vec![
        (
            "valve_coordinate",
            format!(
                "fn valve_coordinate() -> u32 {{\n    return {}u;\n}}\n",
                net.valve
            ),
        ),
        ("rhs", rhs(net)),
        ("measure_stage", measure_stage(net)),
        ("end_contact_revolutions", end_revolution),
        ("load_state", transfer("load")),
        ("store_state", transfer("store")),
        (
            "stage_start",
            straight(
                net,
                "stage_start()",
                "",
                &|j| format!("    ut[{j}] = u[{j}];\n    vt[{j}] = v[{j}];\n"),
                &|i| format!("    prt[{i}] = pr[{i}];\n"),
                "",
            ),
        ),
        (
            "stage_sum",
            straight(
                net,
                "stage_sum(w: f32)",
                "",
                &|j| format!("    sum_coordinate({j}u, w);\n"),
                &|i| format!("    sum_chamber({i}u, w);\n"),
                "",
            ),
        ),
        (
            "stage",
            straight(
                net,
                "stage(hf: f32)",
                "    let h = hf;\n",
                &|j| format!("    stage_coordinate({j}u, h);\n"),
                &|i| format!("    prt[{i}] = pr[{i}] + h * prate[{i}];\n"),
                "",
            ),
        ),
        (
            "step_end",
            straight(
                net,
                "step_end(h6: f32) -> bool",
                "    var ok = true;\n",
                &|j| format!("    ok = update_coordinate({j}u, h6) && ok;\n"),
                &|i| format!("    ok = update_chamber({i}u, h6) && ok;\n"),
                "    return ok;\n",
            ),
        ),
    ]
}

/// The projection factor of a term, as the generic `projection()` gives it.
fn projected(coefficient: &str, projection: u32) -> String {
    match projection {
        1 => format!("{coefficient} * cam.cos_p"),
        2 => format!("{coefficient} * cam.sin_p"),
        // × 1.0 is exact: the coefficient itself.
        _ => coefficient.to_string(),
    }
}

fn rhs(net: &NetworkCode) -> String {
    let mut s = String::from("fn rhs(cam: Cam) {\n");
    for j in 0..net.coordinates {
        let _ = writeln!(s, "    a[{j}] = 0.0;");
    }
    s.push_str("    pattern = 0u;\n");
    for (e, el) in net.elements.iter().enumerate() {
        let _ = writeln!(s, "    {{");
        let _ = writeln!(
            s,
            "        let p = element_params[{e}u * params.lanes + lane_id];"
        );
        s.push_str("        let ex = p.e_one + p.e_cos * cam.cos_p + p.e_sin * cam.sin_p;\n");
        s.push_str("        var d = ex * cam.lift - p.gap;\n");
        s.push_str("        var dd = ex * cam.rate;\n");
        for (t, &(_, proj)) in el.terms.iter().enumerate() {
            let _ = writeln!(
                s,
                "        let pc{t} = {};",
                projected(&format!("p.c{t}"), proj)
            );
        }
        for (t, &(c, _)) in el.terms.iter().enumerate() {
            let _ = writeln!(s, "        d += pc{t} * ut[{c}];");
            let _ = writeln!(s, "        dd += pc{t} * vt[{c}];");
        }
        let force = match el.law {
            layout::LAW_SPRING => "force_spring(p, d, dd)".to_string(),
            layout::LAW_GAS => "force_gas(p, cam)".to_string(),
            layout::LAW_HYDRAULIC => format!("force_hydraulic(p, d, dd, {}u)", el.chamber),
            layout::LAW_FRICTION => format!(
                "force_friction(p, {}u, {:#x}u, {}u, dd, {}u, cam)",
                el.source,
                el.axial,
                el.flags,
                el.terms.first().map_or(0, |t| t.0)
            ),
            _ => format!(
                "force_contact(p, d, dd, {}u, bitcast<f32>({:#010x}u))",
                el.power,
                el.exponent.to_bits()
            ),
        };
        let _ = writeln!(s, "        let f = {force};");
        if friction_measured(net, el) {
            let _ = writeln!(s, "        ep[{e}] = friction_power;");
        }
        if !matches!(
            el.law,
            layout::LAW_SPRING | layout::LAW_GAS | layout::LAW_HYDRAULIC | layout::LAW_FRICTION
        ) {
            let _ = writeln!(
                s,
                "        pattern |= select(0u, {:#x}u, f > 0.0);\n        unstable_contact = unstable_contact || (p.k6 > 0.5 && f > 0.0);",
                1u32 << (e % 32)
            );
        }
        for (t, &(c, _)) in el.terms.iter().enumerate() {
            let _ = writeln!(s, "        a[{c}] -= pc{t} * f;");
        }
        if el.store_force || force_measured(net, el) {
            let _ = writeln!(s, "        ef[{e}] = f;");
        }
        if element_measured(el) {
            let _ = writeln!(s, "        ed[{e}] = d;");
        }
        let _ = writeln!(s, "    }}");
    }
    for j in 0..net.coordinates {
        let _ = writeln!(
            s,
            "    a[{j}] = a[{j}] * inv_mass[{j}] - kappa[{j}] * cam.accel;"
        );
    }
    s.push_str("}\n");
    s
}

/// Whether `measure_stage` reads the friction power of `el` (a friction law, counted by
/// the rotation metrics).
fn friction_measured(net: &NetworkCode, el: &ElementCode) -> bool {
    net.rotation && el.law == layout::LAW_FRICTION
}

/// Whether `element_metrics` runs for `el` (a monitored contact, or any metric flag):
/// it reads the element's force and deflection.
fn element_measured(el: &ElementCode) -> bool {
    el.contact_slot != layout::NONE || el.flags != 0
}

/// Whether `measure_stage` reads the force of `el`.
fn force_measured(net: &NetworkCode, el: &ElementCode) -> bool {
    element_measured(el)
        || el.law == layout::LAW_HYDRAULIC
        || el.flags & layout::FLAG_CAM_LEVER != 0
        || friction_measured(net, el)
}

/// The measured stage's metrics, element by element as the generic `measure_stage` takes
/// them, from the forces, deflections and friction powers `rhs` left in `ef`, `ed`, `ep`.
fn measure_stage(net: &NetworkCode) -> String {
    let mut s = String::from("fn measure_stage(cam: Cam, on_event: bool) {\n");
    if net.rotation {
        s.push_str("    rotation_stage_start();\n");
    }
    for (e, el) in net.elements.iter().enumerate() {
        let params = format!("element_params[{e}u * params.lanes + lane_id]");
        if friction_measured(net, el) {
            let _ = writeln!(
                s,
                "    friction_metrics({params}.k4, {}u, ef[{e}], ep[{e}], cam);",
                el.flags
            );
        }
        if element_measured(el) {
            let _ = writeln!(
                s,
                "    element_metrics({:#x}u, {}u, ef[{e}], ed[{e}], on_event, cam);",
                el.contact_slot, el.flags
            );
        }
        if el.law == layout::LAW_HYDRAULIC {
            let _ = writeln!(s, "    chamber_metrics({}u, ef[{e}]);", el.chamber);
        }
        if el.flags & layout::FLAG_CAM_LEVER != 0 {
            let _ = writeln!(
                s,
                "    drive_lever_metrics({params}, {}u, ef[{e}], cam);",
                el.flags
            );
        }
    }
    if net.rotation {
        s.push_str("    rotation_sample(cam);\n");
    }
    s.push_str("}\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spring_on(coordinate: u32) -> ElementCode {
        ElementCode {
            law: layout::LAW_SPRING,
            power: 0,
            exponent: 1.0,
            chamber: layout::NONE,
            contact_slot: layout::NONE,
            flags: layout::FLAG_SPRING,
            terms: vec![(coordinate, 0)],
            source: 0,
            axial: layout::NONE,
            store_force: false,
        }
    }

    #[test]
    fn every_block_is_replaced_and_no_generic_loop_is_left() {
        let net = NetworkCode {
            coordinates: 2,
            chambers: 1,
            contacts: 1,
            valve: 1,
            elements: vec![spring_on(1)],
            rotation: false,
        };
        let src = shader_for(&net);
        assert!(!src.contains("// specialize:begin"), "a block was left");
        assert_eq!(src.matches("// specialized: ").count(), blocks(&net).len());
        // Only the step loop, the order loop and the substep loop remain.
        assert_eq!(src.matches("for (").count(), 3, "{src}");
        assert!(src.contains("ok = update_chamber(0u, h6) && ok;"));
        assert!(src.contains("load_chamber(0u, 2u * lanes + lane_id);"));
        assert!(src.contains("return 1u;"));
    }
}
