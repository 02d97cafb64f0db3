//! Every shipped study in `studies/` gives, on the CPU backend, the same `variants.csv`
//! bytes as the code did when `tests/data/shipped_studies.sha256` was written: a
//! reorganisation of the code (modules moved, types renamed, functions split) must leave
//! the results bit-identical, and this test is the proof.
//!
//! Each study runs shortened so the test stays fast: 11 samples (one full block of the
//! CPU integrator's 8 lanes and a partial one, so both paths are covered), its first and last speed only, 2 revolutions with 1 settling, no Sobol design (it is
//! not in `variants.csv`). The draws, networks, cam errors, equilibria, integration and
//! metrics of those rows are all covered; the full sample count would only repeat them.
//!
//! A change that is meant to alter the numbers (a new integration scheme, a metric
//! defined differently) rewrites the stored hashes with:
//!
//! ```text
//! VALVETOL_BLESS=1 cargo test --release --test shipped_studies_hash
//! ```
//!
//! and the diff of that file shows which studies changed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};
use valvetol::study::{BackendChoice, Study};

/// Where the hashes are kept, relative to the crate root.
const HASHES: &str = "tests/data/shipped_studies.sha256";

/// The shipped study files, sorted by name.
fn shipped_studies() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    v
}

/// The study at `path`, shortened as the module documentation says.
fn shortened(path: &Path) -> Study {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut s = Study::parse(&text, path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    s.samples = 11;
    s.auto_samples = None;
    s.sobol_base_samples = None;
    s.backend = BackendChoice::Cpu;
    s.revolutions = 2;
    s.settling_revolutions = 1;
    let speeds = &s.speeds_camshaft_rpm;
    s.speeds_camshaft_rpm = if speeds.len() > 1 {
        vec![speeds[0], speeds[speeds.len() - 1]]
    } else {
        speeds.clone()
    };
    s
}

/// SHA-256 (hex) of the shortened study's `variants.csv`.
fn variants_hash(path: &Path) -> String {
    let out = valvetol::pipeline::run(shortened(path), &|_, _| {})
        .unwrap_or_else(|e| panic!("{}: run failed: {e}", path.display()));
    let csv = valvetol::report::variants_csv(&out)
        .unwrap_or_else(|e| panic!("{}: variants.csv: {e}", path.display()));
    format!("{:x}", Sha256::digest(&csv))
}

fn stored(path: &Path) -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| {
        panic!(
            "cannot read {} ({e}); write it with VALVETOL_BLESS=1",
            path.display()
        )
    });
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let (hash, name) = l
                .split_once("  ")
                .unwrap_or_else(|| panic!("{}: malformed line `{l}`", path.display()));
            (name.to_string(), hash.to_string())
        })
        .collect()
}

#[test]
fn shipped_studies_give_the_stored_variants_csv() {
    let studies = shipped_studies();
    assert!(
        studies.len() >= 10,
        "expected the shipped studies in studies/, found {}",
        studies.len()
    );
    let computed: BTreeMap<String, String> = studies
        .iter()
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, variants_hash(p))
        })
        .collect();
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join(HASHES);
    if std::env::var_os("VALVETOL_BLESS").is_some() {
        let mut text = String::from(
            "# SHA-256 of variants.csv of each shipped study, shortened as in\n\
             # tests/shipped_studies_hash.rs (CPU backend). Rewrite with\n\
             # VALVETOL_BLESS=1 cargo test --release --test shipped_studies_hash\n",
        );
        for (name, hash) in &computed {
            text.push_str(&format!("{hash}  {name}\n"));
        }
        std::fs::write(&file, text).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        return;
    }
    let expected = stored(&file);
    let mismatched: Vec<String> = computed
        .iter()
        .filter(|(name, hash)| expected.get(*name) != Some(hash))
        .map(|(name, hash)| {
            format!(
                "{name}: got {hash}, stored {}",
                expected.get(name).map_or("nothing", |s| s.as_str())
            )
        })
        .chain(
            expected
                .keys()
                .filter(|n| !computed.contains_key(*n))
                .map(|n| format!("{n}: stored but no longer shipped")),
        )
        .collect();
    assert!(
        mismatched.is_empty(),
        "variants.csv changed (bit-identical results expected; an intended change \
         rewrites {HASHES} with VALVETOL_BLESS=1):\n{}",
        mismatched.join("\n")
    );
}

/// Whether this process is blessing the hashes or is already a child of one of the tests
/// below (which name the path or the width in the environment).
fn blessing_or_child() -> bool {
    [
        "VALVETOL_BLESS",
        "VALVETOL_CPU_PATH",
        "VALVETOL_BLOCK_WIDTH",
    ]
    .iter()
    .any(|v| std::env::var_os(v).is_some())
}

/// Runs [`shipped_studies_give_the_stored_variants_csv`] in a child process of this test
/// binary with `var=value` (read once per process), and fails, naming `what`, unless it
/// passed — and really ran (a filter that matched nothing would also pass).
fn stored_hashes_in_child(var: &str, value: &str, what: &str) {
    let exe = std::env::current_exe().expect("test binary path");
    let out = std::process::Command::new(&exe)
        .args([
            "--exact",
            "shipped_studies_give_the_stored_variants_csv",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env(var, value)
        .output()
        .expect("run the test binary again");
    assert!(
        out.status.success(),
        "{what} gives other results than the stored hashes:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("1 passed"),
        "the child for {what} ran no test:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
}

/// The same bytes from every compiled copy of the CPU integrator's hot loop this machine can
/// run (AVX-512, AVX2, the baseline): the copies do the same IEEE operations in the same
/// order, so the choice between them must not show in any result. Each path runs the test
/// above in a child process of this test binary, with `VALVETOL_CPU_PATH` naming it (the
/// path is chosen once per process); the path the process is already on is covered by the
/// test above.
#[test]
fn every_simd_path_gives_the_stored_variants_csv() {
    use valvetol::integrate::cpu::SimdPath;
    if blessing_or_child() {
        return;
    }
    let own = SimdPath::selected();
    let mut ran = Vec::new();
    for path in [SimdPath::Avx512, SimdPath::Avx2, SimdPath::Baseline] {
        if path == own || !path.available() {
            continue;
        }
        stored_hashes_in_child(
            "VALVETOL_CPU_PATH",
            &path.name().replace('-', ""),
            &format!("the {} path", path.name()),
        );
        ran.push(path.name());
    }
    eprintln!("also checked on: {ran:?} (this process: {})", own.name());
}

/// The same bytes with every variant in a narrow block: the block width is chosen from
/// the network and the cache ([`valvetol::integrate::cpu::block_width`]) and must not show
/// in any result. Runs the test above in a child process with `VALVETOL_BLOCK_WIDTH=8`
/// (the width this process uses for the shipped studies is 16 where they fit the cache).
#[test]
fn narrow_blocks_give_the_stored_variants_csv() {
    if blessing_or_child() {
        return;
    }
    stored_hashes_in_child(
        "VALVETOL_BLOCK_WIDTH",
        &valvetol::integrate::cpu::LANES.to_string(),
        "narrow blocks",
    );
}
