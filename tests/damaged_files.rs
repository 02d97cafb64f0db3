//! Damaged files: one flipped bit anywhere in a binary file valvetol wrote — a checkpoint
//! chunk in `partial/`, a shard's `results.bin` — is found by its checksum. A damaged
//! chunk is integrated again on `--resume` (its inputs are known; every intact chunk is
//! still read back) and the run ends with the uninterrupted `variants.csv`; a damaged
//! shard is refused by `merge` with exit 1 naming the shard folder and the file. A
//! `variants.csv` cut, edited or taken from another run, and a `summary.json` whose
//! verdicts were edited, are refused by `valvetol report`, naming the file.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use valvetol::runner::{self, Backend, Checkpoint};

const EXE: &str = env!("CARGO_BIN_EXE_valvetol");

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("valvetol_damaged_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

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

fn flip(path: &Path, byte: usize, bit: u8) {
    let mut b = std::fs::read(path).expect("file");
    b[byte] ^= 1 << bit;
    std::fs::write(path, b).expect("write");
}

/// Byte positions of each class in a results file of `len` bytes with `words` header
/// words: the magic, the checksum field, a header word, the first status byte, a metric
/// byte in the middle, the last byte.
fn positions(len: usize, words: usize) -> Vec<(&'static str, usize)> {
    let head = 12 + 8 * words;
    vec![
        ("magic", 3),
        ("checksum", 9),
        ("header word", 12 + 8 + 2),
        ("first status byte", head),
        ("payload", head + (len - head) / 2),
        ("last byte", len - 1),
    ]
}

const TEXT_SAMPLES: &str = "samples = 12";

fn study_text() -> String {
    common::stiff_direct_acting("[1000, 2000]", "{ nominal = 200, tol = 10 }", "").replacen(
        "samples = 16",
        TEXT_SAMPLES,
        1,
    )
}

fn bits(out: &runner::RunOutput) -> Vec<Vec<(String, Vec<u64>)>> {
    out.results
        .iter()
        .map(|s| {
            s.iter()
                .map(|r| {
                    (
                        r.status.as_str().to_string(),
                        r.metrics.iter().map(|x| x.to_bits()).collect(),
                    )
                })
                .collect()
        })
        .collect()
}

#[test]
fn a_damaged_checkpoint_chunk_is_integrated_again_and_the_rest_read_back() {
    let s = common::parse(&study_text());
    let plain = runner::run_on(s.clone(), &Backend::Cpu, &|_, _| {}).expect("run");
    let dir = scratch("chunk").join("partial");
    let mut ck = Checkpoint {
        dir: dir.clone(),
        resume: false,
        chunk_variants: Some(4),
    };
    runner::run_checkpointed(s.clone(), &Backend::Cpu, &|_, _| {}, Some(&ck)).expect("run");
    let chunk = dir.join("chunk_0000000004.bin");
    let pristine = std::fs::read(&chunk).expect("chunk 4..8");
    ck.resume = true;
    // Header words of a chunk: hash, index, first, count, speeds, metrics.
    for (class, at) in positions(pristine.len(), 6) {
        for bit in [0, 7] {
            std::fs::write(&chunk, &pristine).unwrap();
            flip(&chunk, at, bit);
            let again = runner::run_checkpointed(s.clone(), &Backend::Cpu, &|_, _| {}, Some(&ck))
                .expect("a damaged chunk does not stop the resume");
            let ctx = format!("{class} (byte {at}, bit {bit})");
            // The two intact chunks of 4 are read back, the damaged one recomputed.
            assert_eq!(again.resumed_variants, 8, "{ctx}");
            assert!(
                again
                    .warnings
                    .iter()
                    .any(|w| w.contains("chunk_0000000004.bin") && w.contains("damaged")),
                "{ctx}: {:?}",
                again.warnings
            );
            assert_eq!(bits(&again), bits(&plain), "{ctx}: results differ");
            // The recomputed chunk was written again, intact.
            assert_eq!(std::fs::read(&chunk).unwrap(), pristine, "{ctx}");
        }
    }
    // A chunk cut short (a copy that stopped) is damaged too.
    std::fs::write(&chunk, &pristine[..pristine.len() - 5]).unwrap();
    let again = runner::run_checkpointed(s, &Backend::Cpu, &|_, _| {}, Some(&ck)).expect("resume");
    assert_eq!(again.resumed_variants, 8);
    assert_eq!(bits(&again), bits(&plain));
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

#[test]
fn a_resumed_command_line_run_recomputes_a_damaged_chunk() {
    let dir = scratch("cli_chunk");
    let study = dir.join("study.toml");
    std::fs::write(&study, study_text()).unwrap();
    let args = |out: &Path, extra: &[&str]| {
        let mut a: Vec<String> = [
            "run",
            &study.display().to_string(),
            "--out",
            &out.display().to_string(),
            "--quiet",
            "--backend",
            "cpu",
            "--chunk-variants",
            "4",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let whole = dir.join("whole");
    ok(&args(&whole, &[]));
    // An interrupted run's chunks, made by the library path into the folder's partial/.
    let cut = dir.join("cut");
    let s = valvetol::study::Study::load(&study).unwrap();
    let ck = Checkpoint {
        dir: cut.join("partial"),
        resume: false,
        chunk_variants: Some(4),
    };
    runner::run_checkpointed(s, &Backend::Cpu, &|_, _| {}, Some(&ck)).unwrap();
    flip(&cut.join("partial/chunk_0000000008.bin"), 40, 3);
    let note = ok(&args(&cut, &["--resume"]));
    assert!(
        note.contains("chunk_0000000008.bin") && note.contains("damaged"),
        "{note}"
    );
    assert!(note.contains("resumed: 8 of 12 variants"), "{note}");
    assert!(
        std::fs::read(whole.join("variants.csv")).unwrap()
            == std::fs::read(cut.join("variants.csv")).unwrap(),
        "variants.csv differs after recomputing the damaged chunk"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn merge_refuses_a_damaged_shard_naming_its_folder_and_file() {
    let dir = scratch("shard");
    let study = dir.join("study.toml");
    std::fs::write(&study, study_text()).unwrap();
    let shard = |i: usize| {
        let d = dir.join(format!("shard_{i}"));
        ok(&[
            "run".to_string(),
            study.display().to_string(),
            "--out".into(),
            d.display().to_string(),
            "--quiet".into(),
            "--backend".into(),
            "cpu".into(),
            "--shard".into(),
            format!("{i}/2"),
        ]);
        d
    };
    let (a, b) = (shard(1), shard(2));
    let merge = |out: &Path| {
        valvetol(&[
            "merge".to_string(),
            a.display().to_string(),
            b.display().to_string(),
            "--out".into(),
            out.display().to_string(),
            "--force".into(),
        ])
    };
    let good = dir.join("good");
    let (code, err) = merge(&good);
    assert_eq!(code, 0, "{err}");
    let reference = std::fs::read(good.join("variants.csv")).unwrap();
    let results = b.join("results.bin");
    let pristine = std::fs::read(&results).unwrap();
    // Header words of results.bin: hash, index, count, first, variants, speeds, metrics.
    for (class, at) in positions(pristine.len(), 7) {
        std::fs::write(&results, &pristine).unwrap();
        flip(&results, at, 5);
        let out = dir.join("bad");
        let (code, err) = merge(&out);
        let ctx = format!("{class} (byte {at})");
        assert_eq!(code, 1, "{ctx}: {err}");
        assert!(
            err.contains(&b.display().to_string())
                && err.contains("results.bin")
                && err.contains("damaged"),
            "{ctx}: {err}"
        );
        assert!(!out.join("summary.json").exists(), "{ctx}");
    }
    // Restored, it merges to the same bytes again.
    std::fs::write(&results, &pristine).unwrap();
    let again = dir.join("again");
    assert_eq!(merge(&again).0, 0);
    assert!(std::fs::read(again.join("variants.csv")).unwrap() == reference);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn report_refuses_a_variants_csv_or_summary_that_does_not_belong_to_the_run() {
    let dir = scratch("report");
    let criterion =
        "\n[[criteria]]\nname = \"no contact loss\"\nevent = \"cam_contact_loss\"\nbelow = 0.2\n";
    let text =
        common::stiff_direct_acting("[1000, 2000]", "{ nominal = 200, tol = 10 }", criterion)
            .replacen("samples = 16", TEXT_SAMPLES, 1);
    let study = dir.join("study.toml");
    std::fs::write(&study, text).unwrap();
    let run = |out: &Path, seed: &str| {
        ok(&[
            "run".to_string(),
            study.display().to_string(),
            "--out".into(),
            out.display().to_string(),
            "--quiet".into(),
            "--backend".into(),
            "cpu".into(),
            "--seed".into(),
            seed.into(),
        ])
    };
    let (run_a, run_b) = (dir.join("a"), dir.join("b"));
    run(&run_a, "7");
    run(&run_b, "8");
    let report = |d: &Path| valvetol(&["report".to_string(), d.display().to_string()]);
    assert_eq!(report(&run_a).0, 0, "an untouched run re-renders");
    let csv = run_a.join("variants.csv");
    let pristine = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = pristine.lines().collect();
    // 12 variants × 2 speeds.
    assert_eq!(lines.len(), 1 + 24);
    let cut: String = lines[..1 + 6].iter().map(|l| format!("{l}\n")).collect();
    let mut one_less = lines.clone();
    one_less.remove(5);
    let one_less: String = one_less.iter().map(|l| format!("{l}\n")).collect();
    let edited = pristine.replacen(",ok,", ",diverged,", 1);
    let other = std::fs::read_to_string(run_b.join("variants.csv")).unwrap();
    for (what, bad, rows) in [
        ("cut to 6 rows", cut, "6 rows"),
        ("a row deleted", one_less, "23 rows"),
        ("a status edited", edited, "24 rows"),
        ("another run's file", other, "24 rows"),
    ] {
        std::fs::write(&csv, bad).unwrap();
        let (code, err) = report(&run_a);
        assert_eq!(code, 1, "{what}: {err}");
        assert!(
            err.contains(&csv.display().to_string())
                && err.contains(rows)
                && err.contains("24 rows"),
            "{what}: {err}"
        );
    }
    std::fs::write(&csv, &pristine).unwrap();
    assert_eq!(report(&run_a).0, 0);

    // A verdict edited in summary.json, overall or of a criterion.
    let sp = run_a.join("summary.json");
    let summary = std::fs::read_to_string(&sp).unwrap();
    let v: serde_json::Value = serde_json::from_str(&summary).unwrap();
    let overall = v["overall_verdict"].as_str().unwrap().to_string();
    let forged = if overall == "PASS" { "FAIL" } else { "PASS" };
    let mut w = v.clone();
    w["overall_verdict"] = forged.into();
    std::fs::write(&sp, serde_json::to_string_pretty(&w).unwrap()).unwrap();
    let (code, err) = report(&run_a);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains(&sp.display().to_string()) && err.contains("overall_verdict"),
        "{err}"
    );
    let mut w = v.clone();
    w["criteria"][0]["verdict"] = forged.into();
    w["overall_verdict"] = forged.into();
    std::fs::write(&sp, serde_json::to_string_pretty(&w).unwrap()).unwrap();
    let (code, err) = report(&run_a);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("no contact loss"), "{err}");
    std::fs::write(&sp, &summary).unwrap();
    assert_eq!(report(&run_a).0, 0);
    let _ = std::fs::remove_dir_all(&dir);
}
