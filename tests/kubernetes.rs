//! The Kubernetes recipe (`deploy/kubernetes/valvetol-shards.yaml`, an Indexed Job, and
//! `valvetol-merge.yaml`) checked without a cluster:
//!
//! - the fields the recipe depends on: Indexed completion mode, `completions` ==
//!   `parallelism` == the pods' `SHARDS`, per-index retries with `restartPolicy: Never`,
//!   one claim mounted where `STUDY` and `OUT` point, and a merge that agrees with the
//!   shards on `SHARDS`, `OUT` and the claim;
//! - the pods' own shell, run here with `JOB_COMPLETION_INDEX` = 0 … SHARDS−1 (what the Job
//!   controller sets) and the volume mapped to a temp folder: index k runs shard k+1, a
//!   retried pod of a finished shard exits 0 at once, and the merge pod's `variants.csv` is
//!   byte for byte a single run's;
//! - both manifests against the Kubernetes API's own schema (`kubernetes-validate`, which
//!   bundles the schemas, so this is offline), strict (unknown keys refused). Without the
//!   validator the test prints why it skips; with `CI=true` (`.ci/run` installs it and sets
//!   `KUBERNETES_VALIDATE`) that is a failure.
//!
//! Not run: a Job controller (scheduling, pod retries, the volume itself).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use yaml_rust2::{Yaml, YamlLoader};

const EXE: &str = env!("CARGO_BIN_EXE_valvetol");

fn manifest_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("deploy/kubernetes")
        .join(name)
}

