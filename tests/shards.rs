//! Shards and merge: `valvetol run --shard I/N` on each of N slices of the variants, then
//! `valvetol merge`, gives the `variants.csv` of a single run byte for byte and its
//! `summary.json` except the run-specific fields (`merge::RUN_SPECIFIC_FIELDS`); a rerun
//! shard merges the same; shards of different runs, a missing shard, a duplicated one and
//! an unfinished one are refused with an error naming the folder and the mismatch; a
//! shard resumes from its own chunks.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use valvetol::merge::RUN_SPECIFIC_FIELDS;

const EXE: &str = env!("CARGO_BIN_EXE_valvetol");

/// 26 variants (not a multiple of 4: shards of 6 and 7) at two speeds, with one criterion
/// so that verdicts are compared too.
const SAMPLES: usize = 26;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("valvetol_shards_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

fn study(dir: &Path, name: &str, preload: &str) -> PathBuf {
    let criterion = r#"
[[criteria]]
name = "no contact loss"
event = "cam_contact_loss"
below = 0.2
"#;
    let text = common::stiff_direct_acting("[1000, 2000]", preload, criterion).replacen(
        "samples = 16",
        &format!("samples = {SAMPLES}"),
        1,
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).expect("study file");
    p
}

const PRELOAD: &str = "{ nominal = 200, tol = 10 }";

/// Runs valvetol; returns (exit code, stderr).
fn valvetol(args: &[String]) -> (i32, String) {
    let o = Command::new(EXE).args(args).output().expect("valvetol");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

fn ok(args: &[String]) -> String {
    let (code, stderr) = valvetol(args);
    assert_eq!(code, 0, "{args:?}: {stderr}");
    stderr
}

fn run_args(study: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    run_args_on("cpu", study, out, extra)
}

fn run_args_on(backend: &str, study: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a = vec![
        "run".to_string(),
        study.display().to_string(),
        "--out".into(),
        out.display().to_string(),
        "--quiet".into(),
        "--backend".into(),
        backend.into(),
    ];
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

fn merge_args(shards: &[&Path], out: &Path) -> Vec<String> {
    let mut a = vec!["merge".to_string()];
    a.extend(shards.iter().map(|p| p.display().to_string()));
    a.extend(["--out".to_string(), out.display().to_string()]);
    a
}

/// summary.json without the documented run-specific fields.
fn summary_without_run_fields(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    let o = v.as_object_mut().expect("object");
    for k in RUN_SPECIFIC_FIELDS {
        o.remove(k);
    }
    v
}

fn shard_dirs(dir: &Path, n: usize) -> Vec<PathBuf> {
    (1..=n).map(|i| dir.join(format!("shard_{i}"))).collect()
}

/// Runs shards 1..=n of `study` into `dir/shard_I`, `extra` added to each.
fn run_shards(study: &Path, dirs: &[PathBuf], extra: &[&str]) {
    let n = dirs.len();
    for (i, d) in dirs.iter().enumerate() {
        let spec = format!("{}/{n}", i + 1);
        let mut e = vec!["--shard", spec.as_str()];
        e.extend_from_slice(extra);
        let note = ok(&run_args(study, d, &e));
        assert!(note.contains(&format!("shard {spec}")), "{note}");
    }
}

#[test]
fn four_shards_merge_to_the_single_run_and_a_rerun_shard_merges_the_same() {
    let dir = scratch("four");
    let study = study(&dir, "study", PRELOAD);
    let whole = dir.join("whole");
    ok(&run_args(&study, &whole, &[]));

    let dirs = shard_dirs(&dir, 4);
    run_shards(&study, &dirs, &[]);
    for d in &dirs {
        // A shard is not a finished run: no summary, no report.
        assert!(d.join("shard.json").exists() && d.join("results.bin").exists());
        for f in ["summary.json", "variants.csv", "report.html", "partial"] {
            assert!(!d.join(f).exists(), "{} holds {f}", d.display());
        }
    }
    let merged = dir.join("merged");
    // Given out of order: the merge sorts by shard index.
    let order: Vec<&Path> = [3, 0, 2, 1].iter().map(|&i| dirs[i].as_path()).collect();
    let note = ok(&merge_args(&order, &merged));
    assert!(note.contains("merged 4 shard(s), 26 variants"), "{note}");

    let csv = |d: &Path| std::fs::read(d.join("variants.csv")).expect("variants.csv");
    assert!(
        csv(&whole) == csv(&merged),
        "merged variants.csv differs from the single run's"
    );
    // 26 variants × 2 speeds + the header.
    assert_eq!(
        String::from_utf8(csv(&merged))
            .expect("utf8")
            .lines()
            .count(),
        SAMPLES * 2 + 1
    );
    assert_eq!(
        summary_without_run_fields(&whole),
        summary_without_run_fields(&merged),
        "merged summary.json differs from the single run's beyond the run-specific fields"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("summary.json")).unwrap())
            .unwrap();
    let shards = s["shards"].as_array().expect("shards listed");
    let ranges: Vec<_> = shards.iter().map(|x| x["variants"].clone()).collect();
    assert_eq!(
        ranges,
        [[0, 6], [6, 13], [13, 19], [19, 26]]
            .iter()
            .map(|r| serde_json::json!(r))
            .collect::<Vec<_>>()
    );
    for f in [
        "report.html",
        "summary.md",
        "criteria.xml",
        "traces/index.json",
    ] {
        assert!(merged.join(f).exists(), "merge wrote no {f}");
    }
    let md = std::fs::read_to_string(merged.join("summary.md")).expect("summary.md");
    assert!(md.contains("merged from 4 shards"), "{md}");

    // A shard that failed (its shard.json gone) is refused, then rerun and merged again.
    std::fs::remove_file(dirs[1].join("shard.json")).unwrap();
    let (code, err) = valvetol(&merge_args(
        &dirs.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
        &dir.join("nope"),
    ));
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains(&dirs[1].display().to_string()) && err.contains("no shard.json"),
        "{err}"
    );
    ok(&run_args(&study, &dirs[1], &["--shard", "2/4", "--force"]));
    // A finished shard is not silently overwritten.
    let (code, err) = valvetol(&run_args(&study, &dirs[1], &["--shard", "2/4"]));
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("finished shard") && err.contains("--force"),
        "{err}"
    );
    let again = dir.join("again");
    ok(&merge_args(
        &dirs.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
        &again,
    ));
    assert!(
        csv(&whole) == csv(&again),
        "rerun shard: variants.csv differs"
    );
    assert_eq!(
        summary_without_run_fields(&whole),
        summary_without_run_fields(&again)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shards_of_different_runs_and_incomplete_sets_are_refused() {
    let dir = scratch("refused");
    let study_a = study(&dir, "a", PRELOAD);
    let study_b = study(&dir, "b", "{ nominal = 200, tol = 12 }");
    // Two shards of 1/2 and 2/2 of a run, and a 2/2 of a different seed and study.
    let a1 = dir.join("a1");
    let a2 = dir.join("a2");
    let seed8 = dir.join("seed8");
    let other = dir.join("other");
    ok(&run_args(&study_a, &a1, &["--shard", "1/2"]));
    ok(&run_args(&study_a, &a2, &["--shard", "2/2"]));
    ok(&run_args(
        &study_a,
        &seed8,
        &["--shard", "2/2", "--seed", "8"],
    ));
    ok(&run_args(&study_b, &other, &["--shard", "2/2"]));
    let out = dir.join("out");
    let refused = |dirs: &[&Path], texts: &[&str]| {
        let (code, err) = valvetol(&merge_args(dirs, &out));
        assert_eq!(code, 1, "{dirs:?}: {err}");
        for t in texts {
            assert!(err.contains(t), "{dirs:?}: expected {t:?} in: {err}");
        }
        assert!(!out.join("summary.json").exists());
    };
    let seed8_s = seed8.display().to_string();
    let other_s = other.display().to_string();
    let a2_s = a2.display().to_string();
    refused(&[&a1, &seed8], &[&seed8_s, "different run", "seed 8 vs 7"]);
    refused(
        &[&a1, &other],
        &[&other_s, "different run", "study text differs"],
    );
    refused(&[&a1], &["shard 2/2 missing"]);
    refused(&[&a1, &a2, &a2], &["shard 2/2 is given twice", &a2_s]);
    // An interrupted shard: partial/ but no shard.json.
    let cut = dir.join("cut");
    std::fs::create_dir_all(cut.join("partial")).unwrap();
    std::fs::write(cut.join("partial/manifest.json"), "{}").unwrap();
    refused(&[&a1, &cut], &["unfinished shard", "--resume"]);
    // A full run is not a shard.
    let whole = dir.join("whole");
    ok(&run_args(&study_a, &whole, &["--samples", "4"]));
    refused(&[&a1, &whole], &["not a shard"]);
    // And the good pair merges.
    ok(&merge_args(&[&a2, &a1], &out));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_shard_resumes_from_its_own_chunks() {
    // The library path of `run --shard 2/3 --resume`: a shard's range checkpointed in
    // chunks of 2, then resumed, reads every chunk back and equals the same variants of
    // the whole run bit for bit (a variant's result depends only on seed and index).
    use valvetol::merge::ShardSpec;
    use valvetol::runner::{self, Backend, Checkpoint};
    let text = common::stiff_direct_acting("1000", PRELOAD, "").replacen(
        "samples = 16",
        "samples = 10",
        1,
    );
    let s = common::parse(&text);
    let whole = runner::run_on(s.clone(), &Backend::Cpu, &|_, _| {}).expect("run");
    let range = ShardSpec { index: 2, count: 3 }.range(10);
    assert_eq!(range, 3..6);
    let dir = scratch("resume").join("partial");
    let mut ck = Checkpoint {
        dir: dir.clone(),
        resume: false,
        chunk_variants: Some(2),
    };
    let first = runner::run_range(
        s.clone(),
        &Backend::Cpu,
        &|_, _| {},
        Some(&ck),
        range.clone(),
    )
    .expect("shard");
    assert_eq!(first.resumed_variants, 0);
    ck.resume = true;
    let again = runner::run_range(s, &Backend::Cpu, &|_, _| {}, Some(&ck), range.clone())
        .expect("resumed shard");
    assert_eq!(
        again.resumed_variants, 3,
        "all 3 variants read back from 2 chunks"
    );
    let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
    for out in [&first, &again] {
        assert_eq!(out.variants[0].draw.index, 3);
        for (k, r) in out.results[0].iter().enumerate() {
            let w = &whole.results[0][range.start as usize + k];
            assert_eq!(r.status, w.status);
            assert_eq!(bits(&r.metrics), bits(&w.metrics));
        }
    }
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

/// A GPU shard that fell back to the CPU (its device lost before the first batch:
/// `VALVETOL_GPU_FAULT=lose_device_at=0`) records backend `gpu+cpu`; it is still a shard
/// of the GPU run and merges with a pure-GPU shard. The merged run says `gpu+cpu`, carries
/// the shard's warning, and its fallen-back variants are the CPU backend's byte for byte.
/// Needs a wgpu adapter (lavapipe in CI): with `CI=true` a missing one fails the test.
#[test]
fn a_gpu_shard_that_fell_back_merges_with_the_gpu_shards() {
    if common::gpu_context().is_none() {
        return;
    }
    let dir = scratch("fallback");
    let study = study(&dir, "study", PRELOAD);
    let gpu_args = |out: &Path, shard: &str| run_args_on("gpu", &study, out, &["--shard", shard]);
    let (s1, s2) = (dir.join("s1"), dir.join("s2"));
    let o = Command::new(EXE)
        .args(gpu_args(&s1, "1/2"))
        .env("VALVETOL_GPU_FAULT", "lose_device_at=0")
        .output()
        .expect("valvetol");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    ok(&gpu_args(&s2, "2/2"));
    let manifest = |d: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("shard.json")).unwrap()).unwrap()
    };
    assert_eq!(manifest(&s1)["backend"], "gpu+cpu");
    assert_eq!(manifest(&s2)["backend"], "gpu");

    let merged = dir.join("merged");
    ok(&merge_args(&[&s1, &s2], &merged));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["backend"], "gpu+cpu");
    let warned = s["warnings"]
        .as_array()
        .expect("warnings")
        .iter()
        .any(|w| w.as_str().is_some_and(|w| w.starts_with("shard 1/2:")));
    assert!(warned, "{}", s["warnings"]);
    assert_eq!(s["shards"][0]["backend"], "gpu+cpu");

    // Shard 1's variants (0..13) at both speeds came from the CPU backend: the same rows as
    // a CPU run of the whole study; shard 2's rows are the GPU's (f32), not compared here.
    let whole = dir.join("whole");
    ok(&run_args(&study, &whole, &[]));
    let rows = |d: &Path| -> Vec<String> {
        std::fs::read_to_string(d.join("variants.csv"))
            .unwrap()
            .lines()
            .map(str::to_string)
            .collect()
    };
    let (m, w) = (rows(&merged), rows(&whole));
    assert_eq!(m.len(), w.len());
    let first = |r: &str| r.split(',').next().unwrap_or_default().parse::<usize>();
    let mut compared = 0;
    for (a, b) in m.iter().zip(&w).skip(1) {
        if first(a).is_ok_and(|i| i < SAMPLES / 2) {
            assert_eq!(a, b);
            compared += 1;
        }
    }
    assert_eq!(compared, SAMPLES, "13 variants × 2 speeds compared");
    let _ = std::fs::remove_dir_all(&dir);
}
