//! Shards of a run and their merge: a study of many variants split over many machines.
//!
//! Contract: `valvetol run STUDY --shard I/N --out DIR_I` integrates the I-th of N
//! contiguous, disjoint slices of the variant indices ([`ShardSpec::range`]) and writes
//! [`write_shard`]'s two files — `results.bin` (every variant's status and metrics at
//! every speed, bit for bit) and, last and atomically, `shard.json` (what the shard is:
//! the study text and its hash, samples, seed, backend, shard I/N and its variant range).
//! A folder holding `shard.json` holds a finished shard; a shard never writes
//! `summary.json` or a report, so it cannot pass for a finished run. [`merge`] reads N
//! shard folders, refuses any set that is not exactly shards 1..N of one run (different
//! study text, lift table, samples, seed or backend; a shard missing, given twice,
//! unfinished or damaged; ranges that overlap or leave gaps) with an error naming the
//! folder and the mismatch, then rebuilds the run from the study text recorded in the
//! shards and writes the full output set as a finished run does. A variant's draws and
//! results depend only on (seed, index), so the merged `variants.csv` is byte-identical
//! to a single run's and `summary.json` equal to it except the run-specific fields
//! [`RUN_SPECIFIC_FIELDS`].
//!
//! A GPU shard that fell back to the CPU part-way (backend `gpu+cpu`, see
//! `runner::run`) is still a shard of the GPU run: its identity uses the backend it was
//! asked for, so it merges with the pure-GPU shards, and the merged run says `gpu+cpu`
//! and carries the shard's warnings.

use std::path::{Path, PathBuf};

use serde_json::json;

use crate::integrate::{self, VariantResult};
use crate::metrics::MetricLayout;
use crate::model::plan::SpeedPlan;
use crate::model::Model;
use crate::runner::{self, RunOutput};
use crate::study::{BackendChoice, Study};

/// The manifest of a finished shard.
pub const SHARD_MANIFEST: &str = "shard.json";
/// The results of a finished shard.
pub const SHARD_RESULTS: &str = "results.bin";
/// First bytes of `results.bin`.
const SHARD_MAGIC: &[u8; 8] = b"VTSHARD2";
/// Format of `shard.json`.
const SHARD_FORMAT: u64 = 1;

/// Top-level fields of `summary.json` that differ between two runs of the same study with
/// the same results: when and where it ran, not what it found. `run_time_s` (of a merge:
/// the sum of the shards' integration wall times), `finished_at_utc`, `command`,
/// `device` (the machine; a merge lists each shard's) and `shards` (only in a merged run:
/// each shard's folder, device and time).
pub const RUN_SPECIFIC_FIELDS: [&str; 5] = [
    "run_time_s",
    "finished_at_utc",
    "command",
    "device",
    "shards",
];

/// `--shard I/N`: the I-th (1-based) of N shards.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShardSpec {
    /// I, 1 ≤ I ≤ N.
    pub index: u64,
    /// N ≥ 1.
    pub count: u64,
}

impl std::str::FromStr for ShardSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<ShardSpec, String> {
        let bad = || format!("expected I/N with 1 ≤ I ≤ N (e.g. 3/8), got {s:?}");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: u64 = i.trim().parse().map_err(|_| bad())?;
        let count: u64 = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(ShardSpec { index, count })
    }
}

impl std::fmt::Display for ShardSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl ShardSpec {
    /// The variant indices of this shard among `samples`: `⌊(I−1)·n/N⌋ .. ⌊I·n/N⌋`, so the
    /// N shards tile `0..n` and differ in size by at most one.
    pub fn range(&self, samples: u64) -> std::ops::Range<u64> {
        let cut = |k: u64| (u128::from(k) * u128::from(samples) / u128::from(self.count)) as u64;
        cut(self.index - 1)..cut(self.index)
    }
}

