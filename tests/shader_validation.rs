//! Every WGSL shader parses and validates with naga (no GPU needed), and the host structs
//! of `src/integrate/gpu/layout.rs` match the shader's structs member by member.

use std::collections::HashMap;

use valvetol::integrate::gpu::{self, layout};

fn parse(path: &std::path::Path) -> naga::Module {
    let src = std::fs::read_to_string(path).unwrap();
    naga::front::wgsl::parse_str(&src)
        .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&src)))
}

#[test]
fn every_shader_parses_and_validates() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("wgsl") {
            continue;
        }
        let module = parse(&path);
        // The capabilities a plain WebGPU device has: no f64, no extensions.
        let mut v = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        );
        if let Err(e) = v.validate(&module) {
            let src = std::fs::read_to_string(&path).unwrap();
            panic!("{}: {}", path.display(), e.emit_to_string(&src));
        }
        n += 1;
    }
    assert!(n >= 1, "no shaders found in {}", dir.display());
}

/// The shader specialised to each shipped study's network (what `--backend gpu` compiles
/// by default) parses and validates too, with the generic blocks all replaced and no
/// loop left but the step, camshaft-order and substep loops (what the specialised
/// dispatch sizing counts on).
#[test]
fn specialised_shaders_of_every_study_validate() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut n = 0;
    let mut paths: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("toml"))
        .collect();
    paths.sort();
    for path in paths {
        let study = valvetol::study::Study::load(&path).unwrap();
        if study.components.contains_key("rotation") {
            // Friction and rotation (seed 001) run on the CPU backend only; the GPU
            // backend refuses such a network (tests/rotation.rs).
            continue;
        }
        let model = valvetol::model::Model::new(&study).unwrap();
        let src = gpu::specialized_shader(
            &model.nominal,
            &valvetol::metrics::MetricLayout::for_study(&study, &model).unwrap(),
        )
        .unwrap();
        assert!(!src.contains("// specialize:begin"), "{}", path.display());
        assert_eq!(src.matches("for (").count(), 3, "{}", path.display());
        let module = naga::front::wgsl::parse_str(&src)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&src)));
        let mut v = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        );
        if let Err(e) = v.validate(&module) {
            panic!("{}: {}", path.display(), e.emit_to_string(&src));
        }
        n += 1;
    }
    assert!(n >= 11, "{n} studies");
}

#[test]
fn embedded_shader_is_the_file() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders/integrate.wgsl");
    assert_eq!(std::fs::read_to_string(path).unwrap(), gpu::SHADER);
}

/// Sizes and offsets of the WGSL structs, as naga lays them out.
fn wgsl_layouts(module: &naga::Module) -> HashMap<String, (u32, Vec<(String, u32)>)> {
    let mut out = HashMap::new();
    for (_, ty) in module.types.iter() {
        if let naga::TypeInner::Struct { members, span } = &ty.inner {
            let Some(name) = &ty.name else { continue };
            out.insert(
                name.clone(),
                (
                    *span,
                    members
                        .iter()
                        .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                        .collect(),
                ),
            );
        }
    }
    out
}

#[test]
fn host_structs_mirror_the_shader() {
    let module = naga::front::wgsl::parse_str(gpu::SHADER).unwrap();
    let wgsl = wgsl_layouts(&module);
    for (name, size, members) in layout::struct_layouts() {
        let (span, wmembers) = wgsl
            .get(name)
            .unwrap_or_else(|| panic!("struct {name} is not in integrate.wgsl"));
        assert_eq!(
            *span as usize, size,
            "size of {name}: WGSL {span}, Rust {size}"
        );
        let rust: Vec<(String, u32)> = members
            .iter()
            .map(|(m, o)| (m.to_string(), *o as u32))
            .collect();
        assert_eq!(
            &rust, wmembers,
            "members of {name} (name, offset): Rust vs WGSL"
        );
    }
}

