//! The GPU backend: the CPU reference's integration in a WGSL compute shader, on any wgpu
//! adapter.
//!
//! Contract: [`GpuContext`] picks an adapter, opens its device and builds the pipeline
//! once. [`run_speed_gpu`] integrates prepared variants at one speed and returns one
//! [`VariantResult`] per variant in index order, with the metrics of
//! [`crate::integrate::cpu`] (same element laws, same metric definitions, same status
//! semantics), in f32 on the device. The spring safety factor is left NaN for the caller,
//! as on the CPU path.
//!
//! How (see `shaders/integrate.wgsl`):
//! - one invocation integrates one variant; the element table is data, so a new topology
//!   needs no shader change;
//! - by default each network is integrated by the shader specialised to its structure
//!   ([`specialize`]: the element table's indices become constants, and no loop is left
//!   but the step and order loops), compiled on first use and kept per context; the
//!   generic, table-driven shader is `GpuOptions::specialize = false`. Both are checked
//!   against the CPU;
//! - f32 done right: the state is the deviation from the kinematic motion (u = q − κh, as
//!   on the CPU), updated with compensated (Kahan) sums, and the excitation table is
//!   uploaded as f32 (lift precision 4e-10 m at 6 mm, far below contact deflections of
//!   micrometres): `tests/gpu_agreement.rs` shows the agreement with the f64 reference;
//! - a hydraulic lash adjuster's chamber pressure is a first-order state of its own,
//!   integrated in the same RK4 stages and compensated the same way; its state slots
//!   follow the coordinates' in the `coord_state` buffer, so no binding is added;
//! - seed 001's friction elements are a law of the element table like any other (the
//!   normal force read back from an earlier element's force), and the rotation and
//!   camshaft-drive metrics accumulate in a per-lane block of their own
//!   ([`layout::RotationAcc`], binding 10), in a section of the shader apart from the
//!   other metrics; neither adds a loop, so the loop budget per step is unchanged;
//! - stepping is apart from measuring, as on the CPU: the shader's `rhs` only steps and
//!   leaves each element's force, deflection and friction power behind, and
//!   `measure_stage` turns those of the measured stage into the metrics (in the generic
//!   shader a loop over the elements, counted in [`loop_iterations_per_step`]);
//! - batches are sized to the adapter's storage-binding and workgroup limits; each batch
//!   is integrated by many short dispatches, the state kept in storage buffers between
//!   them, because lavapipe silently ends an invocation's loops after 65 535 iterations in
//!   total (WGPU.md) and desktop drivers reset a GPU that does not answer for ~2 s. Each
//!   dispatch is sized from the loop iterations one step costs, and the per-lane step
//!   counter is checked after the batch: a truncated integration is an error, never a
//!   plausible-looking result;
//! - results are read back and reduced on the host batch by batch; `progress` is called
//!   per batch.
//!
//! Which backend is faster here: on the 2-core development machine (x86-64, AVX-512, no
//! GPU) the software adapter lavapipe (`llvmpipe (LLVM 15.0.6, 256 bits)`, Vulkan, Mesa
//! 22.3.6) runs about 5× slower than the f64 CPU backend with the specialised shader
//! (30× with the generic one), measured back to back with `VALVETOL_BENCH_ONCE=1 cargo
//! bench --bench throughput` at 1 024 variants (README, "Throughput"). So `--backend auto` uses a hardware GPU when
//! there is one and the CPU backend otherwise; `--backend gpu` still runs on lavapipe
//! (that is how CI tests the shader).

pub mod faults;
#[cfg(test)]
mod law_probe;
pub mod layout;
pub mod specialize;

use std::sync::mpsc;

use crate::integrate::plan::Excitation;
use crate::integrate::{PreparedVariant, VariantResult};
use crate::metrics::{
    ContactRecord, HydraulicRecord, MetricLayout, OrderRecord, Reduced, RotationRecord, SeatRecord,
    Status, ValveRecord,
};
use crate::model::law::HertzPower;
use crate::model::network::{ElementLaw, Network, Projection, Role, MAX_TERMS};
use layout::{
    ContactAcc, CoordParams, CoordState, ElementParams, ElementShape, LaneAcc, LaneParams,
    OrderAcc, Params, RotationAcc,
};

/// The integrator shader, WGSL.
pub const SHADER: &str = include_str!("../../../shaders/integrate.wgsl");

/// Loop iterations one invocation may spend per dispatch. Lavapipe ends every loop of an
/// invocation once 65 535 iterations have run in total; this leaves room for the per-chunk
/// prologue and epilogue and the once-per-revolution bookkeeping.
pub const LOOP_BUDGET: u32 = 60_000;
/// Most steps per dispatch on any adapter (bounded time per dispatch).
pub const MAX_CHUNK_STEPS: u32 = 2_000;
/// Dispatches encoded per queue submission.
const DISPATCHES_PER_SUBMIT: usize = 8;
/// Storage buffers the shader binds.
const STORAGE_BUFFERS: u32 = 10;
// The element table has four term slots per element (coord0..3, proj0..3, c0..3).
const _: () = assert!(MAX_TERMS == 4);

/// Why the GPU backend cannot run.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter could be opened.
    #[error("no usable GPU adapter: {0}")]
    NoAdapter(String),
    /// The shader or pipeline was rejected.
    #[error("the integrator shader was rejected on {adapter}: {message}")]
    Pipeline {
        /// Adapter in words.
        adapter: String,
        /// wgpu's message.
        message: String,
    },
    /// The network does not fit the shader.
    #[error("network does not fit the GPU integrator: {0}")]
    Unsupported(String),
    /// A lane did not reach the last step.
    #[error("GPU integration came back truncated: {0}")]
    Truncated(String),
    /// Reading results back failed.
    #[error("GPU readback failed: {0}")]
    Readback(String),
    /// The device was lost (driver reset, removed, destroyed): nothing more runs on it.
    #[error("the GPU device was lost: {0}")]
    DeviceLost(String),
    /// The device ran out of memory for a batch.
    #[error("the GPU ran out of memory: {0}")]
    OutOfMemory(String),
    /// A batch's commands were rejected or failed on the device.
    #[error("a GPU dispatch failed: {0}")]
    Dispatch(String),
}

/// Tuning of the GPU path (defaults are what the backend uses).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpuOptions {
    /// Force this many steps per dispatch (tests); `None`: from [`LOOP_BUDGET`] and
    /// [`MAX_CHUNK_STEPS`].
    pub chunk_steps: Option<u32>,
    /// Most variants per batch (also bounded by the adapter's limits).
    pub max_batch_lanes: usize,
    /// Compensated (Kahan) update of the state.
    pub compensated: bool,
    /// A failure to inject (tests; `VALVETOL_GPU_FAULT` for a whole command).
    pub fault: Option<faults::Fault>,
    /// Integrate with the shader specialised to the network ([`specialize`]); `false`:
    /// the generic shader, driven by the element table alone.
    pub specialize: bool,
}

