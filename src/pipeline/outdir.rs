//! The output folder of a run, a shard or a merge: what valvetol agrees to write into,
//! and who holds it.
//!
//! Contract: [`OutputFolder::claim`] is called before anything is written into `--out
//! DIR`. It refuses
//! - a path that is a file (or anything but a folder);
//! - a non-empty folder that is not a valvetol output folder: one holding entries that
//!   valvetol never writes and none of the files that mark a run, a shard or an
//!   interrupted run ([`MARKERS`]) — so `--out /` or `--out ~/Documents` are refused, with
//!   or without `--force`;
//! - a folder where any name valvetol writes (`traces`, `partial`, `variants.csv`, …, also
//!   inside `traces/` and `partial/`) is a symbolic link: valvetol never writes through a
//!   link, so a run cannot write (or `--force` remove) anything outside its folder;
//! - a folder another valvetol process holds: the claim takes an exclusive lock
//!   (`flock`) on `DIR/.valvetol.lock`, held until the claim is dropped at the end of the
//!   command, and a second `run`, `--resume` or `merge` into the same folder exits 1
//!   naming the process that holds it (its id and command line, written into the lock
//!   file).
//!
//! Once the lock is held, temporary files left by a killed process (`*.partial`, the
//! staged `summary.json`) are removed: nothing else can be writing them.

use std::fs::File;
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file inside an output folder.
pub const LOCK_FILE: &str = ".valvetol.lock";

/// Files whose presence makes a folder a valvetol output folder (written by a run, a shard
/// or a merge; `partial` by an interrupted run).
pub const MARKERS: [&str; 6] = [
    "summary.json",
    "variants.csv",
    "shard.json",
    "results.bin",
    "partial",
    LOCK_FILE,
];

/// Every name valvetol writes at the top of an output folder (besides temporaries ending
/// in `.partial`).
pub const WRITTEN: [&str; 11] = [
    "summary.json",
    "variants.csv",
    "shard.json",
    "results.bin",
    "partial",
    LOCK_FILE,
    "traces",
    "report.html",
    "summary.md",
    "criteria.xml",
    STAGED_SUMMARY,
];

/// Why an output folder cannot be used.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct FolderError(pub String);

/// An output folder held by this process (see the module contract).
#[derive(Debug)]
pub struct OutputFolder {
    dir: PathBuf,
    /// Holds the `flock` while alive.
    _lock: File,
}

impl OutputFolder {
    /// Checks, creates and locks `dir` (see the module contract); `command` is written
    /// into the lock file, for the message another process gets.
    ///
    /// # Errors
    /// [`FolderError`] naming the path and what is wrong with it.
    pub fn claim(dir: &Path, command: &str) -> Result<OutputFolder, FolderError> {
        check_folder(dir)?;
        std::fs::create_dir_all(dir)
            .map_err(|e| FolderError(format!("cannot create {}: {e}", dir.display())))?;
        let lock = lock(dir, command)?;
        remove_temporaries(dir);
        Ok(OutputFolder {
            dir: dir.to_path_buf(),
            _lock: lock,
        })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

fn is_temporary(name: &str) -> bool {
    name.ends_with(".partial") || name == STAGED_SUMMARY
}

/// The checks that need no lock: a folder (or nothing yet), of valvetol's, without links.
fn check_folder(dir: &Path) -> Result<(), FolderError> {
    let meta = match std::fs::metadata(dir) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // A dangling link would be created through: refuse it too.
            if std::fs::symlink_metadata(dir).is_ok() {
                return Err(FolderError(format!(
                    "{} is a symbolic link to a folder that does not exist: give a real folder for --out",
                    dir.display()
                )));
            }
            return Ok(());
        }
        Err(e) => return Err(FolderError(format!("cannot read {}: {e}", dir.display()))),
    };
    if !meta.is_dir() {
        return Err(FolderError(format!(
            "{} is a file, not a folder: --out names the folder the run's outputs go into (give a new or empty folder)",
            dir.display()
        )));
    }
    let entries = names(dir)?;
    let ours = |n: &String| WRITTEN.contains(&n.as_str()) || is_temporary(n);
    let marked = entries.iter().any(|n| MARKERS.contains(&n.as_str()));
    let foreign: Vec<&String> = entries.iter().filter(|n| !ours(n)).collect();
    if !marked && !foreign.is_empty() {
        let shown: Vec<&str> = foreign.iter().take(5).map(|s| s.as_str()).collect();
        return Err(FolderError(format!(
            "{} is not empty and is not a valvetol output folder (it holds {}{}, and no summary.json, variants.csv, shard.json or partial/): give a new or empty folder for --out",
            dir.display(),
            shown.join(", "),
            if foreign.len() > shown.len() {
                format!(" and {} more", foreign.len() - shown.len())
            } else {
                String::new()
            }
        )));
    }
    for name in entries.iter().filter(|n| ours(n)) {
        let p = dir.join(name);
        refuse_link(&p)?;
        if (name == "traces" || name == "partial") && p.is_dir() {
            for inner in names(&p)? {
                refuse_link(&p.join(inner))?;
            }
        }
    }
    Ok(())
}