/// Writes a finished shard into `dir`: `results.bin`, then `shard.json` (see the module
/// contract). `out` holds the shard's variants only.
///
/// # Errors
/// I/O errors, naming the path.
pub fn write_shard(
    out: &RunOutput,
    spec: ShardSpec,
    dir: &Path,
    command: &str,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    let range = spec.range(out.study.samples);
    let metrics = out.layout.len();
    let hash = runner::study_hash(&out.study, requested_backend(&out.backend), metrics);
    let head = results_header(hash, spec, &range, out.plans.len(), metrics);
    let bytes = runner::encode_results(SHARD_MAGIC, &head, &out.results);
    crate::pipeline::outdir::write_atomic(&dir.join(SHARD_RESULTS), &bytes)?;
    let manifest = json!({
        "format": SHARD_FORMAT,
        "what": "one shard of a valvetol run: merge all shards with `valvetol merge`",
        "valvetol_version": env!("CARGO_PKG_VERSION"),
        "shard": { "index": spec.index, "count": spec.count },
        "variants": { "first": range.start, "end": range.end },
        "study_name": out.study.name,
        "study_file": out.study.file.display().to_string(),
        "study_text": out.study.source,
        "study_hash": format!("{hash:016x}"),
        "samples": out.study.samples,
        "seed": out.study.seed,
        "backend": out.backend,
        "device": out.device,
        "speeds_camshaft_rpm": out.study.speeds_camshaft_rpm,
        "metrics": metrics,
        "run_time_s": out.run_time_s,
        "warnings": out.warnings,
        "command": command,
        "finished_at_utc": crate::pipeline::outdir::utc_string(std::time::SystemTime::now()),
    });
    crate::pipeline::outdir::write_atomic(
        &dir.join(SHARD_MANIFEST),
        &serde_json::to_vec_pretty(&manifest)?,
    )?;
    Ok(())
}

fn results_header(
    hash: u64,
    spec: ShardSpec,
    range: &std::ops::Range<u64>,
    speeds: usize,
    metrics: usize,
) -> [u64; 7] {
    [
        hash,
        spec.index,
        spec.count,
        range.start,
        range.end - range.start,
        speeds as u64,
        metrics as u64,
    ]
}

/// Why shards cannot be merged.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct MergeError(pub String);

/// One shard folder, read.
struct Shard {
    dir: PathBuf,
    spec: ShardSpec,
    manifest: serde_json::Value,
    hash: String,
}

fn read_shard(dir: &Path) -> Result<Shard, MergeError> {
    let path = dir.join(SHARD_MANIFEST);
    let err = |m: String| MergeError(format!("{}: {m}", dir.display()));
    if !path.exists() {
        return Err(if !dir.is_dir() {
            err("no such folder".into())
        } else if dir.join("partial").join("manifest.json").exists() {
            err(format!(
                "unfinished shard (no {SHARD_MANIFEST}; partial/ holds an interrupted run): rerun it with the same --shard and --resume"
            ))
        } else if dir.join("summary.json").exists() {
            err(format!(
                "holds a finished run, not a shard (summary.json, no {SHARD_MANIFEST})"
            ))
        } else {
            err(format!(
                "not a shard folder (no {SHARD_MANIFEST}): the shard has not run or has not finished"
            ))
        });
    }
    let text = std::fs::read_to_string(&path)
        .map_err(|e| err(format!("cannot read {SHARD_MANIFEST}: {e}")))?;
    let m: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| err(format!("{SHARD_MANIFEST} is not valid JSON: {e}")))?;
    if m["format"].as_u64() != Some(SHARD_FORMAT) {
        return Err(err(format!(
            "{SHARD_MANIFEST} has format {}, this valvetol reads {SHARD_FORMAT}",
            m["format"]
        )));
    }
    let field = |k: &str| {
        m["shard"][k]
            .as_u64()
            .ok_or_else(|| err(format!("{SHARD_MANIFEST} lacks shard.{k}")))
    };
    let spec = ShardSpec {
        index: field("index")?,
        count: field("count")?,
    };
    if spec.index == 0 || spec.index > spec.count {
        return Err(err(format!("{SHARD_MANIFEST}: shard {spec} is not valid")));
    }
    let hash = m["study_hash"].as_str().unwrap_or_default().to_string();
    Ok(Shard {
        dir: dir.to_path_buf(),
        spec,
        manifest: m,
        hash,
    })
}

/// The backend a run was asked for, from the one it records: a GPU run that fell back
/// to the CPU (`gpu+cpu`) is a GPU run.
fn requested_backend(recorded: &str) -> &str {
    recorded.strip_suffix("+cpu").unwrap_or(recorded)
}

