//! Running a range of variants on a backend: the backend choice, the chunks and their
//! checkpoint files, the GPU's fall-back to the CPU (the memory check is [`super::memory`]).
//!
//! Contract: [`run_range`] returns a [`RunOutput`] of the variants in its range at every
//! speed; it writes nothing — except, with a [`Checkpoint`], the finished chunks of
//! variants in `DIR/partial/`, so that an interrupted run can resume. Results are the
//! same for any thread count, any order of work and any chunking.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::interrupt;
use super::memory::check_memory;
use super::output::{RunError, RunOutput, SobolDesign};
use crate::integrate::gpu::GpuContext;
use crate::integrate::{self, PreparedVariant, VariantResult};
use crate::metrics::Status;
use crate::model::plan::{self, Excitation, SpeedPlan};
use crate::model::Model;
use crate::study::{BackendChoice, Study, StudyError};

/// Overrides from the command line.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// `--samples`.
    pub samples: Option<u64>,
    /// `--seed`.
    pub seed: Option<u64>,
    /// `--backend`.
    pub backend: Option<BackendChoice>,
}

/// The grid of every speed of a study.
///
/// # Errors
/// A `step_us` that is unstable for the network (names the key).
pub fn plans(study: &Study, model: &Model) -> Result<Vec<SpeedPlan>, StudyError> {
    study
        .speeds_camshaft_rpm
        .iter()
        .map(|&rpm| {
            plan::plan_for_study(study, model, rpm)
                .map_err(|e| study.error("study", "step_us", e.to_string()))
        })
        .collect()
}

/// Applies command-line overrides to a study.
pub fn apply_options(mut study: Study, opts: &RunOptions) -> Study {
    if let Some(n) = opts.samples {
        // A sample count given on the command line is fixed: no rounds.
        study.samples = n;
        study.auto_samples = None;
    }
    if let Some(s) = opts.seed {
        study.seed = s;
    }
    if let Some(b) = opts.backend {
        study.backend = b;
    }
    study
}

/// The backend a run integrates on, chosen once per run.
#[derive(Debug)]
pub enum Backend {
    /// The f64 CPU reference (rayon, blocks of variants).
    Cpu,
    /// The WGSL integrator on a wgpu adapter.
    Gpu(Box<GpuContext>),
}

impl Backend {
    /// Resolves a study's backend choice: `cpu`; `gpu` — the best adapter wgpu can open
    /// (hardware first, then a software one such as lavapipe), or an error listing what
    /// was found; `auto` — a hardware GPU when there is one, otherwise the CPU backend
    /// (on the 2-core development machine lavapipe measured 10–30× slower than the CPU
    /// backend: see `integrate::gpu`).
    ///
    /// # Errors
    /// [`RunError::Backend`] when `gpu` is asked for and no adapter can be used.
    pub fn select(choice: BackendChoice) -> Result<Backend, RunError> {
        match choice {
            BackendChoice::Cpu => Ok(Backend::Cpu),
            BackendChoice::Gpu => GpuContext::new()
                .map(|c| Backend::Gpu(Box::new(c)))
                .map_err(|e| RunError::Backend(format!("--backend gpu: {e}"))),
            BackendChoice::Auto => Ok(match GpuContext::hardware() {
                Ok(Some(c)) => Backend::Gpu(Box::new(c)),
                // No hardware GPU, or one that cannot be opened: the CPU backend.
                Ok(None) | Err(_) => Backend::Cpu,
            }),
        }
    }

    /// `cpu` or `gpu` (summary.json's `backend`).
    pub fn name(&self) -> &'static str {
        match self {
            Backend::Cpu => "cpu",
            Backend::Gpu(_) => "gpu",
        }
    }

    /// The device in words (summary.json's `device`, the progress line).
    pub fn device(&self) -> String {
        match self {
            Backend::Cpu => cpu_device(),
            Backend::Gpu(c) => format!(
                "GPU {}, f32, {} shader",
                c.describe(),
                if c.options.specialize {
                    "network-specialised"
                } else {
                    "generic"
                }
            ),
        }
    }
}