fn names(dir: &Path) -> Result<Vec<String>, FolderError> {
    let read = std::fs::read_dir(dir)
        .map_err(|e| FolderError(format!("cannot read {}: {e}", dir.display())))?;
    let mut out = Vec::new();
    for e in read {
        let e = e.map_err(|e| FolderError(format!("cannot read {}: {e}", dir.display())))?;
        out.push(e.file_name().to_string_lossy().into_owned());
    }
    out.sort();
    Ok(out)
}

fn refuse_link(p: &Path) -> Result<(), FolderError> {
    match std::fs::symlink_metadata(p) {
        Ok(m) if m.file_type().is_symlink() => Err(FolderError(format!(
            "{} is a symbolic link: valvetol writes only inside its output folder and never through a link (remove the link, or give a new folder for --out)",
            p.display()
        ))),
        Ok(m) if !(m.is_file() || m.is_dir()) => Err(FolderError(format!(
            "{} is not a regular file or folder (a FIFO, socket or device): remove it, or give a new folder for --out",
            p.display()
        ))),
        _ => Ok(()),
    }
}

/// Takes the folder's lock, or says who holds it.
fn lock(dir: &Path, command: &str) -> Result<File, FolderError> {
    let path = dir.join(LOCK_FILE);
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| FolderError(format!("cannot open {}: {e}", path.display())))?;
    // fs4: `flock(LOCK_EX | LOCK_NB)` on Unix, `LockFileEx` on Windows; released by the
    // system when the process ends, however it ends, so a killed run never leaves a
    // folder locked.
    let held = fs4::fs_std::FileExt::try_lock_exclusive(&file)
        .map_err(|e| FolderError(format!("cannot lock {}: {e}", path.display())))?;
    if !held {
        let mut holder = String::new();
        file.read_to_string(&mut holder).ok();
        let holder = holder.trim();
        return Err(FolderError(format!(
            "{} is in use by another valvetol process ({}): wait for it to finish or stop it, or give another folder for --out",
            dir.display(),
            if holder.is_empty() {
                format!("it holds the lock on {}", path.display())
            } else {
                holder.to_string()
            }
        )));
    }
    let note = format!(
        "process {}, `{command}`, since {}\n",
        std::process::id(),
        utc_string(std::time::SystemTime::now())
    );
    // Who holds the folder, for the message above; failing to say so is not fatal.
    if file.set_len(0).is_ok() && file.rewind().is_ok() {
        file.write_all(note.as_bytes()).ok();
        file.flush().ok();
    }
    Ok(file)
}

/// Removes what a killed process left half written (see the module contract).
fn remove_temporaries(dir: &Path) {
    for sub in [dir.to_path_buf(), dir.join("traces"), dir.join("partial")] {
        let Ok(read) = std::fs::read_dir(&sub) else {
            continue;
        };
        for e in read.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if is_temporary(&name) && e.file_type().is_ok_and(|t| t.is_file()) {
                std::fs::remove_file(e.path()).ok();
            }
        }
    }
}

/// [`OutputFolder::claim`] for a folder that must already exist (`valvetol report DIR`):
/// a missing folder is not created.
///
/// # Errors
/// A missing folder, or what [`OutputFolder::claim`] refuses.
pub fn claim_existing(dir: &Path) -> Result<OutputFolder, FolderError> {
    if !dir.is_dir() {
        return Err(FolderError(format!(
            "{}: no such folder (give the output folder of `valvetol run`)",
            dir.display()
        )));
    }
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    OutputFolder::claim(dir, &command)
}

/// `--resume` over a finished run or shard whose `partial/` is still there (the process
/// was stopped after its last file and before it removed the chunks): removes them and
/// returns the exit code 0; `None` in every other state.
pub fn finished_leftover(dir: &Path, resume: bool) -> Option<i32> {
    let partial = dir.join("partial");
    let finished = ["summary.json", crate::merge::SHARD_MANIFEST]
        .into_iter()
        .find(|f| dir.join(f).is_file())?;
    if !resume || !partial.is_dir() {
        return None;
    }
    if let Err(e) = super::range::discard_checkpoint(&partial) {
        eprintln!("warning: {e}");
    }
    eprintln!(
        "{} already holds a finished {} ({finished}): nothing to resume; removed the chunks left in {}",
        dir.display(),
        if finished == "summary.json" {
            "run"
        } else {
            "shard"
        },
        partial.display()
    );
    Some(0)
}

/// The command line to continue this one: the same arguments, without `--force`, with
/// `--resume`; each argument quoted for a POSIX shell where it needs it.
pub fn resume_command(args: &[String]) -> String {
    let mut words: Vec<String> = args
        .iter()
        .filter(|a| a.as_str() != "--force")
        .cloned()
        .collect();
    if !words.iter().any(|a| a == "--resume") {
        words.push("--resume".into());
    }
    words
        .iter()
        .map(|w| shell_quote(w))
        .collect::<Vec<_>>()
        .join(" ")
}