/// The merged run's backend: the shards' own where they agree, `gpu+cpu` where some
/// fell back to the CPU.
fn merged_backend(shards: &[Shard]) -> String {
    let recorded = |s: &Shard| s.manifest["backend"].as_str().unwrap_or("cpu").to_string();
    let first = recorded(&shards[0]);
    if shards.iter().all(|s| recorded(s) == first) {
        first
    } else {
        format!("{}+cpu", requested_backend(&first))
    }
}

/// What differs between two shards' runs, in words (for the refusal).
fn differences(a: &serde_json::Value, b: &serde_json::Value) -> String {
    let mut d: Vec<String> = [
        "study_name",
        "samples",
        "seed",
        "backend",
        "valvetol_version",
    ]
    .iter()
    .filter(|k| a[**k] != b[**k])
    .map(|k| format!("{k} {} vs {}", b[*k], a[*k]))
    .collect();
    if a["study_text"] != b["study_text"] {
        d.push("study text differs".into());
    }
    if d.is_empty() {
        d.push("lift table or metric layout differ".into());
    }
    d.join(", ")
}

/// The rebuilt run of a set of shards, and what each shard contributed.
pub struct Merged {
    /// The run, as if it had run in one piece.
    pub output: RunOutput,
    /// `summary.json`'s `shards`: per shard its folder, device, time and range.
    pub shards: serde_json::Value,
}

/// Reads shard folders and rebuilds the run they are the shards of (see the module
/// contract); the order of `dirs` does not matter.
///
/// # Errors
/// [`MergeError`] naming the folder and the mismatch: not a finished shard, a different
/// run, a shard missing or given twice, ranges that do not tile the samples, damaged
/// results, or a study that no longer builds.
pub fn merge(dirs: &[PathBuf]) -> Result<Merged, MergeError> {
    if dirs.is_empty() {
        return Err(MergeError("merge: give the shard folders".into()));
    }
    let mut shards = dirs
        .iter()
        .map(|d| read_shard(d))
        .collect::<Result<Vec<_>, _>>()?;
    check_one_run(&shards)?;
    shards.sort_by_key(|s| s.spec.index);
    check_every_shard_once(&shards)?;
    let run = rebuild_run(&shards)?;
    let backend = merged_backend(&shards);
    let gathered = gather_results(&shards, &run)?;
    let RebuiltRun {
        study,
        model,
        layout,
        plans,
        ..
    } = run;
    let tolerances = study.tolerances();
    // Draws and set-up errors only, prepared a chunk at a time (`pipeline::memory`).
    let variants = integrate::prepare_records(&study, &model, &tolerances, 0..study.samples, 4096);
    Ok(Merged {
        output: RunOutput {
            study,
            model,
            layout,
            tolerances,
            plans,
            variants,
            results: gathered.results,
            backend,
            device: gathered.devices.join("; "),
            run_time_s: gathered.run_time_s,
            resumed_variants: 0,
            warnings: gathered.warnings,
            rounds: None,
            sobol: None,
            tables: Vec::new(),
        },
        shards: serde_json::Value::Array(gathered.provenance),
    })
}

/// Refuses shards of different runs (study, samples, seed or backend) or of different
/// `--shard I/N` splits, each compared with the first folder given.
fn check_one_run(shards: &[Shard]) -> Result<(), MergeError> {
    let first = &shards[0];
    for s in &shards[1..] {
        if s.hash != first.hash {
            return Err(MergeError(format!(
                "{} holds a shard of a different run than {} ({}): merge only shards of one study run with the same samples, seed and backend",
                s.dir.display(),
                first.dir.display(),
                differences(&first.manifest, &s.manifest)
            )));
        }
        if s.spec.count != first.spec.count {
            return Err(MergeError(format!(
                "{} is shard {} but {} is shard {}: every shard must come from the same --shard I/N split",
                s.dir.display(),
                s.spec,
                first.dir.display(),
                first.spec
            )));
        }
    }
    Ok(())
}