/// Where a run keeps its finished work, and whether it continues an interrupted one.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// The folder of chunk files (`--out DIR` → `DIR/partial`).
    pub dir: PathBuf,
    /// Continue from the chunks in `dir` (`--resume`); otherwise `dir` is cleared first.
    pub resume: bool,
    /// Variants per chunk (default [`default_chunk_variants`]); a resumed run keeps the
    /// chunking it was started with.
    pub chunk_variants: Option<u64>,
}

/// Variants per chunk: 256 on the CPU backend (a chunk of the 2-DOF test train takes
/// about a second on two cores), 16 384 on a GPU (a dispatch needs many variants).
pub fn default_chunk_variants(engine: &Backend) -> u64 {
    match engine {
        Backend::Cpu => 256,
        Backend::Gpu(_) => 16_384,
    }
}

/// Variants set up and integrated at once in a run without a checkpoint: enough blocks
/// of [`integrate::cpu::WIDE_LANES`] to keep every thread busy to the chunk's end (256 wide
/// blocks of the CPU backend; a GPU dispatch needs many variants), few enough that the chunk's
/// prepared variants (a few kilobytes each) stay a small fixed cost.
fn unstored_chunk_variants(engine: &Backend) -> u64 {
    match engine {
        Backend::Cpu => 4096,
        Backend::Gpu(_) => 16_384,
    }
}

/// Name of the manifest in a checkpoint folder.
const MANIFEST: &str = "manifest.json";
/// First bytes of a chunk file.
const CHUNK_MAGIC: &[u8; 8] = b"VTCHUNK2";

/// Integrates the Sobol design of a study with `[sensitivity] method = "sobol"` at every
/// speed (`None` without one). The design is not checkpointed: a resumed run integrates
/// it again (it is the same every time).
///
/// Also returns the warnings of its integration (a GPU fall-back).
///
/// # Errors
/// A backend that fails.
pub fn run_sobol_design(
    out: &RunOutput,
    engine: &Backend,
) -> Result<(Option<SobolDesign>, Vec<String>), RunError> {
    let Some(base) = out.study.sobol_base_samples else {
        return Ok((None, vec![]));
    };
    if out.tolerances.is_empty() {
        return Ok((None, vec![]));
    }
    let draws = crate::sampling::sobol_design(&out.study, &out.tolerances, base);
    let variants = integrate::prepare_draws(&out.study, &out.model, &out.tolerances, draws);
    // The run's tables (a cheap copy: the points are shared).
    let excitations: Vec<Excitation> = (0..out.plans.len())
        .map(|si| out.table(si).into_owned())
        .collect();
    let mut fallback = Fallback::default();
    let results = integrate_chunk(
        &variants,
        &excitations,
        &out.layout,
        engine,
        &|_| {},
        &mut fallback,
    );
    let warnings = fallback
        .warnings
        .into_iter()
        .map(|w| format!("Sobol design: {w}"))
        .collect();
    Ok((Some(SobolDesign { base, results }), warnings))
}