/// An adapter as `valvetol devices` lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct AdapterSummary {
    /// Name the driver reports.
    pub name: String,
    /// Vulkan, Metal, Dx12, Gl.
    pub backend: String,
    /// DiscreteGpu, IntegratedGpu, VirtualGpu, Cpu, Other.
    pub device_type: String,
    /// Driver and its version.
    pub driver: String,
    /// True for a hardware GPU (not a software rasteriser).
    pub hardware: bool,
}

impl std::fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}, {}{}{})",
            self.name,
            self.backend,
            self.device_type,
            if self.driver.is_empty() { "" } else { ", " },
            self.driver
        )
    }
}

fn summary(info: &wgpu::AdapterInfo) -> AdapterSummary {
    let driver = format!("{} {}", info.driver, info.driver_info)
        .trim()
        .to_string();
    AdapterSummary {
        name: info.name.clone(),
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver,
        hardware: is_hardware(info.device_type),
    }
}

fn is_hardware(t: wgpu::DeviceType) -> bool {
    matches!(
        t,
        wgpu::DeviceType::DiscreteGpu
            | wgpu::DeviceType::IntegratedGpu
            | wgpu::DeviceType::VirtualGpu
    )
}

fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle().with_env())
}

/// Rank for choosing: hardware first, then Vulkan over the others.
fn rank(info: &wgpu::AdapterInfo) -> (u32, u32) {
    let t = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    };
    let b = match info.backend {
        wgpu::Backend::Vulkan => 0,
        wgpu::Backend::Metal => 1,
        wgpu::Backend::Dx12 => 2,
        _ => 3,
    };
    (t, b)
}

/// Every adapter wgpu sees (all backends), best first.
pub fn list_adapters() -> Vec<AdapterSummary> {
    let mut a: Vec<wgpu::AdapterInfo> =
        pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()))
            .iter()
            .map(|a| a.get_info())
            .collect();
    a.sort_by_key(rank);
    a.iter().map(summary).collect()
}

/// A compute pipeline and its bind group layout.
struct Pipeline {
    pipeline: wgpu::ComputePipeline,
    bind_layout: wgpu::BindGroupLayout,
}

/// An opened adapter with the integrator pipeline built.
pub struct GpuContext {
    info: wgpu::AdapterInfo,
    device: wgpu::Device,
    queue: wgpu::Queue,
    /// The generic shader's pipeline, built when the adapter is opened.
    generic: std::sync::Arc<Pipeline>,
    /// Specialised pipelines, built on first use, by generated source (`None`: the
    /// driver rejected that source, the generic pipeline stands in).
    specialized:
        std::sync::Mutex<std::collections::HashMap<String, Option<std::sync::Arc<Pipeline>>>>,
    limits: wgpu::Limits,
    health: faults::Health,
    /// Tuning; public so tests can force a chunk size.
    pub options: GpuOptions,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.describe())
            .field("options", &self.options)
            .finish()
    }
}

impl GpuContext {
    /// Opens the best adapter of any kind (hardware first, then software such as
    /// lavapipe). `VALVETOL_ADAPTER=<text>` keeps only adapters whose name contains the
    /// text (case-insensitive); `WGPU_BACKEND` limits the backends wgpu tries.
    ///
    /// # Errors
    /// [`GpuError::NoAdapter`] listing every adapter found and why none could be used.
    pub fn new() -> Result<GpuContext, GpuError> {
        Self::open(false)?.ok_or_else(no_adapter)
    }

    /// Opens the best hardware GPU, or `Ok(None)` when there is none (the `auto` choice).
    ///
    /// # Errors
    /// [`GpuError`] when a hardware adapter exists but could not be opened.
    pub fn hardware() -> Result<Option<GpuContext>, GpuError> {
        Self::open(true)
    }

    fn open(hardware_only: bool) -> Result<Option<GpuContext>, GpuError> {
        let inst = instance();
        let mut adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
        adapters.sort_by_key(|a| rank(&a.get_info()));
        let filter = std::env::var("VALVETOL_ADAPTER")
            .ok()
            .map(|s| s.to_lowercase());
        let found: Vec<String> = adapters
            .iter()
            .map(|a| summary(&a.get_info()).to_string())
            .collect();
        let mut tried = Vec::new();
        for adapter in adapters {
            let info = adapter.get_info();
            if hardware_only && !is_hardware(info.device_type) {
                continue;
            }
            if let Some(f) = &filter {
                if !info.name.to_lowercase().contains(f) {
                    continue;
                }
            }
            match Self::from_adapter(adapter) {
                Ok(ctx) => return Ok(Some(ctx)),
                Err(e) => tried.push(format!("{}: {e}", summary(&info))),
            }
        }
        if hardware_only && tried.is_empty() {
            return Ok(None);
        }
        let seen = if found.is_empty() {
            "wgpu found no adapter at all (no Vulkan/Metal/DX12/GL driver; for a software \
             device install Mesa's lavapipe, Debian package mesa-vulkan-drivers)"
                .to_string()
        } else {
            format!("found {}", found.join("; "))
        };
        let why = if tried.is_empty() {
            match &filter {
                Some(f) => format!(" — none matches VALVETOL_ADAPTER={f}"),
                None => String::new(),
            }
        } else {
            format!(" — could not open: {}", tried.join("; "))
        };
        Err(GpuError::NoAdapter(format!("{seen}{why}")))
    }

