//! Device loss: a GPU batch that runs out of memory is retried smaller; a lost device or a
//! dispatch that fails at every size hands the rest of the run to the CPU backend, with a
//! warning in the summary. Failures are injected on the real code path
//! (`integrate::gpu::faults`): the lost device is a genuine `wgpu::Device::destroy`.
//!
//! Needs a wgpu adapter (in CI: Mesa's lavapipe). With `CI=true` a missing adapter fails
//! the test; otherwise the test prints why it skips and passes.

mod common;

use std::path::PathBuf;
use std::process::Command;

use valvetol::integrate::gpu::faults::Fault;
use valvetol::integrate::gpu::GpuContext;
use valvetol::integrate::VariantResult;
use valvetol::metrics::registry::Quantity;
use valvetol::metrics::{MetricLayout, Status};
use valvetol::runner::{self, Backend, RunOutput};

const EXE: &str = env!("CARGO_BIN_EXE_valvetol");

/// Peak forces and the valve's peak acceleration, GPU (f32) against CPU (f64): the bounds
/// `tests/gpu_agreement.rs` asserts on every shipped study (2e-3 for peak forces, 5e-3
/// for the acceleration peak, which is read at one step and so the most sensitive).
const TOL_FORCE_MAX: f64 = 2e-3;
const TOL_ACCEL_PEAK: f64 = 5e-3;

fn context(fault: Option<Fault>, max_batch_lanes: usize) -> Option<GpuContext> {
    let mut c = common::gpu_context()?;
    c.options.fault = fault;
    c.options.max_batch_lanes = max_batch_lanes;
    Some(c)
}

/// `common::stiff_direct_acting` with its contacts softened to 1e8 N/m (so a revolution
/// takes ~7 000 steps and the software adapter gets through the test in seconds), the
/// preload scattered so the variants differ, at two camshaft speeds, 1 settling + 1
/// measured revolution.
fn study_text(samples: u64) -> String {
    common::stiff_direct_acting("[2500, 3000]", "{ nominal = 250, tol = 20 }", "")
        .replacen("samples = 16", &format!("samples = {samples}"), 1)
        .replace("stiffness_n_per_mm = 1e6", "stiffness_n_per_mm = 1e5")
}

fn run_gpu(ctx: GpuContext, samples: u64) -> RunOutput {
    let backend = Backend::Gpu(Box::new(ctx));
    runner::run_on(common::parse(&study_text(samples)), &backend, &|_, _| {}).expect("run survives")
}

fn run_cpu(samples: u64) -> RunOutput {
    runner::run_on(
        common::parse(&study_text(samples)),
        &Backend::Cpu,
        &|_, _| {},
    )
    .expect("cpu run")
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-9)
}

/// Same statuses; peak forces and acceleration within the GPU agreement bounds.
fn agrees(layout: &MetricLayout, gpu: &[VariantResult], cpu: &[VariantResult]) {
    assert_eq!(gpu.len(), cpu.len());
    for (vi, (g, c)) in gpu.iter().zip(cpu).enumerate() {
        assert_eq!(g.status, c.status, "variant {vi}: status");
        if c.status != Status::Ok {
            continue;
        }
        for ci in 0..layout.contacts.len() {
            let i = layout
                .column(Quantity::ContactForceMax, ci)
                .expect("peak force");
            let r = rel(g.metrics[i], c.metrics[i]);
            assert!(
                r <= TOL_FORCE_MAX,
                "variant {vi}: {} gpu {} cpu {}",
                layout.metrics[i].name,
                g.metrics[i],
                c.metrics[i]
            );
        }
        let i = layout.single(Quantity::ValveAccelPeak).expect("accel peak");
        assert!(
            rel(g.metrics[i], c.metrics[i]) <= TOL_ACCEL_PEAK,
            "variant {vi}: accel"
        );
    }
}

/// Bit for bit: the work the CPU backend took over is the CPU reference itself.
fn identical(gpu: &[VariantResult], cpu: &[VariantResult]) {
    for (vi, (g, c)) in gpu.iter().zip(cpu).enumerate() {
        assert_eq!(g.status, c.status, "variant {vi}");
        let same = g
            .metrics
            .iter()
            .zip(&c.metrics)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "variant {vi}: CPU fall-back differs from the CPU run");
    }
}

#[test]
fn out_of_memory_is_retried_in_smaller_batches_on_the_gpu() {
    // Batches of 128 fail as out of memory; 64 fit. The run stays on the GPU.
    let Some(ctx) = context(Some(Fault::OutOfMemoryAbove(64)), 128) else {
        return;
    };
    let gpu = run_gpu(ctx, 128);
    let cpu = run_cpu(128);
    assert_eq!(gpu.backend, "gpu", "no fall-back was needed");
    assert!(
        gpu.warnings
            .iter()
            .any(|w| w.contains("failed") && w.contains("retried in batches of 64")),
        "{:?}",
        gpu.warnings
    );
    for (g, c) in gpu.results.iter().zip(&cpu.results) {
        agrees(&cpu.layout, g, c);
    }
}