/// Runs the variants `range` of a validated study (a shard: `--shard I/N`, or a round of
/// `samples = "auto"`), as [`super::run::run_checkpointed`] runs them all: `variants` and `results`
/// of the output hold that range only, in index order. The study's `samples` stays the
/// size of the whole run (it is part of what the draws of a variant may depend on).
///
/// # Errors
/// As [`super::run::run_checkpointed`].
pub fn run_range(
    study: Study,
    engine: &Backend,
    progress: &(dyn Fn(u64, u64) + Sync),
    checkpoint: Option<&Checkpoint>,
    range: std::ops::Range<u64>,
) -> Result<RunOutput, RunError> {
    let building = super::timing::phase("run: model");
    let model = Model::new(&study)?;
    let layout = crate::metrics::MetricLayout::for_study(&study, &model)?;
    let plans = plans(&study, &model)?;
    drop(building);
    check_memory(&study, &model, &plans)?;
    let (backend, device) = (engine.name().to_string(), engine.device());
    let tolerances = study.tolerances();
    let (first, n) = (range.start, range.end);
    let store = match checkpoint {
        Some(c) => Some(ChunkStore::open(
            c,
            &study,
            engine,
            layout.len(),
            plans.len(),
        )?),
        None => None,
    };
    // Without a checkpoint the range is still worked through in chunks: a chunk's
    // prepared variants (networks, start states: kilobytes each) are dropped once it is
    // integrated, and only their draws are kept (`super::memory`).
    let chunk = store
        .as_ref()
        .map_or_else(|| unstored_chunk_variants(engine), |s| s.chunk_variants);
    let t0 = Instant::now();
    let tabulating = super::timing::phase("run: excitation tables");
    let excitations: Vec<Excitation> = plans
        .iter()
        .map(|p| model.excitation(p, study.profile_error_order))
        .collect();
    drop(tabulating);
    let total = (n - first) * plans.len() as u64;
    let done = std::sync::atomic::AtomicU64::new(0);
    let tick = |k: u64| {
        let d = done.fetch_add(k, std::sync::atomic::Ordering::Relaxed) + k;
        progress(d, total);
    };
    let mut results: Vec<Vec<VariantResult>> = plans
        .iter()
        .map(|_| Vec::with_capacity((n - first) as usize))
        .collect();
    let mut variants = Vec::with_capacity((n - first) as usize);
    let mut resumed_variants = 0;
    let mut fallback = Fallback::default();
    let mut start = first;
    while start < n {
        let end = (start + chunk).min(n);
        // Chunk files are named by their first variant: the chunks of successive ranges
        // (rounds of `samples = "auto"`) live side by side in one folder.
        let index = start;
        let loaded = match store.as_ref().filter(|s| s.resume) {
            Some(s) => match s.load(index, start, end - start, layout.len()) {
                Ok(r) => r,
                Err(why) => {
                    // The chunk's inputs are known: integrate it again rather than refuse
                    // the resume (every intact chunk is still read back).
                    fallback.warnings.push(format!(
                        "{why}: its {} variants were integrated again",
                        end - start
                    ));
                    None
                }
            },
            None => None,
        };
        if loaded.is_none() {
            // A signal asked the run to stop: the chunks finished so far are kept.
            interrupt::check().map_err(|signal| RunError::Interrupted {
                signal,
                finished: start - first,
                total: n - first,
            })?;
        }
        // A resumed chunk is set up too: its draws and set-up errors are the run's.
        let part = integrate::prepare(&study, &model, &tolerances, start..end);
        let chunk_results = match loaded {
            Some(r) => {
                resumed_variants += end - start;
                tick((end - start) * plans.len() as u64);
                r
            }
            None => {
                let r = integrate_chunk(&part, &excitations, &layout, engine, &tick, &mut fallback);
                if let Some(s) = &store {
                    s.save(index, start, &r)?;
                }
                r
            }
        };
        variants.extend(part.iter().map(PreparedVariant::record));
        drop(part);
        for (all, r) in results.iter_mut().zip(chunk_results) {
            all.extend(r);
        }
        start = end;
    }
    let run_time_s = t0.elapsed().as_secs_f64();
    let (backend, device) = match &fallback.reason {
        None => (backend, device),
        Some(_) => (
            format!("{backend}+cpu"),
            format!("{device}; then {} after the GPU failed", cpu_device()),
        ),
    };
    Ok(RunOutput {
        study,
        model,
        layout,
        tolerances,
        plans,
        variants,
        results,
        backend,
        device,
        run_time_s,
        resumed_variants,
        warnings: fallback.warnings,
        rounds: None,
        sobol: None,
        tables: excitations,
    })
}