    /// Opens `adapter` and builds the pipeline.
    ///
    /// # Errors
    /// [`GpuError`] when the device cannot be opened, lacks a limit the shader needs, or
    /// rejects the shader.
    pub fn from_adapter(adapter: wgpu::Adapter) -> Result<GpuContext, GpuError> {
        let info = adapter.get_info();
        let name = summary(&info).to_string();
        let limits = adapter.limits();
        if limits.max_storage_buffers_per_shader_stage < STORAGE_BUFFERS {
            return Err(GpuError::NoAdapter(format!(
                "{name} allows {} storage buffers per shader stage; the integrator binds {STORAGE_BUFFERS}",
                limits.max_storage_buffers_per_shader_stage
            )));
        }
        if limits.max_compute_invocations_per_workgroup < layout::WORKGROUP_SIZE
            || limits.max_compute_workgroup_size_x < layout::WORKGROUP_SIZE
        {
            return Err(GpuError::NoAdapter(format!(
                "{name} cannot run workgroups of {} invocations",
                layout::WORKGROUP_SIZE
            )));
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("valvetol"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::NoAdapter(format!("{name}: device request failed: {e}")))?;
        let generic =
            std::sync::Arc::new(build_pipeline(&device, SHADER, "integrate.wgsl", &name)?);
        let software = !is_hardware(info.device_type);
        let fault = match std::env::var("VALVETOL_GPU_FAULT") {
            Ok(text) => Some(faults::Fault::parse(&text).map_err(GpuError::NoAdapter)?),
            Err(_) => None,
        };
        let health = faults::Health::watch(&device);
        Ok(GpuContext {
            info,
            device,
            queue,
            generic,
            specialized: Default::default(),
            limits,
            health,
            options: GpuOptions {
                chunk_steps: None,
                // Software adapters: smaller batches so the progress bar moves; they gain
                // nothing from more lanes than the CPU has SIMD lanes × threads.
                max_batch_lanes: if software { 4096 } else { 1 << 18 },
                compensated: true,
                fault,
                specialize: true,
            },
        })
    }

    /// The pipeline that integrates networks of structure `st`, and whether it is the
    /// specialised one (built on first use). Where the driver rejects the specialised
    /// shader, the generic one integrates the network instead, with a note for the run's
    /// warnings: same numbers within the agreement tolerances, only slower.
    fn pipeline_for(&self, st: &Structure) -> Result<(std::sync::Arc<Pipeline>, bool), GpuError> {
        if !self.options.specialize {
            return Ok((self.generic.clone(), false));
        }
        let source = specialize::shader_for(&st.code);
        let mut cache = self
            .specialized
            .lock()
            .map_err(|_| GpuError::Dispatch("pipeline cache poisoned".into()))?;
        let entry = match cache.get(&source) {
            Some(e) => e.clone(),
            None => {
                let built = if self.options.fault == Some(faults::Fault::RejectSpecialised) {
                    Err(GpuError::Pipeline {
                        adapter: self.describe(),
                        message: "injected fault: specialised shader rejected".into(),
                    })
                } else {
                    build_pipeline(
                        &self.device,
                        &source,
                        "integrate.wgsl (specialised)",
                        &self.describe(),
                    )
                };
                let e = match built {
                    Ok(p) => Some(std::sync::Arc::new(p)),
                    Err(e) => {
                        self.health.note(format!(
                            "the shader specialised to this network was rejected ({e}); \
                             it was integrated with the generic shader instead"
                        ));
                        None
                    }
                };
                cache.insert(source, e.clone());
                e
            }
        };
        Ok(match entry {
            Some(p) => (p, true),
            None => (self.generic.clone(), false),
        })
    }

    /// The adapter in words, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu, …)`.
    pub fn describe(&self) -> String {
        summary(&self.info).to_string()
    }

    /// The adapter's own description.
    pub fn info(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    /// What went wrong and was recovered from since the last call (batches retried
    /// smaller), for the run's warnings.
    pub fn take_notes(&self) -> Vec<String> {
        self.health.take_notes()
    }

    /// Why the device was lost, if it was.
    pub fn lost(&self) -> Option<String> {
        self.health.lost()
    }

    /// True for a hardware GPU.
    pub fn is_hardware(&self) -> bool {
        is_hardware(self.info.device_type)
    }

    /// Steps per dispatch for a network of `nc` coordinates, `ne` elements and
    /// `chambers` hydraulic chambers with `orders` DFT orders, on the specialised or the
    /// generic shader: bounded by the loop iterations one step costs in the shader
    /// (count every loop trip of `main` per step) and by [`MAX_CHUNK_STEPS`].
    pub fn chunk_steps(
        &self,
        nc: usize,
        ne: usize,
        orders: usize,
        chambers: usize,
        specialised: bool,
    ) -> u32 {
        if let Some(c) = self.options.chunk_steps {
            return c.max(1);
        }
        if specialised {
            specialize::chunk_steps_for(orders)
        } else {
            chunk_steps_for(nc, ne, orders, chambers)
        }
    }

    /// Variants per batch for the given bytes per variant of each buffer.
    fn batch_lanes(&self, per_lane: &[u64]) -> usize {
        let binding = self
            .limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size);
        let by_memory = per_lane
            .iter()
            .map(|&b| (binding / b.max(1)) as usize)
            .min()
            .unwrap_or(usize::MAX);
        let by_grid = self.limits.max_compute_workgroups_per_dimension as usize
            * layout::WORKGROUP_SIZE as usize;
        self.options
            .max_batch_lanes
            .min(self.health.lane_cap())
            .min(by_memory)
            .min(by_grid)
            .max(1)
    }
}

/// The integrator's bindings (`@group(0)` of shaders/integrate.wgsl), written out rather
/// than derived from a shader: a specialised shader reads no `shapes` (binding 1), and a
/// derived layout would leave that binding out and differ from the host's bind group.
fn bind_group_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let entry = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    };
    let read = wgpu::BufferBindingType::Storage { read_only: true };
    let write = wgpu::BufferBindingType::Storage { read_only: false };
    let mut entries = vec![entry(0, wgpu::BufferBindingType::Uniform)];
    entries.extend((1..=5).map(|b| entry(b, read)));
    entries.extend((6..=10).map(|b| entry(b, write)));
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("integrate"),
        entries: &entries,
    })
}

/// Compiles `source` into the integrator pipeline on [`bind_group_layout`].
fn build_pipeline(
    device: &wgpu::Device,
    source: &str,
    label: &str,
    adapter: &str,
) -> Result<Pipeline, GpuError> {
    let bind_layout = bind_group_layout(device);
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("integrate"),
        bind_group_layouts: &[Some(&bind_layout)],
        immediate_size: 0,
    });
    // A rejected shader is a validation error; a driver that fails to compile it may
    // report an internal one.
    let internal = device.push_error_scope(wgpu::ErrorFilter::Internal);
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("integrate"),
        layout: Some(&layout),
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    let validation = pollster::block_on(scope.pop());
    let internal = pollster::block_on(internal.pop());
    if let Some(e) = validation.or(internal) {
        return Err(GpuError::Pipeline {
            adapter: adapter.to_string(),
            message: e.to_string(),
        });
    }
    Ok(Pipeline {
        pipeline,
        bind_layout,
    })
}

/// `open(false)` reports every failure itself; this only satisfies the types.
fn no_adapter() -> GpuError {
    GpuError::NoAdapter("no adapter".into())
}

/// Loop-header executions of one step in `main` (shaders/integrate.wgsl), which is what
/// lavapipe's 65 535 cap counts (measured: trips + 1 for every loop entered), for the
/// worst case of a step in which a contact switches: the trial RK4 step and
/// [`SUBSTEPS`](crate::integrate::plan::SUBSTEPS) substeps (and the substep loop itself).
/// One RK4 step has four `rhs` calls of (2·nc + ne) trips in 3 loops each, 8·nc trips in
/// the 8 stage copy/sum loops and 8 loops of `chambers` trips that copy, sum and update
/// the chamber pressures — 28 loops entered; then the measured stage's loop over the
/// elements it keeps (`measure_stage`, min(ne, [`layout::SHADER_MAX_ELEMENTS`]) trips),
/// the orders loop and the step loop itself. The chamber loops count even for a train without chambers: with the loops
/// behind `if chambers > 0` and left out of this count, lavapipe truncated the
/// dispatches of chamberless trains (so it charges a skipped loop's header all the
/// same), and the shader has no such guards.
pub fn loop_iterations_per_step(nc: usize, ne: usize, orders: usize, chambers: usize) -> u32 {
    let substeps = crate::integrate::plan::SUBSTEPS;
    let rk4 = 4 * (2 * nc + ne) + 8 * nc + 8 * chambers + (4 * 3 + 8 + 8);
    let switched_step = rk4 * (1 + substeps) + substeps + 1;
    let measured = ne.min(layout::SHADER_MAX_ELEMENTS) + 1;
    (switched_step + measured + orders + 1 + 1) as u32
}