#[test]
fn a_rejected_specialised_shader_falls_back_to_the_generic_shader() {
    // The driver refuses the shader generated for the network: the run stays on the GPU
    // with the generic shader, says so, and gives exactly what a run asked for the generic
    // shader gives (same pipeline, same dispatch sizes), within the agreement bounds of
    // the CPU.
    let Some(ctx) = context(Some(Fault::RejectSpecialised), 4096) else {
        return;
    };
    let rejected = run_gpu(ctx, 16);
    assert_eq!(rejected.backend, "gpu", "no CPU fall-back was needed");
    assert!(
        rejected
            .warnings
            .iter()
            .any(|w| w.contains("rejected") && w.contains("generic shader")),
        "{:?}",
        rejected.warnings
    );
    let Some(mut generic) = context(None, 4096) else {
        return;
    };
    generic.options.specialize = false;
    let generic = run_gpu(generic, 16);
    assert!(generic.warnings.is_empty(), "{:?}", generic.warnings);
    let cpu = run_cpu(16);
    for ((r, g), c) in rejected
        .results
        .iter()
        .zip(&generic.results)
        .zip(&cpu.results)
    {
        identical(r, g);
        agrees(&cpu.layout, r, c);
    }
}

#[test]
fn a_lost_device_hands_the_rest_of_the_run_to_the_cpu() {
    // Batch 0 integrates the first speed on the GPU; the device is destroyed before
    // batch 1, the second speed, which the CPU then integrates.
    let Some(ctx) = context(Some(Fault::LoseDeviceAt(1)), 64) else {
        return;
    };
    let gpu = run_gpu(ctx, 64);
    let cpu = run_cpu(64);
    assert_eq!(gpu.backend, "gpu+cpu");
    assert!(
        gpu.device.contains("after the GPU failed"),
        "{}",
        gpu.device
    );
    assert!(
        gpu.warnings.iter().any(|w| w.contains("lost")
            && w.contains("3000 rpm")
            && w.contains("integrated on the CPU")),
        "{:?}",
        gpu.warnings
    );
    agrees(&cpu.layout, &gpu.results[0], &cpu.results[0]);
    identical(&gpu.results[1], &cpu.results[1]);
}

#[test]
fn a_dispatch_failing_at_every_size_falls_back_after_the_retries() {
    // Every batch fails: 128 → 64 (one workgroup, the smallest retried) → the CPU.
    let Some(ctx) = context(Some(Fault::FailDispatchFrom(0)), 128) else {
        return;
    };
    let gpu = run_gpu(ctx, 128);
    let cpu = run_cpu(128);
    assert_eq!(gpu.backend, "gpu+cpu");
    let retried = gpu
        .warnings
        .iter()
        .filter(|w| w.contains("retried in batches of 64"))
        .count();
    assert_eq!(retried, 1, "{:?}", gpu.warnings);
    assert!(
        gpu.warnings.iter().any(|w| w.contains("dispatch failed")),
        "{:?}",
        gpu.warnings
    );
    for (g, c) in gpu.results.iter().zip(&cpu.results) {
        identical(g, c);
    }
}

#[test]
fn the_command_line_run_records_the_fall_back_and_matches_a_cpu_run() {
    if context(Some(Fault::LoseDeviceAt(0)), 64).is_none() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("valvetol_device_loss_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let study = dir.join("study.toml");
    std::fs::write(&study, study_text(64)).unwrap();
    let run = |backend: &str, out: &str, fault: Option<&str>| {
        let mut c = Command::new(EXE);
        c.args([
            "run",
            study.to_str().unwrap(),
            "--quiet",
            "--backend",
            backend,
        ])
        .arg("--out")
        .arg(dir.join(out));
        if let Some(f) = fault {
            c.env("VALVETOL_GPU_FAULT", f);
        }
        let o = c.output().expect("valvetol");
        assert!(
            o.status.success(),
            "{backend}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let stderr = run("gpu", "lost", Some("lose_device_at=0"));
    assert!(stderr.contains("warning: the GPU failed"), "{stderr}");
    run("cpu", "cpu", None);
    let read = |p: PathBuf| std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    // Lost before the first batch: every variant came from the CPU, so the tables match
    // byte for byte.
    assert!(
        read(dir.join("lost/variants.csv")) == read(dir.join("cpu/variants.csv")),
        "variants.csv differs from the CPU run's"
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&read(dir.join("lost/summary.json"))).unwrap();
    assert_eq!(summary["backend"], "gpu+cpu");
    let warnings = summary["warnings"].as_array().expect("warnings");
    assert!(!warnings.is_empty());
    let html = String::from_utf8(read(dir.join("lost/report.html"))).unwrap();
    assert!(
        html.contains("Run warnings"),
        "report.html states the fall-back"
    );
    let md = String::from_utf8(read(dir.join("lost/summary.md"))).unwrap();
    assert!(
        md.contains("Run warning"),
        "summary.md states the fall-back"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