/// A GPU run's recovery: once the GPU has failed for good, the rest of the run is
/// integrated on the CPU (`reason` set), and every retry or fall-back is a warning.
#[derive(Debug, Default)]
struct Fallback {
    /// Why the GPU was given up, once it was.
    reason: Option<String>,
    /// For summary.json.
    warnings: Vec<String>,
}

/// Integrates `variants` at every speed: `[speed][variant]`. On the GPU, a batch that
/// fails is retried smaller (see [`crate::integrate::gpu::faults`]); when the GPU cannot
/// go on (device lost, out of memory or failed dispatch at the smallest batch, a
/// truncated or unreadable result) this speed and all later work are integrated on the
/// CPU reference, which the GPU agrees with to the tolerances of `tests/gpu_agreement.rs`.
fn integrate_chunk(
    variants: &[PreparedVariant],
    excitations: &[Excitation],
    layout: &crate::metrics::MetricLayout,
    engine: &Backend,
    tick: &(dyn Fn(u64) + Sync),
    fallback: &mut Fallback,
) -> Vec<Vec<VariantResult>> {
    let mut out = Vec::with_capacity(excitations.len());
    for exc in excitations {
        let cpu =
            |tick: &(dyn Fn(u64) + Sync)| integrate::run_speed_cpu(variants, exc, layout, tick);
        let mut r = match engine {
            Backend::Gpu(ctx) if fallback.reason.is_none() => {
                let ticked = std::sync::atomic::AtomicU64::new(0);
                let gpu_tick = |k: u64| {
                    ticked.fetch_add(k, std::sync::atomic::Ordering::Relaxed);
                    tick(k);
                };
                let r = integrate::gpu::run_speed_gpu(ctx, variants, exc, layout, &gpu_tick);
                fallback.warnings.extend(ctx.take_notes());
                match r {
                    Ok(r) => r,
                    Err(e) => {
                        let (first, last) = (
                            variants.first().map_or(0, |v| v.draw.index),
                            variants.last().map_or(0, |v| v.draw.index),
                        );
                        fallback.warnings.push(format!(
                            "the GPU failed at camshaft {:.0} rpm on variants {first}–{last} ({e}); \
                             these and all later variants were integrated on the CPU backend (f64)",
                            exc.plan.camshaft_rpm
                        ));
                        fallback.reason = Some(e.to_string());
                        // The progress already counted for this speed is not counted twice.
                        let skip = std::sync::atomic::AtomicU64::new(
                            ticked.load(std::sync::atomic::Ordering::Relaxed),
                        );
                        cpu(&|k: u64| {
                            let before = skip
                                .fetch_update(
                                    std::sync::atomic::Ordering::Relaxed,
                                    std::sync::atomic::Ordering::Relaxed,
                                    |s| Some(s.saturating_sub(k)),
                                )
                                .unwrap_or(0);
                            tick(k - before.min(k));
                        })
                    }
                }
            }
            _ => cpu(tick),
        };
        for (v, res) in variants.iter().zip(r.iter_mut()) {
            if res.status == Status::Ok {
                res.metrics[layout.safety_factor] =
                    integrate::spring_safety_factor(&v.network, exc);
            }
        }
        out.push(r);
    }
    out
}

/// Removes a checkpoint folder once its run's outputs are written.
///
/// # Errors
/// An I/O error, naming the folder.
pub fn discard_checkpoint(dir: &Path) -> Result<(), RunError> {
    match std::fs::remove_dir_all(dir) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(RunError::Checkpoint(format!(
            "cannot remove {}: {e}",
            dir.display()
        ))),
    }
}