fn load(name: &str) -> Yaml {
    let path = manifest_path(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut docs = YamlLoader::load_from_str(&text)
        .unwrap_or_else(|e| panic!("{}: not YAML: {e}", path.display()));
    assert_eq!(docs.len(), 1, "{name}: one document");
    docs.remove(0)
}

/// The Job's one container.
fn container(job: &Yaml) -> &Yaml {
    let containers = job["spec"]["template"]["spec"]["containers"]
        .as_vec()
        .expect("containers");
    assert_eq!(containers.len(), 1, "one container");
    &containers[0]
}

/// The container's env as (name, value) pairs.
fn env(job: &Yaml) -> Vec<(String, String)> {
    container(job)["env"]
        .as_vec()
        .expect("env")
        .iter()
        .map(|e| {
            (
                e["name"].as_str().expect("env name").to_string(),
                e["value"]
                    .as_str()
                    .expect("env value (a string)")
                    .to_string(),
            )
        })
        .collect()
}

fn env_value(job: &Yaml, key: &str) -> String {
    env(job)
        .into_iter()
        .find(|(k, _)| k == key)
        .unwrap_or_else(|| panic!("no env {key}"))
        .1
}

/// (claim name, mount path) of the volume the container mounts.
fn volume(job: &Yaml) -> (String, String) {
    let mounts = container(job)["volumeMounts"]
        .as_vec()
        .expect("volumeMounts");
    assert_eq!(mounts.len(), 1, "one mount");
    let name = mounts[0]["name"].as_str().expect("mount name");
    let vols = job["spec"]["template"]["spec"]["volumes"]
        .as_vec()
        .expect("volumes");
    let vol = vols
        .iter()
        .find(|v| v["name"].as_str() == Some(name))
        .unwrap_or_else(|| panic!("no volume named {name}"));
    (
        vol["persistentVolumeClaim"]["claimName"]
            .as_str()
            .expect("a persistentVolumeClaim")
            .to_string(),
        mounts[0]["mountPath"]
            .as_str()
            .expect("mountPath")
            .to_string(),
    )
}

/// The pod's shell: `command: ["/bin/sh", "-c"]` and the script in `args`.
fn pod_script(job: &Yaml) -> String {
    let c = container(job);
    let command: Vec<&str> = c["command"]
        .as_vec()
        .expect("command")
        .iter()
        .map(|s| s.as_str().expect("command word"))
        .collect();
    assert_eq!(command, ["/bin/sh", "-c"]);
    let args = c["args"].as_vec().expect("args");
    assert_eq!(args.len(), 1, "one script");
    args[0].as_str().expect("script").to_string()
}

#[test]
fn manifests_keep_the_shard_count_index_mode_and_volume_consistent() {
    let shards = load("valvetol-shards.yaml");
    let merge = load("valvetol-merge.yaml");
    for (name, job) in [("shards", &shards), ("merge", &merge)] {
        assert_eq!(job["apiVersion"].as_str(), Some("batch/v1"), "{name}");
        assert_eq!(job["kind"].as_str(), Some("Job"), "{name}");
        // Retries are the Job's business (per index for the shards), not the kubelet's.
        assert_eq!(
            job["spec"]["template"]["spec"]["restartPolicy"].as_str(),
            Some("Never"),
            "{name}: restartPolicy"
        );
    }
    let spec = &shards["spec"];
    assert_eq!(spec["completionMode"].as_str(), Some("Indexed"));
    let n: i64 = env_value(&shards, "SHARDS")
        .parse()
        .expect("SHARDS a number");
    assert_eq!(
        spec["completions"].as_i64(),
        Some(n),
        "completions == SHARDS"
    );
    assert_eq!(
        spec["parallelism"].as_i64(),
        Some(n),
        "parallelism == SHARDS"
    );
    // A failed pod is retried for its own index; one index that exhausts its retries
    // fails the Job at once (the merge would refuse the run anyway).
    assert!(spec["backoffLimitPerIndex"]
        .as_i64()
        .is_some_and(|b| b >= 1));
    assert_eq!(spec["maxFailedIndexes"].as_i64(), Some(0));
    // The merge is a verdict: --strict's exit 2 is not worth a retry.
    assert_eq!(merge["spec"]["backoffLimit"].as_i64(), Some(0));

    let (claim, mount) = volume(&shards);
    assert_eq!(
        volume(&merge),
        (claim.clone(), mount.clone()),
        "same volume"
    );
    for key in ["STUDY", "OUT"] {
        let v = env_value(&shards, key);
        assert!(
            v.starts_with(&format!("{mount}/")),
            "{key}={v} not on the volume {mount}"
        );
    }
    assert_eq!(env_value(&merge, "SHARDS"), n.to_string(), "merge SHARDS");
    assert_eq!(
        env_value(&merge, "OUT"),
        env_value(&shards, "OUT"),
        "merge OUT"
    );
    assert!(
        pod_script(&shards).contains("--resume"),
        "a retried pod resumes"
    );
    assert!(
        pod_script(&merge).contains("--strict"),
        "the merge signs off"
    );
}

/// Runs a pod's script as its container would: env from the manifest with the volume's
/// mount path mapped to `volume`, `valvetol` on PATH.
fn run_pod(job: &Yaml, volume: &Path, bin: &Path, index: Option<u64>) -> (i32, String) {
    let (_, mount) = self::volume(job);
    let mut c = Command::new("/bin/sh");
    c.arg("-c").arg(pod_script(job));
    for (k, v) in env(job) {
        c.env(k, v.replacen(&mount, &volume.display().to_string(), 1));
    }
    let path = std::env::var("PATH").unwrap_or_default();
    c.env("PATH", format!("{}:{path}", bin.display()));
    if let Some(i) = index {
        c.env("JOB_COMPLETION_INDEX", i.to_string());
    }
    let o = c.output().expect("sh");
    (
        o.status.code().unwrap_or(-1),
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    )
}

#[test]
fn pod_scripts_map_indices_to_shards_and_merge_to_the_single_run() {
    let shards = load("valvetol-shards.yaml");
    let merge = load("valvetol-merge.yaml");
    let root = std::env::temp_dir().join(format!("valvetol_k8s_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let volume = root.join("data");
    let bin = root.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    std::os::unix::fs::symlink(EXE, bin.join("valvetol")).unwrap();
    let (_, mount) = self::volume(&shards);
    let on_volume = |v: String| PathBuf::from(v.replacen(&mount, &volume.display().to_string(), 1));
    let study = on_volume(env_value(&shards, "STUDY"));
    let out = on_volume(env_value(&shards, "OUT"));
    std::fs::create_dir_all(study.parent().unwrap()).unwrap();
    let n: u64 = env_value(&shards, "SHARDS").parse().unwrap();
    // 2·SHARDS variants: two per shard, so every index has work and the test stays short.
    let criterion =
        "\n[[criteria]]\nname = \"no contact loss\"\nevent = \"cam_contact_loss\"\nbelow = 0.2\n";
    let text =
        common::stiff_direct_acting("[1000, 2000]", "{ nominal = 200, tol = 10 }", criterion)
            .replacen("samples = 16", &format!("samples = {}", 2 * n), 1);
    std::fs::write(&study, text).unwrap();

    for k in 0..n {
        let (code, log) = run_pod(&shards, &volume, &bin, Some(k));
        assert_eq!(code, 0, "pod {k}: {log}");
        // Index k (0-based) is shard k+1 of n, the variants 2k .. 2k+2.
        let manifest = std::fs::read_to_string(out.join(format!("shard_{}/shard.json", k + 1)))
            .unwrap_or_else(|e| panic!("pod {k} wrote no shard_{}: {e}\n{log}", k + 1));
        assert!(
            log.contains(&format!(
                "shard {}/{n}, variants {}..{}",
                k + 1,
                2 * k,
                2 * k + 2
            )),
            "pod {k}: {log}\n{manifest:.300}"
        );
    }
    // A retried pod whose shard finished exits 0 without running it again.
    let (code, log) = run_pod(&shards, &volume, &bin, Some(0));
    assert_eq!(
        (code, log.trim()),
        (0, format!("shard 1/{n} already finished").as_str())
    );

    let (code, log) = run_pod(&merge, &volume, &bin, None);
    assert_eq!(code, 0, "merge pod: {log}");
    let single = root.join("single");
    let o = Command::new(EXE)
        .arg("run")
        .arg(&study)
        .arg("--out")
        .arg(&single)
        .args(["--quiet", "--backend", "cpu"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        std::fs::read(out.join("merged/variants.csv")).unwrap()
            == std::fs::read(single.join("variants.csv")).unwrap(),
        "the merge pod's variants.csv differs from a single run's"
    );
    let _ = std::fs::remove_dir_all(&root);
}

/// The validator: `KUBERNETES_VALIDATE` (a path) or `kubernetes-validate` on PATH.
fn validator() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("KUBERNETES_VALIDATE") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|d| d.join("kubernetes-validate"))
        .find(|p| p.is_file())
}

fn validate(validator: &Path, version: Option<&str>, file: &Path) -> (bool, String) {
    let mut c = Command::new(validator);
    c.arg("--strict");
    if let Some(v) = version {
        c.args(["-k", v]);
    }
    let o = c
        .arg(file)
        .output()
        .unwrap_or_else(|e| panic!("{}: {e}", validator.display()));
    (
        o.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    )
}

#[test]
fn manifests_validate_against_the_kubernetes_api_schema() {
    let Some(validator) = validator() else {
        let ci = std::env::var("CI").is_ok_and(|v| v == "true");
        assert!(
            !ci,
            "CI=true but kubernetes-validate is missing: pip install kubernetes-validate, or set KUBERNETES_VALIDATE to it"
        );
        eprintln!("skipped: kubernetes-validate not found (pip install kubernetes-validate, or set KUBERNETES_VALIDATE); set CI=true to make this a failure");
        return;
    };
    // 1.29: the first release with backoffLimitPerIndex on by default (beta; 1.28's
    // schema has it too, but as an alpha behind a feature gate). None: the newest
    // schema the validator bundles.
    for version in [Some("1.29.0"), None] {
        for name in ["valvetol-shards.yaml", "valvetol-merge.yaml"] {
            let (ok, out) = validate(&validator, version, &manifest_path(name));
            assert!(
                ok && out.contains("passed"),
                "{name} against {version:?}: {out}"
            );
        }
    }
    // The validator is not vacuous: a misspelt key and a count given as a string are
    // refused.
    let dir = std::env::temp_dir().join(format!("valvetol_k8s_schema_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(manifest_path("valvetol-shards.yaml")).unwrap();
    for (what, from, to) in [
        ("misspelt key", "completionMode:", "completionsMode:"),
        ("string count", "completions: 16", "completions: \"16\""),
    ] {
        assert!(text.contains(from), "{from} in the manifest");
        let bad = dir.join("bad.yaml");
        std::fs::write(&bad, text.replacen(from, to, 1)).unwrap();
        let (ok, out) = validate(&validator, None, &bad);
        assert!(!ok, "{what} accepted by the validator: {out}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