/// Steps per dispatch that keep one invocation under [`LOOP_BUDGET`] loop-header
/// executions.
pub fn chunk_steps_for(nc: usize, ne: usize, orders: usize, chambers: usize) -> u32 {
    let per = loop_iterations_per_step(nc, ne, orders, chambers);
    // Prologue and epilogue loops (2·(nc + 1), and 2·(chambers + 1)) and one end of
    // revolution (contacts ≤ ne, + 1) per chunk.
    let fixed = (2 * (nc + 1) + 2 * (chambers + 1) + ne + 1) as u32;
    ((LOOP_BUDGET - fixed.min(LOOP_BUDGET / 2)) / per).clamp(1, MAX_CHUNK_STEPS)
}

/// The shader specialised to `net` (what the GPU backend compiles for it by default).
///
/// # Errors
/// [`GpuError::Unsupported`] when the network does not fit the shader.
pub fn specialized_shader(net: &Network, layout: &MetricLayout) -> Result<String, GpuError> {
    Ok(specialize::shader_for(&structure(net, layout)?.code))
}

/// What the shader and the host reduction need to know about the network's structure.
struct Structure {
    shapes: Vec<ElementShape>,
    nc: usize,
    ne: usize,
    /// Hydraulic elements, in element order: chamber `i` is `chambers[i]`.
    chambers: Vec<usize>,
    /// What the specialised shader fixes.
    code: specialize::NetworkCode,
}

fn projection_code(p: Projection) -> u32 {
    match p {
        Projection::One => 0,
        Projection::CosPressureAngle => 1,
        Projection::SinPressureAngle => 2,
    }
}

fn structure(net: &Network, layout: &MetricLayout) -> Result<Structure, GpuError> {
    let nc = net.coordinates.len();
    // Friction normal forces and the drive torque read element forces the shader keeps
    // in a fixed-size per-invocation array.
    if (crate::model::friction::has_friction(net) || layout.rotation.is_some())
        && net.elements.len() > layout::SHADER_MAX_ELEMENTS
    {
        return Err(GpuError::Unsupported(format!(
            "{} elements with friction or camshaft-drive metrics; the shader keeps at most {} element forces",
            net.elements.len(),
            layout::SHADER_MAX_ELEMENTS
        )));
    }
    // The measured stage reads every measured element's force and deflection back from
    // the same arrays.
    if let Some(e) = (layout::SHADER_MAX_ELEMENTS..net.elements.len()).find(|&e| {
        matches!(net.elements[e].law, ElementLaw::Hydraulic(_))
            || layout.contacts.iter().any(|c| c.element == e)
            || [layout.hertz, layout.seat, layout.spring].contains(&Some(e))
    }) {
        return Err(GpuError::Unsupported(format!(
            "element {e} of {} is measured; the shader keeps the forces of the first {} only",
            net.elements.len(),
            layout::SHADER_MAX_ELEMENTS
        )));
    }
    if nc > layout::SHADER_MAX_COORDINATES {
        return Err(GpuError::Unsupported(format!(
            "{nc} coordinates; the shader holds at most {}",
            layout::SHADER_MAX_COORDINATES
        )));
    }
    // Each hydraulic element's chamber pressure is a state of its own, in a fixed-size
    // per-invocation array of the shader.
    let chambers: Vec<usize> = (0..net.elements.len())
        .filter(|&e| matches!(net.elements[e].law, ElementLaw::Hydraulic(_)))
        .collect();
    if chambers.len() > layout::SHADER_MAX_CHAMBERS {
        return Err(GpuError::Unsupported(format!(
            "{} hydraulic lash adjusters; the shader holds at most {} chamber pressures",
            chambers.len(),
            layout::SHADER_MAX_CHAMBERS
        )));
    }
    let shapes: Vec<ElementShape> = net
        .elements
        .iter()
        .enumerate()
        .map(|(ei, e)| {
            let mut s = ElementShape {
                contact_slot: layout::NONE,
                chamber: layout::NONE,
                ..Default::default()
            };
            let coords = [&mut s.coord0, &mut s.coord1, &mut s.coord2, &mut s.coord3];
            for (slot, t) in coords.into_iter().zip(&e.terms) {
                *slot = t.coordinate as u32;
            }
            let projs = [&mut s.proj0, &mut s.proj1, &mut s.proj2, &mut s.proj3];
            for (slot, t) in projs.into_iter().zip(&e.terms) {
                *slot = projection_code(t.projection);
            }
            match e.law {
                ElementLaw::Hydraulic(_) => {
                    s.law = layout::LAW_HYDRAULIC;
                    let slot = chambers.iter().position(|&c| c == ei);
                    s.chamber = slot.expect("every hydraulic element has a chamber") as u32;
                }
                ElementLaw::Spring(_) => s.law = layout::LAW_SPRING,
                ElementLaw::Gas(_) => s.law = layout::LAW_GAS,
                ElementLaw::Friction(f) => {
                    s.law = layout::LAW_FRICTION;
                    s.source = f.normal_element as u32;
                    s.axial = f.axial.map_or(layout::NONE, |a| a as u32);
                    if f.cam_drive_radius.is_some() {
                        s.flags |= layout::FLAG_CAM_FRICTION;
                    }
                }
                ElementLaw::Contact(c) => {
                    s.law = layout::LAW_CONTACT;
                    s.exponent = c.hertz_exponent as f32;
                    s.power = power_code(c.hertz_exponent);
                }
            }
            if let Some(ci) = layout.contacts.iter().position(|c| c.element == ei) {
                s.contact_slot = ci as u32;
            }
            if layout.hertz == Some(ei) {
                s.flags |= layout::FLAG_HERTZ;
            }
            if layout.seat == Some(ei) && e.role == Role::Seat {
                s.flags |= layout::FLAG_SEAT;
            }
            if layout.spring == Some(ei) {
                s.flags |= layout::FLAG_SPRING;
            }
            if let Some(c) = layout
                .rotation
                .as_ref()
                .and_then(|r| r.cams.iter().find(|c| c.element == ei))
            {
                s.flags |= layout::FLAG_CAM_LEVER;
                if c.cos_projection {
                    s.flags |= layout::FLAG_LIFT_COS;
                }
            }
            s
        })
        .collect();
    let terms: Vec<usize> = net.elements.iter().map(|e| e.terms.len()).collect();
    // The forces a friction law or the drive torque reads back (`ef` in the shader).
    let mut read_forces: Vec<usize> = shapes
        .iter()
        .filter(|s| s.law == layout::LAW_FRICTION)
        .map(|s| s.source as usize)
        .collect();
    read_forces.extend(layout.rotation.as_ref().map(|r| r.cam_contact));
    read_forces.extend(net.cam_drive.and_then(|d| d.closing).map(|c| c.element));
    let mut code = specialize::NetworkCode::new(
        &shapes,
        &terms,
        nc,
        chambers.len(),
        layout.contacts.len(),
        net.valve,
    );
    code.rotation = layout.rotation.is_some();
    for e in read_forces {
        code.elements[e].store_force = true;
    }
    Ok(Structure {
        shapes,
        nc,
        ne: net.elements.len(),
        chambers,
        code,
    })
}