#[test]
fn shader_constants_match_the_host() {
    let src = gpu::SHADER;
    let expect = [
        format!(
            "const MAX_COORDINATES: u32 = {}u;",
            layout::SHADER_MAX_COORDINATES
        ),
        format!(
            "const MAX_CHAMBERS: u32 = {}u;",
            layout::SHADER_MAX_CHAMBERS
        ),
        format!("const NONE: u32 = 0x{:x}u;", layout::NONE),
        format!("const LAW_GAS: u32 = {}u;", layout::LAW_GAS),
        format!("const LAW_HYDRAULIC: u32 = {}u;", layout::LAW_HYDRAULIC),
        format!("const LAW_SPRING: u32 = {}u;", layout::LAW_SPRING),
        format!("const LAW_FRICTION: u32 = {}u;", layout::LAW_FRICTION),
        format!(
            "const MAX_ELEMENTS: u32 = {}u;",
            layout::SHADER_MAX_ELEMENTS
        ),
        format!("const POWER_ONE: u32 = {}u;", layout::POWER_ONE),
        format!(
            "const POWER_THREE_HALVES: u32 = {}u;",
            layout::POWER_THREE_HALVES
        ),
        format!("const POWER_TWO: u32 = {}u;", layout::POWER_TWO),
        format!("const FLAG_HERTZ: u32 = {}u;", layout::FLAG_HERTZ),
        format!("const FLAG_SEAT: u32 = {}u;", layout::FLAG_SEAT),
        format!("const FLAG_SPRING: u32 = {}u;", layout::FLAG_SPRING),
        format!(
            "const FLAG_CAM_FRICTION: u32 = {}u;",
            layout::FLAG_CAM_FRICTION
        ),
        format!("const FLAG_CAM_LEVER: u32 = {}u;", layout::FLAG_CAM_LEVER),
        format!("const FLAG_LIFT_COS: u32 = {}u;", layout::FLAG_LIFT_COS),
        format!("@workgroup_size({})", layout::WORKGROUP_SIZE),
        format!(
            "const BOUNCE_LIFT: f32 = {}e-6;",
            valvetol::integrate::cpu::BOUNCE_LIFT * 1e6
        ),
        format!(
            "const SEATING_WINDOW_DEG: f32 = {:.1};",
            valvetol::integrate::cpu::SEATING_WINDOW_DEG
        ),
        format!(
            "const SUBSTEPS: u32 = {}u;",
            valvetol::integrate::plan::SUBSTEPS
        ),
    ];
    for e in &expect {
        assert!(src.contains(e.as_str()), "integrate.wgsl lacks `{e}`");
    }
}

#[test]
fn dispatches_stay_under_the_lavapipe_loop_cap() {
    // Largest networks the model allows, with the most orders a study may ask for.
    // With and without hydraulic chambers (up to the shader's four).
    for (nc, ne, k, ch) in [
        (2, 5, 12, 0),
        (8, 9, 12, 0),
        (4, 6, 12, 1),
        (16, 40, 200, 0),
        (16, 40, 200, layout::SHADER_MAX_CHAMBERS),
    ] {
        let c = gpu::chunk_steps_for(nc, ne, k, ch);
        let total = c * gpu::loop_iterations_per_step(nc, ne, k, ch)
            + 2 * (nc as u32 + 1)
            + 2 * (ch as u32 + 1)
            + ne as u32
            + 1;
        assert!(
            c >= 1 && total < 65_535,
            "{nc} coords, {ne} elements, {ch} chambers: {c} steps, {total} trips"
        );
    }
    // The specialised shader loops only over steps and camshaft orders.
    for k in [0, 12, 200] {
        let c = gpu::specialize::chunk_steps_for(k);
        let total = c * gpu::specialize::loop_iterations_per_step(k);
        assert!(c >= 1 && total < 65_535, "{k} orders: {c} steps, {total}");
    }
}

/// The measured stage reads its elements' forces and deflections back from per-invocation
/// arrays of `SHADER_MAX_ELEMENTS`: a network that measures an element past them is
/// refused in words, while unmeasured elements past them are integrated (they keep no
/// force, and nothing reads one).
#[test]
fn elements_measured_past_the_shader_arrays_are_refused() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/seed000_healthy.toml");
    let study = valvetol::study::Study::load(&path).unwrap();
    let model = valvetol::model::Model::new(&study).unwrap();
    let base = &model.nominal;
    let spring = base
        .find_role(valvetol::model::network::Role::ValveSpring)
        .unwrap();
    let mut filler = base.elements[spring].clone();
    filler.role = valvetol::model::network::Role::Structure;
    filler.name = "filler".into();
    let with = |front: bool| {
        let mut net = base.clone();
        for _ in 0..layout::SHADER_MAX_ELEMENTS {
            if front {
                net.elements.insert(0, filler.clone());
            } else {
                net.elements.push(filler.clone());
            }
        }
        let metrics = valvetol::metrics::MetricLayout::new(&net, study.orders);
        gpu::specialized_shader(&net, &metrics)
    };
    // Filler first: every measured element lies past the arrays.
    let err = with(true).unwrap_err().to_string();
    assert!(err.contains("is measured"), "{err}");
    // Filler last: the measured elements keep their places; the shader validates.
    let src = with(false).unwrap();
    let module =
        naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(&src)));
    let mut v = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::empty(),
    );
    if let Err(e) = v.validate(&module) {
        panic!("{}", e.emit_to_string(&src));
    }
}