/// Refuses a shard given twice or one missing from 1..N; `shards` sorted by index.
fn check_every_shard_once(shards: &[Shard]) -> Result<(), MergeError> {
    for w in shards.windows(2) {
        if w[0].spec.index == w[1].spec.index {
            return Err(MergeError(format!(
                "shard {} is given twice: {} and {}",
                w[0].spec,
                w[0].dir.display(),
                w[1].dir.display()
            )));
        }
    }
    let count = first_count(shards);
    let missing: Vec<String> = (1..=count)
        .filter(|i| !shards.iter().any(|s| s.spec.index == *i))
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(MergeError(format!(
            "shard{} {} missing: give all {count} shard folders (got {})",
            if missing.len() > 1 { "s" } else { "" },
            missing.join(", "),
            shards.len()
        )));
    }
    Ok(())
}

/// The run rebuilt from the study text recorded in the shards.
struct RebuiltRun {
    study: Study,
    model: Model,
    layout: MetricLayout,
    plans: Vec<SpeedPlan>,
    /// The run's identity, as each shard's `results.bin` header carries it.
    hash: u64,
}

/// Rebuilds the study, model, metric layout and speed plans from the first shard's
/// manifest, and refuses them when they no longer hash to the run the shards ran.
fn rebuild_run(shards: &[Shard]) -> Result<RebuiltRun, MergeError> {
    let m = &shards[0].manifest;
    let text = m["study_text"].as_str().unwrap_or_default();
    let file = PathBuf::from(m["study_file"].as_str().unwrap_or("study.toml"));
    let mut study = Study::parse(text, &file).map_err(|e| {
        MergeError(format!(
            "{}: the recorded study: {e}",
            shards[0].dir.display()
        ))
    })?;
    study.samples = m["samples"].as_u64().unwrap_or(study.samples);
    study.seed = m["seed"].as_u64().unwrap_or(study.seed);
    let requested = requested_backend(m["backend"].as_str().unwrap_or("cpu")).to_string();
    study.backend = if requested == "gpu" {
        BackendChoice::Gpu
    } else {
        BackendChoice::Cpu
    };
    let model = Model::new(&study).map_err(|e| MergeError(e.to_string()))?;
    let layout = MetricLayout::for_study(&study, &model).map_err(|e| MergeError(e.to_string()))?;
    let plans = runner::plans(&study, &model).map_err(|e| MergeError(e.to_string()))?;
    runner::check_memory(&study, &model, &plans).map_err(|e| MergeError(e.to_string()))?;
    let hash = runner::study_hash(&study, &requested, layout.len());
    if format!("{hash:016x}") != shards[0].hash {
        return Err(MergeError(format!(
            "{}: the study recorded in the shard no longer gives the run it ran (hash {} now {hash:016x}: the lift table file beside {} changed, or another valvetol version): rerun the shards",
            shards[0].dir.display(),
            shards[0].hash,
            file.display()
        )));
    }
    Ok(RebuiltRun {
        study,
        model,
        layout,
        plans,
        hash,
    })
}

/// What the shards contributed, in shard order.
struct Gathered {
    /// Per speed, every variant's result in index order.
    results: Vec<Vec<VariantResult>>,
    /// Sum of the shards' integration wall times, s.
    run_time_s: f64,
    /// The shards' devices, each once, in order of first use.
    devices: Vec<String>,
    /// `summary.json`'s `shards`.
    provenance: Vec<serde_json::Value>,
    /// The shards' warnings, each prefixed with its shard.
    warnings: Vec<String>,
}