/// The shader's `POWER_*` code of a contact's Hertz exponent: the same choice of form as
/// the CPU's ([`HertzPower`]).
fn power_code(exponent: f64) -> u32 {
    match HertzPower::of(exponent) {
        HertzPower::One => layout::POWER_ONE,
        HertzPower::ThreeHalves => layout::POWER_THREE_HALVES,
        HertzPower::Two => layout::POWER_TWO,
        HertzPower::General(_) => layout::POWER_GENERAL,
    }
}

fn element_params(net: &Network, ei: usize, step: f64) -> ElementParams {
    let e = &net.elements[ei];
    let mut c = [0.0f32; 4];
    for (slot, t) in c.iter_mut().zip(&e.terms) {
        *slot = t.coefficient as f32;
    }
    let ex = e.kinematic_excitation(&net.coordinates);
    let mut p = ElementParams {
        c0: c[0],
        c1: c[1],
        c2: c[2],
        c3: c[3],
        e_one: ex[0] as f32,
        e_cos: ex[1] as f32,
        e_sin: ex[2] as f32,
        gap: e.gap as f32,
        ..Default::default()
    };
    match e.law {
        ElementLaw::Hydraulic(h) => {
            p.k0 = h.spring_preload as f32;
            p.k1 = h.area as f32;
            p.k2 = h.volume as f32;
            p.k3 = h.bulk_modulus as f32;
            p.k4 = h.supply_pressure as f32;
            p.k5 = h.check_valve_coefficient as f32;
            p.k6 = h.laminar_pressure as f32;
            p.k7 = h.leakage_conductance as f32;
        }
        ElementLaw::Gas(g) => {
            p.k0 = g.area as f32;
        }
        ElementLaw::Friction(f) => {
            p.k0 = f.normal_ratio as f32;
            p.k1 = f.static_coefficient as f32;
            p.k2 = f.dynamic_coefficient as f32;
            p.k3 = f.static_velocity as f32;
            p.k4 = f.cam_drive_radius.unwrap_or(0.0) as f32;
            p.k5 = (f.cam_width * f.cam_width / 12.0) as f32;
            p.k6 = f.normal_offset as f32;
        }
        ElementLaw::Spring(s) => {
            p.k0 = s.preload as f32;
            p.k1 = s.stiffness as f32;
            p.k2 = s.damping as f32;
            // The drive torque's lever ∂d/∂θ = s_h·P(α)·h' (FLAG_CAM_LEVER).
            p.k7 = e.lift_coefficient as f32;
        }
        ElementLaw::Contact(c) => {
            p.k0 = c.linear as f32;
            p.k1 = c.quadratic as f32;
            p.k2 = c.hertz as f32;
            p.k3 = c.penetration_damping as f32;
            p.k4 = c.separation_damping as f32;
            // No fade-in: any penetration reaches the full damping at once.
            p.k5 = if c.damping_depth > 0.0 {
                (1.0 / c.damping_depth) as f32
            } else {
                1e30
            };
            // Closed, beyond the step's stability limit: the lane is diverged once it
            // closes (crate::integrate::closed_contact_omega_step).
            p.k6 = if crate::integrate::closed_contact_omega_step(net, ei, step)
                > crate::integrate::RK4_STABILITY_LIMIT
            {
                1.0
            } else {
                0.0
            };
            // The drive torque's lever ∂d/∂θ = s_h·P(α)·h' (FLAG_CAM_LEVER).
            p.k7 = e.lift_coefficient as f32;
        }
    }
    p
}

fn lane_params(v: &PreparedVariant, layout: &MetricLayout, exc: &Excitation) -> LaneParams {
    let net = &v.network;
    let (hertz_k, inv_roller) = match layout.hertz.and_then(|e| net.elements[e].hertz) {
        Some(g) => (
            g.contact_modulus / (std::f64::consts::PI * g.width),
            if g.roller_radius > 0.0 {
                1.0 / g.roller_radius
            } else {
                0.0
            },
        ),
        None => (0.0, 0.0),
    };
    LaneParams {
        ecc_sin: v.errors.ecc_sin as f32,
        ecc_cos: v.errors.ecc_cos as f32,
        prof_sin: v.errors.prof_sin as f32,
        prof_cos: v.errors.prof_cos as f32,
        valve_lash: net.valve_lash as f32,
        hertz_k: hertz_k as f32,
        inv_roller: inv_roller as f32,
        event_threshold: crate::integrate::event_threshold(net, exc) as f32,
        kinematic_lift_max: crate::integrate::kinematic_lift_max(net, exc) as f32,
        pad0: 0.0,
        pad1: 0.0,
        pad2: 0.0,
    }
}