/// FNV-1a, 64 bit: a hash that is the same in every build and on every machine.
fn fnv1a(bytes: &[u8], mut h: u64) -> u64 {
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Hash of everything a variant's results depend on.
fn results_hash(study: &Study, engine: &Backend, metrics: usize) -> u64 {
    let device = match engine {
        Backend::Cpu => String::new(),
        Backend::Gpu(_) => engine.device(),
    };
    hash_parts(study, engine.name(), &device, metrics)
}

/// Hash of what makes two runs' results the same run: valvetol's version, the study
/// text, the lift table, samples, seed, backend (`cpu` or `gpu`) and metric count — the
/// identity of a shard's study (`crate::shard`); the device is left out, so that shards
/// run on different machines of one kind merge.
pub fn study_hash(study: &Study, backend: &str, metrics: usize) -> u64 {
    hash_parts(study, backend, "", metrics)
}

fn hash_parts(study: &Study, backend: &str, device: &str, metrics: usize) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325;
    for part in [
        env!("CARGO_PKG_VERSION").to_string(),
        study.source.clone(),
        format!("{:?}", study.cam_law),
        study.samples.to_string(),
        study.seed.to_string(),
        backend.to_string(),
        device.to_string(),
        metrics.to_string(),
    ] {
        h = fnv1a(part.as_bytes(), h);
        h = fnv1a(&[0xff], h);
    }
    // The cylinder-pressure table (a file the study text only names), where there is one;
    // studies without gas force keep the hash they had.
    if let Some(p) = &study.gas_pressure {
        h = fnv1a(format!("{p:?}").as_bytes(), h);
    }
    h
}

/// The chunk files of one run.
struct ChunkStore {
    dir: PathBuf,
    resume: bool,
    hash: u64,
    chunk_variants: u64,
    speeds: usize,
}

impl ChunkStore {
    /// Opens (resume) or starts (otherwise) the checkpoint folder of a run with `metrics`
    /// columns at `speeds` speeds.
    fn open(
        c: &Checkpoint,
        study: &Study,
        engine: &Backend,
        metrics: usize,
        speeds: usize,
    ) -> Result<ChunkStore, RunError> {
        let hash = results_hash(study, engine, metrics);
        let io = |what: &str, p: &Path, e: std::io::Error| {
            RunError::Checkpoint(format!("cannot {what} {}: {e}", p.display()))
        };
        let manifest_path = c.dir.join(MANIFEST);
        if c.resume && manifest_path.exists() {
            let text = std::fs::read_to_string(&manifest_path)
                .map_err(|e| io("read", &manifest_path, e))?;
            let m: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
                RunError::Checkpoint(format!("{}: not valid JSON: {e}", manifest_path.display()))
            })?;
            let found = m["results_hash"].as_str().unwrap_or("");
            if found != format!("{hash:016x}") {
                return Err(RunError::Checkpoint(format!(
                    "cannot resume: {} holds chunks of a different run (study text, lift or pressure table, samples, seed or backend changed: hash {found}, this run {hash:016x}, was {} samples, seed {}, backend {}); run without --resume and with --force to start over",
                    c.dir.display(),
                    m["samples"],
                    m["seed"],
                    m["backend"],
                )));
            }
            let chunk_variants =
                m["chunk_variants"]
                    .as_u64()
                    .filter(|&k| k > 0)
                    .ok_or_else(|| {
                        RunError::Checkpoint(format!(
                            "{}: no chunk_variants",
                            manifest_path.display()
                        ))
                    })?;
            return Ok(ChunkStore {
                dir: c.dir.clone(),
                resume: true,
                hash,
                chunk_variants,
                speeds,
            });
        }
        // A fresh start: clear what an earlier run left, then record what this run is.
        discard_checkpoint(&c.dir)?;
        std::fs::create_dir_all(&c.dir).map_err(|e| io("create", &c.dir, e))?;
        let chunk_variants = c
            .chunk_variants
            .unwrap_or_else(|| default_chunk_variants(engine))
            .max(1);
        let manifest = serde_json::json!({
            "format": 1,
            "results_hash": format!("{hash:016x}"),
            "study_name": study.name,
            "samples": study.samples,
            "seed": study.seed,
            "backend": engine.name(),
            "chunk_variants": chunk_variants,
            "speeds": speeds,
            "metrics": metrics,
        });
        let bytes = serde_json::to_vec_pretty(&manifest)
            .map_err(|e| RunError::Checkpoint(format!("manifest: {e}")))?;
        crate::pipeline::outdir::write_atomic(&manifest_path, &bytes)
            .map_err(|e| RunError::Checkpoint(e.to_string()))?;
        Ok(ChunkStore {
            dir: c.dir.clone(),
            resume: c.resume,
            hash,
            chunk_variants,
            speeds,
        })
    }

    fn path(&self, index: u64) -> PathBuf {
        self.dir.join(format!("chunk_{index:010}.bin"))
    }

    /// Writes a finished chunk atomically.
    fn save(&self, index: u64, first: u64, r: &[Vec<VariantResult>]) -> Result<(), RunError> {
        let count = r.first().map_or(0, Vec::len) as u64;
        let metrics = r
            .first()
            .and_then(|s| s.first())
            .map_or(0, |v| v.metrics.len()) as u64;
        let head = [self.hash, index, first, count, self.speeds as u64, metrics];
        let b = encode_results(CHUNK_MAGIC, &head, r);
        crate::pipeline::outdir::write_atomic(&self.path(index), &b)
            .map_err(|e| RunError::Checkpoint(e.to_string()))
    }

    /// Reads a finished chunk back: `Ok(None)` when it is missing; `Err` (in words) when
    /// it is there but damaged or not this run's — its variants are then integrated again.
    fn load(
        &self,
        index: u64,
        first: u64,
        count: u64,
        metrics: usize,
    ) -> Result<Option<Vec<Vec<VariantResult>>>, String> {
        let path = self.path(index);
        let b = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(format!("cannot read {}: {e}", path.display())),
        };
        let head = [
            self.hash,
            index,
            first,
            count,
            self.speeds as u64,
            metrics as u64,
        ];
        decode_results(&b, CHUNK_MAGIC, &head, count, self.speeds, metrics)
            .map(Some)
            .map_err(|e| format!("{} is {e}", path.display()))
    }
}