/// Reads every shard's results (checked against the range its index owns) and joins
/// them, with the shards' warnings, times, devices and provenance.
fn gather_results(shards: &[Shard], run: &RebuiltRun) -> Result<Gathered, MergeError> {
    let study = &run.study;
    let mut g = Gathered {
        results: run
            .plans
            .iter()
            .map(|_| Vec::with_capacity(study.samples as usize))
            .collect(),
        run_time_s: 0.0,
        devices: Vec::new(),
        provenance: Vec::new(),
        warnings: Vec::new(),
    };
    for s in shards {
        if let Some(w) = s.manifest["warnings"].as_array() {
            g.warnings.extend(
                w.iter()
                    .filter_map(|x| x.as_str())
                    .map(|x| format!("shard {}: {x}", s.spec)),
            );
        }
        let range = s.spec.range(study.samples);
        check_recorded_range(s, &range, study.samples)?;
        let part = read_shard_results(s, &range, run)?;
        for (all, r) in g.results.iter_mut().zip(part) {
            all.extend(r);
        }
        let t = s.manifest["run_time_s"].as_f64().unwrap_or(0.0);
        g.run_time_s += t;
        let device = s.manifest["device"]
            .as_str()
            .unwrap_or_default()
            .to_string();
        if !g.devices.contains(&device) {
            g.devices.push(device.clone());
        }
        g.provenance.push(json!({
            "shard": s.spec.to_string(),
            "folder": s.dir.display().to_string(),
            "variants": [range.start, range.end],
            "backend": s.manifest["backend"],
            "device": device,
            "run_time_s": t,
            "finished_at_utc": s.manifest["finished_at_utc"],
        }));
    }
    Ok(g)
}

/// Refuses a shard whose recorded variant range is not the `range` its index owns of
/// `samples` (shards that overlap or leave a gap).
fn check_recorded_range(
    s: &Shard,
    range: &std::ops::Range<u64>,
    samples: u64,
) -> Result<(), MergeError> {
    let recorded = (
        s.manifest["variants"]["first"].as_u64(),
        s.manifest["variants"]["end"].as_u64(),
    );
    if recorded != (Some(range.start), Some(range.end)) {
        return Err(MergeError(format!(
            "{}: shard {} records variants {:?}..{:?}, but shard {} of {} samples is {}..{}: the shards overlap or leave a gap",
            s.dir.display(),
            s.spec,
            recorded.0,
            recorded.1,
            s.spec,
            samples,
            range.start,
            range.end
        )));
    }
    Ok(())
}

/// One shard's `results.bin`, per speed its variants' results, refused when damaged or
/// not the results its manifest describes.
fn read_shard_results(
    s: &Shard,
    range: &std::ops::Range<u64>,
    run: &RebuiltRun,
) -> Result<Vec<Vec<VariantResult>>, MergeError> {
    let (speeds, metrics) = (run.plans.len(), run.layout.len());
    let path = s.dir.join(SHARD_RESULTS);
    let bytes = std::fs::read(&path)
        .map_err(|e| MergeError(format!("cannot read {}: {e}", path.display())))?;
    let head = results_header(run.hash, s.spec, range, speeds, metrics);
    runner::decode_results(
        &bytes,
        SHARD_MAGIC,
        &head,
        range.end - range.start,
        speeds,
        metrics,
    )
    .map_err(|e| {
        MergeError(match e {
            runner::ResultsFileError::Damaged(why) => format!(
                "{}: {SHARD_RESULTS} of shard {} is damaged ({why}): rerun that shard with --force (or copy it again)",
                s.dir.display(),
                s.spec
            ),
            runner::ResultsFileError::Foreign(why) => format!(
                "{}: {SHARD_RESULTS} is not the results of shard {} described in {SHARD_MANIFEST} ({why}): rerun that shard with --force",
                s.dir.display(),
                s.spec
            ),
        })
    })
}

fn first_count(shards: &[Shard]) -> u64 {
    shards.first().map_or(0, |s| s.spec.count)
}

#[cfg(test)]
mod tests {
    use super::ShardSpec;

    #[test]
    fn shards_tile_the_samples() {
        for (n, count) in [(0u64, 1u64), (10, 4), (7, 7), (3, 5), (1000, 3)] {
            let mut next = 0;
            let mut sizes = Vec::new();
            for index in 1..=count {
                let r = ShardSpec { index, count }.range(n);
                assert_eq!(r.start, next, "{index}/{count} of {n}");
                next = r.end;
                sizes.push(r.end - r.start);
            }
            assert_eq!(next, n);
            // Sizes differ by at most one variant.
            assert!(sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 1);
        }
        assert!("0/4".parse::<ShardSpec>().is_err());
        assert!("5/4".parse::<ShardSpec>().is_err());
        assert!("2-4".parse::<ShardSpec>().is_err());
        assert_eq!(
            "2/4".parse::<ShardSpec>(),
            Ok(ShardSpec { index: 2, count: 4 })
        );
    }
}