/// Integrates `variants` at one speed on the GPU; `progress` is called with the number
/// of variants finished by each batch (and, at the end, with the variants that could not
/// be set up). Mirrors [`crate::integrate::run_speed_cpu`].
///
/// # Errors
/// [`GpuError`] when the network does not fit the shader, the device fails, or a lane
/// comes back truncated.
pub fn run_speed_gpu(
    ctx: &GpuContext,
    variants: &[PreparedVariant],
    exc: &Excitation,
    layout: &MetricLayout,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<VariantResult>, GpuError> {
    let mut out = crate::integrate::not_run(variants.len(), layout);
    let ok = crate::integrate::set_up(variants);
    if let Some(&first) = ok.first() {
        let st = structure(&variants[first].network, layout)?;
        // The shader reads every point of the grid: a built table, never a view.
        assert!(
            exc.is_built(),
            "the GPU backend integrates over a built table"
        );
        let table: Vec<layout::ExcitationPoint> = exc.points.iter().map(Into::into).collect();
        let shared = Shared {
            shapes: faults::upload(
                ctx,
                "shapes",
                bytemuck::cast_slice(&st.shapes),
                wgpu::BufferUsages::STORAGE,
            ),
            excitation: faults::upload(
                ctx,
                "excitation",
                bytemuck::cast_slice(&table),
                wgpu::BufferUsages::STORAGE,
            ),
        };
        let sz = |s: usize| s as u64;
        let per_lane = [
            sz(st.ne * std::mem::size_of::<ElementParams>()),
            sz((st.nc + st.chambers.len()) * std::mem::size_of::<CoordState>()),
            sz((layout.contacts.len() + st.chambers.len()).max(1)
                * std::mem::size_of::<ContactAcc>()),
            sz(layout.orders.max(1) * std::mem::size_of::<OrderAcc>()),
            sz(std::mem::size_of::<LaneAcc>()),
            sz(std::mem::size_of::<RotationAcc>()),
        ];
        let mut at = 0;
        while at < ok.len() {
            // Re-read every batch: a failure shrinks the size for the rest of the run.
            let lanes = ctx.batch_lanes(&per_lane);
            let batch = &ok[at..(at + lanes).min(ok.len())];
            let r = faults::guarded(
                &ctx.device,
                &ctx.health,
                ctx.options.fault,
                batch.len(),
                || run_batch(ctx, &shared, &st, variants, batch, exc, layout),
            );
            match r {
                Ok(r) => {
                    for (&i, res) in batch.iter().zip(r) {
                        out[i] = res;
                    }
                    progress(batch.len() as u64);
                    at += batch.len();
                }
                Err(e) if e.retry_smaller() && ctx.health.shrink(batch.len(), &e) => {}
                Err(e) => return Err(e),
            }
        }
    }
    crate::integrate::report_not_set_up(variants.len() - ok.len(), progress);
    Ok(out)
}

struct Shared {
    shapes: wgpu::Buffer,
    excitation: wgpu::Buffer,
}

fn run_batch(
    ctx: &GpuContext,
    shared: &Shared,
    st: &Structure,
    variants: &[PreparedVariant],
    batch: &[usize],
    exc: &Excitation,
    layout: &MetricLayout,
) -> Result<Vec<VariantResult>, GpuError> {
    let total = exc.plan.total_steps();
    if total >= u32::MAX as usize {
        return Err(GpuError::Unsupported(format!("{total} steps")));
    }
    let (pipeline, specialised) = ctx.pipeline_for(st)?;
    let chunk = ctx.chunk_steps(st.nc, st.ne, layout.orders, st.chambers.len(), specialised);
    let inputs = batch_inputs(ctx, st, variants, batch, exc, layout, chunk);
    let (staging, sizes) = dispatch_batch(ctx, shared, &pipeline, &inputs, total, chunk);
    let acc = read_back(ctx, &staging, sizes)?;
    check_complete(ctx, variants, batch, &acc.lacc, total, chunk)?;
    Ok(finish_batch(layout, &exc.plan, &inputs.lparams, &acc))
}

/// A batch's buffers as they are uploaded: the uniform parameters, and per lane (lane
/// index innermost, as the shader reads them) the element and coordinate parameters,
/// the starting state and the accumulators' starting values.
struct BatchInputs {
    params: Params,
    eparams: Vec<ElementParams>,
    cparams: Vec<CoordParams>,
    cstate: Vec<CoordState>,
    lparams: Vec<LaneParams>,
    lacc: Vec<LaneAcc>,
    cacc: Vec<ContactAcc>,
    oacc: Vec<OrderAcc>,
    racc: Vec<RotationAcc>,
}

/// The accumulators a batch's integration leaves, read back from the device.
struct BatchAccumulators {
    lacc: Vec<LaneAcc>,
    cacc: Vec<ContactAcc>,
    oacc: Vec<OrderAcc>,
    racc: Vec<RotationAcc>,
}

/// Prepares the buffers of `batch`: each lane at rest in its static equilibrium, its
/// accumulators at their starting values, `chunk` steps per dispatch.
fn batch_inputs(
    ctx: &GpuContext,
    st: &Structure,
    variants: &[PreparedVariant],
    batch: &[usize],
    exc: &Excitation,
    layout: &MetricLayout,
    chunk: u32,
) -> BatchInputs {
    let n = batch.len();
    let (nc, ne) = (st.nc, st.ne);
    let nk = layout.contacts.len();
    let orders = layout.orders;
    let plan = &exc.plan;
    let total = plan.total_steps();
    let nch = st.chambers.len();
    let net0 = &variants[batch[0]].network;
    let params = Params {
        lanes: n as u32,
        coords: nc as u32,
        elements: ne as u32,
        contacts: nk as u32,
        orders: orders as u32,
        steps_per_rev: plan.steps_per_revolution as u32,
        settle_steps: plan.settling_steps() as u32,
        total_steps: total as u32,
        chunk_steps: chunk,
        valve: net0.valve as u32,
        compensated: u32::from(ctx.options.compensated),
        chambers: nch as u32,
        h: plan.step as f32,
        omega: plan.omega as f32,
        profile_order: exc.profile_order as f32,
        step_angle_deg: plan.step_angle().to_degrees() as f32,
    };

    let mut eparams = vec![ElementParams::default(); ne * n];
    let mut cparams = vec![CoordParams::default(); nc * n];
    // Coordinates first, then the chamber pressures (`CoordState::u`).
    let mut cstate = vec![CoordState::default(); (nc + nch) * n];
    let mut lparams = Vec::with_capacity(n);
    for (lane, &vi) in batch.iter().enumerate() {
        let v = &variants[vi];
        // At rest in its static equilibrium, as on the CPU: v = −κ·ḣ of the lane's cam.
        let start_rate = crate::integrate::plan::LaneCam::at(
            &exc.points[0],
            &v.errors,
            plan.omega,
            exc.profile_order,
        )
        .lift_rate;
        for ei in 0..ne {
            eparams[ei * n + lane] = element_params(&v.network, ei, plan.step);
        }
        for (j, c) in v.network.coordinates.iter().enumerate() {
            cparams[j * n + lane] = CoordParams {
                inv_mass: (1.0 / c.mass) as f32,
                kappa: c.kinematic_ratio as f32,
                deviation_bound: crate::integrate::cpu::deviation_bound(c.kind) as f32,
            };
            cstate[j * n + lane].u = v.initial_u.get(j).copied().unwrap_or(0.0) as f32;
            cstate[j * n + lane].v = (-c.kinematic_ratio * start_rate) as f32;
        }
        // A chamber starts at its static pressure, the supply's, as on the CPU.
        for (i, &e) in st.chambers.iter().enumerate() {
            if let ElementLaw::Hydraulic(h) = v.network.elements[e].law {
                cstate[(nc + i) * n + lane].u = h.supply_pressure as f32;
            }
        }
        lparams.push(lane_params(v, layout, exc));
    }
    let lacc = vec![
        LaneAcc {
            seat_closed_prev: 1.0,
            seat_d_prev: 1.0,
            lift_max: -f32::MAX,
            ..Default::default()
        };
        n
    ];
    // Monitored contacts, then one slot per hydraulic chamber.
    let mut cacc = vec![
        ContactAcc {
            f_min: f32::MAX,
            ..Default::default()
        };
        (nk + nch).max(1) * n
    ];
    for slot in cacc.iter_mut().skip(nk * n).take(nch * n) {
        slot.f_max = -f32::MAX;
        slot.p_max = -f32::MAX;
        slot.p_min = f32::MAX;
    }
    let oacc = vec![OrderAcc::default(); orders.max(1) * n];
    let racc: Vec<RotationAcc> = batch
        .iter()
        .map(|&vi| rotation_block(layout, &variants[vi].network))
        .collect();

    BatchInputs {
        params,
        eparams,
        cparams,
        cstate,
        lparams,
        lacc,
        cacc,
        oacc,
        racc,
    }
}

/// Uploads the batch, encodes the dispatches that integrate its `total` steps, `chunk`
/// at a time, and the copy of the accumulators into a staging buffer, and submits them:
/// the staging buffer and the sizes of the four accumulator arrays in it.
fn dispatch_batch(
    ctx: &GpuContext,
    shared: &Shared,
    pipeline: &Pipeline,
    inputs: &BatchInputs,
    total: usize,
    chunk: u32,
) -> (wgpu::Buffer, [u64; 4]) {
    let dev = &ctx.device;
    let BatchInputs {
        params,
        eparams,
        cparams,
        cstate,
        lparams,
        lacc,
        cacc,
        oacc,
        racc,
    } = inputs;
    let n = lparams.len();
    let init = |label: &str, contents: &[u8], usage: wgpu::BufferUsages| {
        faults::upload(ctx, label, contents, usage)
    };
    use wgpu::BufferUsages as U;
    let b_params = init("params", bytemuck::bytes_of(params), U::UNIFORM);
    let b_lparams = init("lane_params", bytemuck::cast_slice(lparams), U::STORAGE);
    let b_cparams = init("coord_params", bytemuck::cast_slice(cparams), U::STORAGE);
    let b_eparams = init("element_params", bytemuck::cast_slice(eparams), U::STORAGE);
    let rw = U::STORAGE | U::COPY_SRC;
    let b_cstate = init("coord_state", bytemuck::cast_slice(cstate), rw);
    let b_lacc = init("lane_acc", bytemuck::cast_slice(lacc), rw);
    let b_cacc = init("contact_acc", bytemuck::cast_slice(cacc), rw);
    let b_oacc = init("order_acc", bytemuck::cast_slice(oacc), rw);
    let b_racc = init("rotation_acc", bytemuck::cast_slice(racc), rw);
    fn entry(binding: u32, b: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
        wgpu::BindGroupEntry {
            binding,
            resource: b.as_entire_binding(),
        }
    }
    let group = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("integrate"),
        layout: &pipeline.bind_layout,
        entries: &[
            entry(0, &b_params),
            entry(1, &shared.shapes),
            entry(2, &shared.excitation),
            entry(3, &b_lparams),
            entry(4, &b_cparams),
            entry(5, &b_eparams),
            entry(6, &b_cstate),
            entry(7, &b_lacc),
            entry(8, &b_cacc),
            entry(9, &b_oacc),
            entry(10, &b_racc),
        ],
    });

    let workgroups = (n as u32).div_ceil(layout::WORKGROUP_SIZE);
    let dispatches = total.div_ceil(chunk as usize);
    let sizes = [
        (std::mem::size_of_val(lacc.as_slice())) as u64,
        (std::mem::size_of_val(cacc.as_slice())) as u64,
        (std::mem::size_of_val(oacc.as_slice())) as u64,
        (std::mem::size_of_val(racc.as_slice())) as u64,
    ];
    let staging = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: sizes.iter().sum(),
        usage: U::MAP_READ | U::COPY_DST,
        mapped_at_creation: false,
    });
    let mut done = 0;
    while done < dispatches {
        let k = DISPATCHES_PER_SUBMIT.min(dispatches - done);
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("integrate"),
        });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("integrate"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&pipeline.pipeline);
            pass.set_bind_group(0, &group, &[]);
            for _ in 0..k {
                pass.dispatch_workgroups(workgroups, 1, 1);
            }
        }
        done += k;
        if done == dispatches {
            let mut off = 0;
            for (b, s) in [&b_lacc, &b_cacc, &b_oacc, &b_racc].into_iter().zip(sizes) {
                enc.copy_buffer_to_buffer(b, 0, &staging, off, s);
                off += s;
            }
        }
        ctx.queue.submit([enc.finish()]);
    }
    (staging, sizes)
}

