//! The output folder: `--out` naming a file, a folder of unrelated files (`/` among
//! them) or a folder with a symbolic link where valvetol writes is refused before
//! anything is written, with or without `--force`; a full disk fails honestly, leaves no
//! temporary file, keeps the finished chunks, and `--resume` finishes the run once there
//! is space; numbers in `variants.csv` are the shortest text that reads back exactly.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

const EXE: &str = env!("CARGO_BIN_EXE_valvetol");

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("valvetol_outdir_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

fn study(dir: &Path, samples: usize) -> PathBuf {
    let text = common::stiff_direct_acting("[1000, 2000]", "{ nominal = 200, tol = 10 }", "")
        .replacen("samples = 16", &format!("samples = {samples}"), 1);
    let p = dir.join("study.toml");
    std::fs::write(&p, text).expect("study file");
    p
}

fn run(study: &Path, out: &Path, extra: &[&str]) -> (i32, String) {
    let o = Command::new(EXE)
        .arg("run")
        .arg(study)
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--backend", "cpu"])
        .args(extra)
        .output()
        .expect("valvetol");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

/// Every file under `dir`, as relative paths (links not followed).
fn listing(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(read) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in read.flatten() {
            let p = e.path();
            out.push(p.strip_prefix(dir).unwrap().display().to_string());
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                stack.push(p);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_file_or_a_folder_of_unrelated_files_is_refused() {
    let dir = scratch("foreign");
    let study = study(&dir, 4);
    // --out naming a regular file.
    let file = dir.join("notes.txt");
    std::fs::write(&file, "mine").unwrap();
    let (code, err) = run(&study, &file, &[]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("is a file, not a folder"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine");

    // A folder holding someone's files (here the study folder itself), with and without
    // --force: refused, nothing written into it.
    let before = listing(&dir);
    for extra in [&[][..], &["--force"][..], &["--resume"][..]] {
        let (code, err) = run(&study, &dir, extra);
        assert_eq!(code, 1, "{extra:?}: {err}");
        assert!(
            err.contains("not a valvetol output folder") && err.contains("notes.txt"),
            "{extra:?}: {err}"
        );
        assert_eq!(
            listing(&dir),
            before,
            "{extra:?}: the folder was written into"
        );
    }
    // `--out /` (as root it could be written to): refused the same way.
    let root_before = listing_top(Path::new("/"));
    let (code, err) = run(&study, Path::new("/"), &["--force"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("not a valvetol output folder"), "{err}");
    assert_eq!(listing_top(Path::new("/")), root_before);
    // merge into such a folder too.
    let o = Command::new(EXE)
        .args(["merge", "nowhere", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a valvetol output folder"));
    // An empty folder and a folder of an earlier run are fine.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    assert_eq!(run(&study, &empty, &[]).0, 0);
    assert_eq!(run(&study, &empty, &["--force"]).0, 0);
    let _ = std::fs::remove_dir_all(&dir);
}

fn listing_top(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[cfg(unix)]
#[test]
fn a_symbolic_link_in_the_output_folder_is_never_followed() {
    let dir = scratch("links");
    let study = study(&dir, 4);
    let out = dir.join("out");
    assert_eq!(run(&study, &out, &[]).0, 0);
    let elsewhere = dir.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::fs::write(elsewhere.join("keep.csv"), "precious").unwrap();
    for name in ["traces", "partial", "variants.csv", "report.html"] {
        let link = out.join(name);
        let was_dir = link.is_dir();
        if was_dir {
            std::fs::remove_dir_all(&link).unwrap();
        } else {
            let _ = std::fs::remove_file(&link);
        }
        let target = if name.contains('.') {
            elsewhere.join("keep.csv")
        } else {
            elsewhere.clone()
        };
        std::os::unix::fs::symlink(&target, &link).unwrap();
        for extra in [&["--force"][..], &["--resume"][..]] {
            let (code, err) = run(&study, &out, extra);
            assert_eq!(code, 1, "{name} {extra:?}: {err}");
            assert!(
                err.contains("symbolic link") && err.contains(&link.display().to_string()),
                "{name} {extra:?}: {err}"
            );
        }
        assert_eq!(listing(&elsewhere), vec!["keep.csv".to_string()], "{name}");
        assert_eq!(
            std::fs::read_to_string(elsewhere.join("keep.csv")).unwrap(),
            "precious"
        );
        std::fs::remove_file(&link).unwrap();
    }
    // A link inside traces/.
    assert_eq!(run(&study, &out, &["--force"]).0, 0);
    let inner = out.join("traces").join("index.json");
    std::fs::remove_file(&inner).unwrap();
    std::os::unix::fs::symlink(elsewhere.join("keep.csv"), &inner).unwrap();
    let (code, err) = run(&study, &out, &["--force"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("symbolic link"), "{err}");
    assert_eq!(
        std::fs::read_to_string(elsewhere.join("keep.csv")).unwrap(),
        "precious"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_held_folder_is_refused_naming_the_holder() {
    // A lock held by another process (here this test, through the same flock) refuses
    // the run with exit 1 and quotes the holder the lock file names.
    let dir = scratch("held");
    let study = study(&dir, 4);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(true)
        .write(true)
        .open(out.join(".valvetol.lock"))
        .unwrap();
    assert!(fs4::fs_std::FileExt::try_lock_exclusive(&lock).expect("lock"));
    std::fs::write(
        out.join(".valvetol.lock"),
        "process 4242, `valvetol run x`\n",
    )
    .unwrap();
    let (code, err) = run(&study, &out, &[]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("process 4242, `valvetol run x`"), "{err}");
    drop(lock);
    let (code, err) = run(&study, &out, &[]);
    assert_eq!(code, 0, "released: {err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn csv_numbers_are_the_shortest_text_that_reads_back() {
    use valvetol::report::fmt;
    // Positional where it is short (what variants.csv always held for such numbers).
    for (x, text) in [
        (0.0, "0"),
        (0.25, "0.25"),
        (4000.0, "4000"),
        (-1.5e-3, "-0.0015"),
        (3.000030517578125, "3.000030517578125"),
        (1e15, "1000000000000000"),
    ] {
        assert_eq!(fmt(x), text);
    }
    // Scientific where positional notation would run to hundreds of digits.
    for (x, text) in [
        (1e300, "1e300"),
        (-2.5e-300, "-2.5e-300"),
        (8.6e-78, "8.6e-78"),
        (1e16, "1e16"),
        (f64::MAX, "1.7976931348623157e308"),
        (f64::MIN_POSITIVE, "2.2250738585072014e-308"),
    ] {
        assert_eq!(fmt(x), text);
    }
    assert_eq!(fmt(f64::NAN), "");
    assert_eq!(fmt(f64::INFINITY), "inf");
    // Every finite f64 reads back to itself bit for bit, in at most 24 characters
    // (17 significant digits, sign, point, exponent): a sweep over bit patterns.
    let mut bits: u64 = 0x9e37_79b9_7f4a_7c15;
    for _ in 0..200_000 {
        bits = bits
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let x = f64::from_bits(bits);
        if !x.is_finite() {
            continue;
        }
        let t = fmt(x);
        assert!(t.len() <= 24, "{x:e}: {t}");
        let back: f64 = t.parse().unwrap();
        assert_eq!(back.to_bits(), x.to_bits(), "{t}");
    }
}

/// Mounts a tmpfs of `size` at `dir`; `false` (with the reason printed) where mounting is
/// not permitted. CI runs as root, where it must work.
fn mount_tmpfs(dir: &Path, size: &str) -> bool {
    let o = Command::new("mount")
        .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
        .arg(dir)
        .output();
    match o {
        Ok(o) if o.status.success() => true,
        other => {
            let why = match other {
                Ok(o) => String::from_utf8_lossy(&o.stderr).trim().to_string(),
                Err(e) => e.to_string(),
            };
            let root = Command::new("id")
                .arg("-u")
                .output()
                .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
            assert!(
                !(root && std::env::var("CI").is_ok_and(|v| v == "true")),
                "CI=true as root and mount -t tmpfs failed: {why}"
            );
            eprintln!("skipping the full-disk test: cannot mount a tmpfs ({why})");
            false
        }
    }
}

#[test]
fn a_full_disk_fails_cleanly_and_the_run_resumes_once_there_is_space() {
    let dir = scratch("full");
    let study = study(&dir, 24);
    let whole = dir.join("whole");
    assert_eq!(run(&study, &whole, &[]).0, 0);
    let reference = std::fs::read(whole.join("variants.csv")).unwrap();
    // The chunks of 24 variants fit in a few kB; variants.csv and the histories need
    // far more than the 256 kB of this disk.
    let disk = dir.join("disk");
    std::fs::create_dir_all(&disk).unwrap();
    if !mount_tmpfs(&disk, "256k") {
        return;
    }
    let out = disk.join("out");
    let (code, err) = run(&study, &out, &["--chunk-variants", "8"]);
    let unmount = || {
        Command::new("umount").arg(&disk).status().ok();
    };
    let left = listing(&out);
    if code != 1 || !err.contains("No space left") {
        unmount();
        panic!("expected a full-disk error (exit 1), got {code}: {err}");
    }
    let temporaries: Vec<&String> = left
        .iter()
        .filter(|f| f.ends_with(".partial") || f.contains("staged"))
        .collect();
    let chunks = left
        .iter()
        .filter(|f| f.starts_with("partial/chunk_"))
        .count();
    let resumable = err.contains("--resume");
    // Space again: the same disk made larger.
    let grown = Command::new("mount")
        .args(["-o", "remount,size=64m"])
        .arg(&disk)
        .status()
        .is_ok_and(|s| s.success());
    let (code2, err2) = run(&study, &out, &["--chunk-variants", "8", "--resume"]);
    let resumed = std::fs::read(out.join("variants.csv")).ok();
    unmount();
    assert!(
        temporaries.is_empty(),
        "temporary files left: {temporaries:?}"
    );
    assert_eq!(chunks, 3, "the 3 finished chunks are kept: {left:?}");
    assert!(resumable, "the error does not say how to resume: {err}");
    assert!(grown, "remount failed");
    assert_eq!(code2, 0, "{err2}");
    assert!(err2.contains("resumed: 24 of 24 variants"), "{err2}");
    assert!(
        resumed.as_deref() == Some(&reference[..]),
        "variants.csv differs"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