/// Results `[speed][variant]` as bytes, bit for bit: `magic` (8 bytes), the CRC-32 of
/// every other byte of the file (u32, little-endian), the header words (little-endian
/// u64), then per variant and speed a status byte and the metric vector.
///
/// CRC-32 (IEEE, `crc32fast`) guards against damage — a flipped bit, a truncated or
/// half-copied file: it detects every error burst up to 32 bits and any other damage
/// but for one chance in 2³², and costs nothing beside the integration. It is no defence
/// against a file forged on purpose (nor need it be: whoever can write the folder can
/// rerun the study).
pub(crate) fn encode_results(magic: &[u8; 8], head: &[u64], r: &[Vec<VariantResult>]) -> Vec<u8> {
    let count = r.first().map_or(0, Vec::len);
    let metrics = r
        .first()
        .and_then(|s| s.first())
        .map_or(0, |v| v.metrics.len());
    let mut b = Vec::with_capacity(12 + 8 * head.len() + count * r.len() * (1 + 8 * metrics));
    b.extend_from_slice(magic);
    b.extend_from_slice(&[0; 4]);
    for x in head {
        b.extend_from_slice(&x.to_le_bytes());
    }
    for vi in 0..count {
        for speed in r {
            let v = &speed[vi];
            b.push(match v.status {
                Status::Ok => 0,
                Status::Diverged => 1,
                Status::Failed => 2,
            });
            for x in &v.metrics {
                b.extend_from_slice(&x.to_bits().to_le_bytes());
            }
        }
    }
    let crc = checksum(&b);
    b[8..12].copy_from_slice(&crc.to_le_bytes());
    b
}