/// Waits for the batch and reads its accumulators back from `staging`.
fn read_back(
    ctx: &GpuContext,
    staging: &wgpu::Buffer,
    sizes: [u64; 4],
) -> Result<BatchAccumulators, GpuError> {
    let dev = &ctx.device;
    let slice = staging.slice(..);
    let (tx, rx) = mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    dev.poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    rx.recv()
        .map_err(|e| GpuError::Readback(e.to_string()))?
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    let (lacc, cacc, oacc, racc) = {
        let view = staging
            .get_mapped_range(..)
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let bytes: &[u8] = &view;
        let (a, rest) = bytes.split_at(sizes[0] as usize);
        let (b, rest) = rest.split_at(sizes[1] as usize);
        let (c, d) = rest.split_at(sizes[2] as usize);
        (
            bytemuck::pod_collect_to_vec::<u8, LaneAcc>(a),
            bytemuck::pod_collect_to_vec::<u8, ContactAcc>(b),
            bytemuck::pod_collect_to_vec::<u8, OrderAcc>(c),
            bytemuck::pod_collect_to_vec::<u8, RotationAcc>(d),
        )
    };
    staging.unmap();
    Ok(BatchAccumulators {
        lacc,
        cacc,
        oacc,
        racc,
    })
}

/// An error unless every lane reached the last step (the driver may end loops early).
fn check_complete(
    ctx: &GpuContext,
    variants: &[PreparedVariant],
    batch: &[usize],
    lacc: &[LaneAcc],
    total: usize,
    chunk: u32,
) -> Result<(), GpuError> {
    if let Some((lane, a)) = lacc
        .iter()
        .enumerate()
        .find(|(_, a)| a.step as usize != total)
    {
        return Err(GpuError::Truncated(format!(
            "variant {} stopped at step {} of {} on {} ({} steps per dispatch): the driver \
             ended the shader's loops early (lavapipe caps an invocation at 65 535 loop \
             iterations in total)",
            variants[batch[lane]].draw.index,
            a.step,
            total,
            ctx.describe(),
            chunk
        )));
    }
    Ok(())
}