fn shell_quote(w: &str) -> String {
    let plain = !w.is_empty()
        && w.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c));
    if plain {
        w.to_string()
    } else {
        format!("'{}'", w.replace('\'', r"'\''"))
    }
}

/// Prints what a run stopped by a signal kept and how to resume it; returns the exit code
/// (128 + the signal number).
pub fn report_interrupted(
    signal: super::interrupt::Interrupted,
    finished: u64,
    total: u64,
    partial: &Path,
) -> i32 {
    let args: Vec<String> = std::env::args().collect();
    eprintln!(
        "{signal}: {finished} of {total} variants are finished and kept in {}",
        partial.display()
    );
    eprintln!("resume with: {}", resume_command(&args));
    signal.exit_code()
}

/// Prints why a run's outputs could not be written (a full disk, a signal) and how to
/// finish them once the cause is gone; returns the exit code.
pub fn report_write_failed(e: &anyhow::Error, variants: u64, partial: &Path) -> i32 {
    if let Some(signal) = e.downcast_ref::<super::interrupt::Interrupted>() {
        return report_interrupted(*signal, variants, variants, partial);
    }
    let args: Vec<String> = std::env::args().collect();
    eprintln!("error: {e}");
    eprintln!(
        "  the results of all {variants} variants are kept in {}: once the cause is fixed, `{}` writes the outputs without integrating them again",
        partial.display(),
        resume_command(&args)
    );
    1
}

/// Prints why a run failed before its outputs were written; where finished chunks are
/// kept (a full disk, a GPU that failed for good), says how to continue from them.
/// Returns the exit code 1.
pub fn report_run_failed(e: &super::output::RunError, partial: &Path) -> i32 {
    eprintln!("error: {e}");
    let kept = std::fs::read_dir(partial).is_ok_and(|d| {
        d.flatten()
            .any(|f| f.file_name().to_string_lossy().ends_with(".bin"))
    });
    if kept && !matches!(e, super::output::RunError::Checkpoint(m) if m.contains("cannot resume")) {
        let args: Vec<String> = std::env::args().collect();
        eprintln!(
            "  the finished chunks are kept in {}: once the cause is fixed, `{}` continues from them",
            partial.display(),
            resume_command(&args)
        );
    }
    1
}

/// The name `summary.json` is written under until the reports are rendered from it; its
/// rename to `summary.json` finishes a run.
pub const STAGED_SUMMARY: &str = "summary.staged.json";

/// Writes `path` atomically: temporary file in the same folder, then rename. A write that
/// fails removes the temporary file (a full disk leaves nothing behind).
///
/// # Errors
/// Any I/O error, with the path.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_atomic_with(path, |sink| sink.write_all(bytes))
}

/// [`write_atomic`] for a file produced a piece at a time: `write` fills a buffered sink
/// on the temporary file, which is then flushed, synced and renamed to `path`; what
/// `write` returns is passed on. A failure anywhere removes the temporary file.
///
/// # Errors
/// `write`'s error or any I/O error, naming the temporary file or the rename.
pub fn write_atomic_with<T, E: std::fmt::Display>(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<File>) -> Result<T, E>,
) -> anyhow::Result<T> {
    let tmp = path.with_extension(format!(
        "{}.partial",
        path.extension().and_then(|e| e.to_str()).unwrap_or("out")
    ));
    let written = (|| -> anyhow::Result<T> {
        let f = File::create(&tmp)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", tmp.display()))?;
        let mut sink = std::io::BufWriter::with_capacity(1 << 16, f);
        let value =
            write(&mut sink).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", tmp.display()))?;
        let f = sink
            .into_inner()
            .map_err(|e| anyhow::anyhow!("cannot write {}: {}", tmp.display(), e.error()))?;
        // A full disk can show only here, when the data reaches it.
        f.sync_all()
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", tmp.display()))?;
        std::fs::rename(&tmp, path).map_err(|e| {
            anyhow::anyhow!("cannot rename {} to {}: {e}", tmp.display(), path.display())
        })?;
        Ok(value)
    })();
    if written.is_err() {
        std::fs::remove_file(&tmp).ok();
    }
    written
}

/// A time as ISO 8601 UTC, to the second (`2025-01-31T12:00:00Z`).
pub fn utc_string(t: std::time::SystemTime) -> String {
    let secs = t
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant, "chrono-compatible low-level
    // date algorithms", days_from_civil inverse).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::resume_command;

    #[test]
    fn the_resume_command_repeats_the_run_without_force() {
        let args: Vec<String> = ["valvetol", "run", "my study.toml", "--out", "o", "--force"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(
            resume_command(&args),
            "valvetol run 'my study.toml' --out o --resume"
        );
        let again: Vec<String> = ["valvetol", "run", "s.toml", "--resume"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(resume_command(&again), "valvetol run s.toml --resume");
    }
}