/// CRC-32 of a results file, its own field (bytes 8..12) left out.
fn checksum(b: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&b[..8.min(b.len())]);
    if b.len() > 12 {
        h.update(&b[12..]);
    }
    h.finalize()
}

/// Why a results file (`encode_results`) cannot be read back.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ResultsFileError {
    /// Its bytes are not those written: wrong length, unknown magic, checksum mismatch.
    #[error("damaged: {0}")]
    Damaged(String),
    /// Intact, but written for other results than those expected (another run, shard or
    /// chunk).
    #[error("intact but not the expected results: {0}")]
    Foreign(String),
}

/// Reads what [`encode_results`] wrote.
///
/// # Errors
/// [`ResultsFileError::Damaged`] unless the magic, the length and the checksum are
/// exactly those written; [`ResultsFileError::Foreign`] when the header words differ
/// from `expected`.
pub(crate) fn decode_results(
    b: &[u8],
    magic: &[u8; 8],
    expected: &[u64],
    count: u64,
    speeds: usize,
    metrics: usize,
) -> Result<Vec<Vec<VariantResult>>, ResultsFileError> {
    let damaged = |m: String| Err(ResultsFileError::Damaged(m));
    let head = 12 + 8 * expected.len();
    if b.len() < head {
        return damaged(format!("{} bytes, shorter than its header", b.len()));
    }
    if &b[..8] != magic {
        return damaged(format!(
            "it does not start with {:?} (a valvetol results file of this version)",
            String::from_utf8_lossy(magic)
        ));
    }
    let mut stored = [0u8; 4];
    stored.copy_from_slice(&b[8..12]);
    let (stored, computed) = (u32::from_le_bytes(stored), checksum(b));
    if stored != computed {
        return damaged(format!(
            "checksum mismatch (CRC-32 stored {stored:08x}, of its bytes {computed:08x})"
        ));
    }
    let word = |k: usize| {
        let mut w = [0u8; 8];
        w.copy_from_slice(&b[12 + 8 * k..20 + 8 * k]);
        u64::from_le_bytes(w)
    };
    if let Some(k) = (0..expected.len()).find(|&k| word(k) != expected[k]) {
        return Err(ResultsFileError::Foreign(format!(
            "header word {k} is {:#x}, expected {:#x}",
            word(k),
            expected[k]
        )));
    }
    let body = (count as usize) * speeds * (1 + 8 * metrics);
    if b.len() != head + body {
        return damaged(format!(
            "{} bytes, expected {} for {count} variants × {speeds} speed(s) × {metrics} metrics",
            b.len(),
            head + body
        ));
    }
    let mut out: Vec<Vec<VariantResult>> = (0..speeds)
        .map(|_| Vec::with_capacity(count as usize))
        .collect();
    let mut at = head;
    for _ in 0..count {
        for speed in out.iter_mut() {
            let status = match b[at] {
                0 => Status::Ok,
                1 => Status::Diverged,
                2 => Status::Failed,
                other => return damaged(format!("status byte {other} at offset {at}")),
            };
            at += 1;
            let values = (0..metrics)
                .map(|k| {
                    let mut w = [0u8; 8];
                    w.copy_from_slice(&b[at + 8 * k..at + 8 * k + 8]);
                    f64::from_bits(u64::from_le_bytes(w))
                })
                .collect();
            at += 8 * metrics;
            speed.push(VariantResult {
                status,
                metrics: values,
            });
        }
    }
    Ok(out)
}

/// The CPU device in words.
pub fn cpu_device() -> String {
    let threads = rayon::current_num_threads();
    let simd = integrate::cpu::SimdPath::selected().name();
    format!(
        "CPU, {threads} threads, f64, {simd}, {}–{} variants per block (L2 cache {} KiB)",
        integrate::cpu::LANES,
        integrate::cpu::WIDE_LANES,
        integrate::cpu::l2_cache_bytes() / 1024
    )
}