/// Each lane's result from its accumulators: diverged with the step it left its bounds,
/// or its metrics finished as the layout says.
fn finish_batch(
    layout: &MetricLayout,
    plan: &crate::model::plan::SpeedPlan,
    lparams: &[LaneParams],
    acc: &BatchAccumulators,
) -> Vec<VariantResult> {
    let total = plan.total_steps();
    let n = lparams.len();
    let BatchAccumulators {
        lacc,
        cacc,
        oacc,
        racc,
    } = acc;
    let samples = (total - plan.settling_steps()).max(1) as f64;
    let measured_revolutions = f64::from(plan.revolutions - plan.settling_revolutions);
    (0..n)
        .map(|lane| {
            if lacc[lane].diverged != 0.0 {
                // The shader keeps the step it diverged at (+1, in f32: exact below 2^24).
                VariantResult {
                    status: Status::Diverged,
                    metrics: crate::integrate::diverged_metrics(
                        layout.len(),
                        (lacc[lane].diverged - 1.0).max(0.0) as usize,
                        None,
                    ),
                }
            } else {
                let rotation = layout.rotation.as_ref().map(|slots| {
                    rotation_record(
                        slots,
                        &racc[lane],
                        (samples, measured_revolutions),
                        plan.camshaft_rpm,
                    )
                });
                let metrics = finish(
                    layout,
                    &lacc[lane],
                    &lparams[lane],
                    (cacc, oacc),
                    (lane, n),
                    (samples, measured_revolutions),
                    rotation,
                );
                VariantResult {
                    status: Status::Ok,
                    metrics,
                }
            }
        })
        .collect()
}

/// One lane's rotation block as the host sets it (disabled without rotation metrics).
fn rotation_block(layout: &MetricLayout, net: &Network) -> RotationAcc {
    let Some(slots) = &layout.rotation else {
        return RotationAcc::default();
    };
    let coord = |c: Option<usize>| c.map_or(layout::NONE, |c| c as u32);
    let drive = net.cam_drive;
    let closing = drive.and_then(|d| d.closing);
    RotationAcc {
        enabled: 1,
        tappet: coord(slots.tappet),
        valve: coord(slots.valve),
        cam_contact: slots.cam_contact as u32,
        drive_friction: drive.map_or(0.0, |d| d.friction_coefficient) as f32,
        base_radius: drive.map_or(0.0, |d| d.base_radius) as f32,
        roller_radius: slots.roller_radius as f32,
        torque_max: -f32::MAX,
        torque_min: f32::MAX,
        closing_contact: closing.map_or(layout::NONE, |c| c.element as u32),
        closing_centre: closing.map_or(0.0, |c| c.centre_distance) as f32,
        closing_pad_radius: closing.map_or(0.0, |c| c.pad_radius) as f32,
        closing_lift_ratio: closing.map_or(0.0, |c| c.lift_ratio) as f32,
        ..Default::default()
    }
}

/// One lane's rotation record (rotation.rs `RotationAccumulators::finish`): the sums
/// kept compensated in f32 as `sum − lo`, taken to f64 before the difference.
fn rotation_record(
    slots: &crate::integrate::rotation::RotationSlots,
    r: &RotationAcc,
    (samples, revolutions): (f64, f64),
    camshaft_rpm: f64,
) -> RotationRecord {
    let sum = |sum: f32, lo: f32| f64::from(sum) - f64::from(lo);
    let turned = |end: f32, start: f32| f64::from(end) - f64::from(start);
    let rotating = slots.tappet.is_some();
    RotationRecord {
        tappet_angle: rotating.then(|| turned(r.tappet_end, r.tappet_start)),
        valve_angle: rotating.then(|| turned(r.valve_end, r.valve_start)),
        revolutions,
        camshaft_rpm,
        torque_max: f64::from(r.torque_max),
        torque_min: f64::from(r.torque_min),
        torque_sum: sum(r.torque_sum, r.torque_lo),
        cam_power_sum: sum(r.cam_power_sum, r.cam_power_lo),
        power_sum: sum(r.power_sum, r.power_lo),
        samples,
    }
}

/// The final end of revolution, and lane `lane`'s accumulators (with its rotation
/// record, where the layout has one) as the record the registry finishes into its metric
/// vector ([`MetricLayout::finish`], as the CPU backend does).
fn finish(
    layout: &MetricLayout,
    a: &LaneAcc,
    lp: &LaneParams,
    (cacc, oacc): (&[ContactAcc], &[OrderAcc]),
    (lane, lanes): (usize, usize),
    (samples, measured_revolutions): (f64, f64),
    rotation: Option<RotationRecord>,
) -> Vec<f64> {
    let nk = layout.contacts.len();
    let r = Reduced {
        contacts: (0..nk)
            .map(|ci| {
                let c = &cacc[ci * lanes + lane];
                ContactRecord {
                    opened: f64::from(c.loss),
                    open_duration_deg: f64::from(c.dur_max.max(c.dur_rev)),
                    openings: f64::from(c.cnt_max.max(c.cnt_rev)),
                    gap_max: f64::from(c.gap_max),
                    force_max: f64::from(c.f_max),
                    // f32::MAX until the event is seen.
                    force_min: if c.f_min < f32::MAX {
                        f64::from(c.f_min)
                    } else {
                        f64::INFINITY
                    },
                }
            })
            .collect(),
        hydraulics: (0..layout.hydraulics.len())
            .map(|hi| {
                let c = &cacc[(nk + hi) * lanes + lane];
                HydraulicRecord {
                    force_max: f64::from(c.f_max),
                    force_min: f64::from(c.f_min),
                    pressure_max: f64::from(c.p_max),
                    pressure_min: f64::from(c.p_min),
                }
            })
            .collect(),
        hertz_stress_max: f64::from(a.stress_max),
        seat: SeatRecord {
            // The final end of revolution: this revolution's bounces and seating count too.
            revolutions_seated: f64::from(a.revs_seated + a.seat_seated),
            seating_velocity: f64::from(a.seating_velocity),
            bounces: f64::from(a.bounce_max.max(a.bounce_rev)),
            bounce_height: f64::from(a.bounce_height),
            seat_force_max: f64::from(a.seat_f_max),
            seating_force_peak: f64::from(a.seat_impact_max),
        },
        spring_force_max: f64::from(a.spring_f_max),
        valve: ValveRecord {
            accel_peak: f64::from(a.a_peak),
            accel_square_sum: f64::from(a.a_sq),
            samples,
            lift_deviation_max: f64::from(a.dev_max),
            velocity_max: f64::from(a.v_max),
            lift_max: f64::from(a.lift_max),
            kinematic_lift_max: f64::from(lp.kinematic_lift_max),
            measured_revolutions,
        },
        orders: (0..layout.orders)
            .map(|k| {
                let o = &oacc[k * lanes + lane];
                OrderRecord {
                    cos_sum: f64::from(o.c),
                    sin_sum: f64::from(o.s),
                }
            })
            .collect(),
        rotation,
    };
    layout.finish(&r)
}
