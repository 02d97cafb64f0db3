//! The shipped Slurm recipe (`deploy/slurm/valvetol-array.sbatch`) on a real scheduler: the
//! test brings up a one-node Slurm cluster on loopback (slurmctld and slurmd as children
//! of the test, with a private `slurm.conf`, state, spool, pid and log files in a temp
//! folder and two free ports), submits the script with `SHARDS=4` and checks that
//!
//! - the array and its dependent merge complete, and the merged `variants.csv` is byte for
//!   byte that of one `valvetol run` of the same study;
//! - an array task cancelled mid-run (`scancel` of one index) makes Slurm cancel the merge
//!   (`DependencyNeverSatisfied`, not pending for ever), and `retry I` runs that task
//!   again alone, resuming from its chunks, then a merge equal to the single run;
//! - an array task requeued mid-run (`scontrol requeue`) resumes its shard from the
//!   chunks it had finished (its log says how many variants were read back);
//! - the merge job is marked FAILED with exit code 2 (`--strict`) when a criterion fails.
//!
//! and, without Slurm, that `retry` refuses shard numbers outside 1..SHARDS before it
//! submits anything.
//!
//! Everything the test starts it stops (a Drop guard cancels the jobs and shuts both
//! daemons down, also when an assertion fails). Without the Slurm programs, or not as root
//! (slurmd runs jobs as their user), the test prints why it skips; with `CI=true`
//! (`.ci/run` installs `slurm-wlm` and runs as root) that is a failure.

mod common;

use std::fs::File;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_valvetol");
const SLURM_PROGRAMS: [&str; 7] = [
    "slurmctld",
    "slurmd",
    "sbatch",
    "squeue",
    "scontrol",
    "scancel",
    "sinfo",
];
/// How long one job (or the array) may take before the test gives up. The slowest job is
/// a 100-variant shard of the debug build, ~12 s on 2 busy cores.
const JOB_TIMEOUT: Duration = Duration::from_secs(90);

fn ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

/// Skips (prints why and returns `None`) or, with `CI=true`, fails.
fn skip_or_fail(reason: &str) -> Option<Cluster> {
    assert!(!ci(), "CI=true but {reason}");
    eprintln!("skipped: {reason}; set CI=true to make this a failure");
    None
}

fn which(program: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain(["/usr/sbin", "/usr/bin", "/sbin"].map(PathBuf::from))
        .map(|d| d.join(program))
        .find(|p| p.is_file())
}

/// A port nobody listens on now (the OS picks it; the listener is closed at once).
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free loopback port")
        .port()
}

fn tail(path: &Path, lines: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| format!("({e})"));
    let all: Vec<&str> = text.lines().collect();
    format!(
        "--- {} (last {lines} lines) ---\n{}",
        path.display(),
        all[all.len().saturating_sub(lines)..].join("\n")
    )
}

/// Whether the packaged Slurm has the auth/none plugin (22.05 has it).
fn auth_none_packaged() -> bool {
    let mut dirs: Vec<PathBuf> = ["/usr/lib/slurm", "/usr/lib64/slurm", "/usr/local/lib/slurm"]
        .map(PathBuf::from)
        .to_vec();
    // Debian: /usr/lib/<multiarch triplet>/slurm-wlm.
    if let Ok(entries) = std::fs::read_dir("/usr/lib") {
        dirs.extend(
            entries
                .filter_map(|e| e.ok())
                .map(|e| e.path().join("slurm-wlm")),
        );
    }
    dirs.iter().any(|d| d.join("auth_none.so").is_file())
}

/// Starts munged in the foreground with a fresh random key, its socket at `socket`.
fn start_munged(
    dir: &Path,
    socket: &Path,
    spawn: impl Fn(&str, &[&str], &str) -> std::io::Result<Child>,
) -> Result<Child, String> {
    use std::os::unix::fs::PermissionsExt;
    if which("munged").is_none() {
        return Err("munged not found (apt-get install munge)".into());
    }
    let mdir = socket.parent().expect("munge folder");
    std::fs::create_dir_all(mdir).map_err(|e| e.to_string())?;
    let key = mdir.join("munge.key");
    let mut bytes = vec![0u8; 1024];
    std::io::Read::read_exact(
        &mut File::open("/dev/urandom").map_err(|e| e.to_string())?,
        &mut bytes,
    )
    .map_err(|e| e.to_string())?;
    std::fs::write(&key, &bytes).map_err(|e| e.to_string())?;
    // munged refuses a key others can read.
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o400))
        .map_err(|e| e.to_string())?;
    let arg = |flag: &str, p: &Path| format!("--{flag}={}", p.display());
    let args = [
        "-F".to_string(),
        "-f".to_string(),
        arg("socket", socket),
        arg("key-file", &key),
        arg("pid-file", &mdir.join("munged.pid")),
        arg("log-file", &mdir.join("munged.log")),
        arg("seed-file", &mdir.join("munged.seed")),
    ];
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let child = spawn("munged", &args, "munged").map_err(|e| e.to_string())?;
    let started = Instant::now();
    while !socket.exists() {
        if started.elapsed() > Duration::from_secs(10) {
            return Err(format!(
                "no socket after 10 s\n{}",
                tail(&dir.join("munged.stderr"), 10)
            ));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(child)
}

/// The one-node cluster. Dropping it cancels every job and stops the daemons.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    ctld: Option<Child>,
    slurmd: Option<Child>,
    munged: Option<Child>,
}

impl Cluster {
    /// Starts slurmctld and slurmd, or says (via `skip_or_fail`) why it cannot.
    fn start() -> Option<Cluster> {
        if let Some(missing) = SLURM_PROGRAMS.iter().find(|p| which(p).is_none()) {
            return skip_or_fail(&format!("{missing} not found (apt-get install slurm-wlm)"));
        }
        let uid = Command::new("id").arg("-u").output().map(|o| o.stdout);
        if !uid.is_ok_and(|u| u.trim_ascii() == b"0") {
            return skip_or_fail("not running as root (slurmd must start jobs as root)");
        }
        let dir = std::env::temp_dir().join(format!("valvetol_slurm_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for sub in ["state", "spool", "runs"] {
            std::fs::create_dir_all(dir.join(sub)).expect("cluster folder");
        }
        let (ctld_port, slurmd_port) = loop {
            let (a, b) = (free_port(), free_port());
            if a != b {
                break (a, b);
            }
        };
        let d = dir.display();
        // auth/none and cred/none where the packaged Slurm has them (one host, loopback
        // only, root only: no key is needed); otherwise munge with a private key and
        // socket. VALVETOL_SLURM_AUTH=munge forces munge. The node declares 4 CPUs whatever the machine has (config_overrides)
        // so that all four shards run at once; memory is not a consumable here.
        // KillWait=2: a cancelled task is SIGKILLed 2 s after SIGTERM (default 30 s).
        // MinJobAge=600: finished jobs stay visible to `scontrol show job` (there is no
        // accounting database) for the whole test.
        let munge = std::env::var("VALVETOL_SLURM_AUTH").is_ok_and(|v| v == "munge")
            || !auth_none_packaged();
        let socket = dir.join("munge/munge.socket");
        let auth = if munge {
            format!(
                "AuthType=auth/munge\nCredType=cred/munge\nAuthInfo=socket={}",
                socket.display()
            )
        } else {
            "AuthType=auth/none\nCredType=cred/none".to_string()
        };
        let conf_text = format!(
            "ClusterName=valvetoltest
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
{auth}
SlurmUser=root
SlurmdUser=root
StateSaveLocation={d}/state
SlurmdSpoolDir={d}/spool
SlurmctldPidFile={d}/slurmctld.pid
SlurmdPidFile={d}/slurmd.pid
SlurmctldLogFile={d}/slurmctld.log
SlurmdLogFile={d}/slurmd.log
ProctrackType=proctrack/pgid
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
ReturnToService=2
KillWait=2
MinJobAge=600
SlurmdParameters=config_overrides
NodeName=vtnode NodeAddr=127.0.0.1 NodeHostname=localhost CPUs=4 RealMemory=1000 State=UNKNOWN
PartitionName=vt Nodes=vtnode Default=YES MaxTime=INFINITE State=UP
"
        );
        let conf = dir.join("slurm.conf");
        std::fs::write(&conf, conf_text).expect("slurm.conf");
        let mut cluster = Cluster {
            dir: dir.clone(),
            conf: conf.clone(),
            ctld: None,
            slurmd: None,
            munged: None,
        };
        let spawn = |program: &str, args: &[&str], name: &str| {
            let log = File::create(dir.join(format!("{name}.stderr"))).expect("log");
            Command::new(which(program).unwrap())
                .args(args)
                .env("SLURM_CONF", &conf)
                .stdin(Stdio::null())
                .stdout(log.try_clone().expect("log"))
                .stderr(log)
                .spawn()
        };
        let conf_arg = conf.display().to_string();
        if munge {
            match start_munged(&dir, &socket, spawn) {
                Ok(c) => cluster.munged = Some(c),
                Err(e) => return skip_or_fail(&format!("munged does not start: {e}")),
            }
        }
        // -D: in the foreground, as the test's child; -i/-c: no state from an earlier run.
        cluster.ctld = match spawn(
            "slurmctld",
            &["-D", "-i", "-c", "-f", &conf_arg],
            "slurmctld",
        ) {
            Ok(c) => Some(c),
            Err(e) => return skip_or_fail(&format!("slurmctld does not start: {e}")),
        };
        cluster.slurmd = match spawn("slurmd", &["-D", "-N", "vtnode", "-f", &conf_arg], "slurmd") {
            Ok(c) => Some(c),
            Err(e) => return skip_or_fail(&format!("slurmd does not start: {e}")),
        };
        let started = Instant::now();
        loop {
            let o = cluster.cmd("sinfo").args(["-h", "-N", "-o", "%t"]).output();
            if o.as_ref()
                .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
            {
                break;
            }
            let exited = [&mut cluster.ctld, &mut cluster.slurmd]
                .into_iter()
                .any(|c| {
                    c.as_mut()
                        .is_some_and(|c| !matches!(c.try_wait(), Ok(None)))
                });
            if exited || started.elapsed() > Duration::from_secs(30) {
                let logs = cluster.logs();
                return skip_or_fail(&format!(
                    "the one-node Slurm cluster did not come up (node not idle within 30 s, or a daemon exited)\n{logs}"
                ));
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        eprintln!(
            "Slurm up in {:.1} s ({}, {}), ports {ctld_port}/{slurmd_port}, in {}",
            started.elapsed().as_secs_f64(),
            version(),
            if munge { "munge" } else { "auth/none" },
            dir.display()
        );
        Some(cluster)
    }

    /// A Slurm client command that talks to this cluster.
    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(which(program).unwrap_or_else(|| program.into()));
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn logs(&self) -> String {
        [
            "slurmctld.log",
            "slurmd.log",
            "slurmctld.stderr",
            "slurmd.stderr",
            "munged.stderr",
        ]
        .iter()
        .map(|f| tail(&self.dir.join(f), 15))
        .collect::<Vec<_>>()
        .join("\n")
    }

    /// `scontrol show job ID` as (JobState, Reason, ExitCode), e.g. ("FAILED", "None", "2:0").
    fn job(&self, id: &str) -> (String, String, String) {
        let o = self
            .cmd("scontrol")
            .args(["show", "job", "-o", id])
            .output()
            .expect("scontrol");
        let text = String::from_utf8_lossy(&o.stdout).to_string();
        let field = |key: &str| {
            text.split_whitespace()
                .find_map(|w| w.strip_prefix(key))
                .unwrap_or_else(|| {
                    panic!(
                        "scontrol show job {id}: no {key} in {text:?} {}",
                        String::from_utf8_lossy(&o.stderr)
                    )
                })
                .to_string()
        };
        (field("JobState="), field("Reason="), field("ExitCode="))
    }

    /// Waits until job `id` has ended; returns (state, reason, exit code).
    fn wait(&self, id: &str) -> (String, String, String) {
        let started = Instant::now();
        loop {
            let j = self.job(id);
            if !matches!(
                j.0.as_str(),
                "PENDING"
                    | "RUNNING"
                    | "CONFIGURING"
                    | "COMPLETING"
                    | "REQUEUED"
                    | "RESIZING"
                    | "SUSPENDED"
            ) {
                return j;
            }
            assert!(
                started.elapsed() < JOB_TIMEOUT,
                "job {id} still {j:?} after {JOB_TIMEOUT:?}\n{}",
                self.logs()
            );
            std::thread::sleep(Duration::from_millis(250));
        }
    }

    /// Runs the shipped script in `mode` for the run in `out`; returns (array id, merge id)
    /// from the line it prints.
    fn script(&self, mode: &[&str], study: &Path, out: &Path, run: &RunSize) -> (String, String) {
        let script =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/slurm/valvetol-array.sbatch");
        let o = self
            .cmd("bash")
            .arg(&script)
            .args(mode)
            .current_dir(&self.dir)
            .env("STUDY", study)
            .env("OUT", out)
            .env("SHARDS", "4")
            .env("BACKEND", "cpu")
            .env("SAMPLES", run.samples.to_string())
            .env("CHUNK_VARIANTS", run.chunk_variants.to_string())
            .env("VALVETOL", EXE)
            // The header asks for 16 CPUs and 16 GB; this node has 4 and 1000 MB.
            .env("EXTRA_SBATCH", "--cpus-per-task=1 --mem=50M --time=10")
            .env_remove("SCRIPT")
            .output()
            .expect("bash");
        let stdout = String::from_utf8_lossy(&o.stdout).to_string();
        assert!(
            o.status.success(),
            "{mode:?}: {stdout}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        // "shards: job 6 (array 1-4); merge: job 7 (after all shards succeed)"
        let ids: Vec<&str> = stdout
            .split("job ")
            .skip(1)
            .map(|s| s.split_whitespace().next().unwrap_or(""))
            .collect();
        assert_eq!(ids.len(), 2, "two job ids in {stdout:?}");
        (ids[0].to_string(), ids[1].to_string())
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // Jobs first (their slurmstepd is not our child), then the daemons.
        if let Ok(o) = self.cmd("squeue").args(["-h", "-o", "%A"]).output() {
            let ids: Vec<String> = String::from_utf8_lossy(&o.stdout)
                .split_whitespace()
                .map(String::from)
                .collect();
            if !ids.is_empty() {
                let _ = self.cmd("scancel").args(&ids).output();
                let started = Instant::now();
                while started.elapsed() < Duration::from_secs(10)
                    && self
                        .cmd("squeue")
                        .args(["-h", "-o", "%A"])
                        .output()
                        .is_ok_and(|o| !o.stdout.is_empty())
                {
                    std::thread::sleep(Duration::from_millis(200));
                }
            }
        }
        let _ = self.cmd("scontrol").arg("shutdown").output();
        for child in [self.slurmd.take(), self.ctld.take(), self.munged.take()]
            .into_iter()
            .flatten()
        {
            let mut child = child;
            let started = Instant::now();
            while matches!(child.try_wait(), Ok(None)) && started.elapsed() < Duration::from_secs(5)
            {
                std::thread::sleep(Duration::from_millis(100));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
        if std::thread::panicking() {
            eprintln!("{}", self.logs());
            eprintln!("cluster folder kept for inspection: {}", self.dir.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

fn version() -> String {
    Command::new(which("slurmctld").unwrap_or_else(|| "slurmctld".into()))
        .arg("-V")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}

struct RunSize {
    samples: u64,
    chunk_variants: u64,
}

/// The test train (`common::stiff_direct_acting`) at two speeds with one criterion.
fn study(dir: &Path, name: &str, rpm: &str, preload: &str) -> PathBuf {
    let criterion = r#"
[[criteria]]
name = "no contact loss"
event = "cam_contact_loss"
below = 0.2
"#;
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, common::stiff_direct_acting(rpm, preload, criterion)).expect("study");
    p
}

/// A child process killed if the test fails before waiting for it.
struct Reference(Option<Child>);

impl Drop for Reference {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Starts `valvetol run` of the whole study on this machine (the reference).
fn single_run(study: &Path, out: &Path, run: &RunSize) -> Reference {
    let child = Command::new(EXE)
        .arg("run")
        .arg(study)
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--backend", "cpu", "--force", "--samples"])
        .arg(run.samples.to_string())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("valvetol");
    Reference(Some(child))
}

fn finish(mut reference: Reference) -> Output {
    let child = reference.0.take().expect("a running reference");
    child.wait_with_output().expect("valvetol")
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn chunks(shard: &Path) -> usize {
    std::fs::read_dir(shard.join("partial"))
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter(|e| {
                    // chunk_N.bin; chunk_N.bin.partial is one being written.
                    let name = e.file_name().to_string_lossy().to_string();
                    name.starts_with("chunk_") && name.ends_with(".bin")
                })
                .count()
        })
        .unwrap_or(0)
}

/// Waits until `shard` has written at least one chunk (it is running mid-shard); fails if
/// it finished first (the fault would then not be mid-run).
fn wait_mid_shard(cluster: &Cluster, shard: &Path) -> usize {
    let started = Instant::now();
    loop {
        assert!(
            !shard.join("shard.json").exists(),
            "{} finished before the fault could be injected: make the shards larger",
            shard.display()
        );
        let n = chunks(shard);
        if n > 0 {
            return n;
        }
        assert!(
            started.elapsed() < JOB_TIMEOUT,
            "{} wrote no chunk in {JOB_TIMEOUT:?}\n{}",
            shard.display(),
            cluster.logs()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// "resumed: K of M variants read back" from a task's log: K.
fn resumed_variants(log: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(log).ok()?;
    let line = text.lines().find(|l| l.starts_with("resumed: "))?;
    line["resumed: ".len()..]
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

#[test]
fn sbatch_array_and_merge_on_a_one_node_cluster() {
    let Some(cluster) = Cluster::start() else {
        return;
    };
    let started = Instant::now();
    let runs = cluster.dir.join("runs");
    let passing = study(
        &runs,
        "passing",
        "[1000, 2000]",
        "{ nominal = 200, tol = 10 }",
    );
    // 20 N preload at 3000 rpm: far below the critical preload (common::critical_preload
    // gives ~96 N there), every variant loses contact: the criterion fails.
    let failing = study(&runs, "failing", "[3000]", "{ nominal = 20, tol = 2 }");
    assert!(common::critical_preload(3000.0) > 50.0);

    // 1. A clean array and merge, and beside it a run whose criterion fails.
    let small = RunSize {
        samples: 40,
        chunk_variants: 256,
    };
    let clean = runs.join("clean");
    let fail_out = runs.join("fail");
    let reference = single_run(&passing, &runs.join("single_40"), &small);
    let (array, merge) = cluster.script(&["submit"], &passing, &clean, &small);
    let (_, fail_merge) = cluster.script(&["submit"], &failing, &fail_out, &small);
    let merged = cluster.wait(&merge);
    assert_eq!(
        (merged.0.as_str(), merged.2.as_str()),
        ("COMPLETED", "0:0"),
        "merge job {merge} {merged:?}\n{}",
        tail(&clean.join(format!("logs/merge-{merge}.log")), 20)
    );
    for i in 1..=4 {
        let task = cluster.job(&format!("{array}_{i}"));
        assert_eq!(task.0, "COMPLETED", "task {array}_{i}: {task:?}");
    }
    let reference = finish(reference);
    assert!(
        reference.status.success(),
        "{}",
        String::from_utf8_lossy(&reference.stderr)
    );
    // Byte-identical: every variant depends only on the seed and its index.
    assert!(
        read(&clean.join("merged/variants.csv")) == read(&runs.join("single_40/variants.csv")),
        "merged variants.csv of the Slurm run differs from the single run's"
    );
    let summary = String::from_utf8_lossy(&read(&clean.join("merged/summary.json"))).to_string();
    assert!(
        summary.contains("\"overall_verdict\": \"PASS\""),
        "merged summary.json verdict: {summary:.400}"
    );

    // The failing study: the merge job ends FAILED with exit code 2 (--strict), and its
    // log says why.
    let failed = cluster.wait(&fail_merge);
    let fail_log = fail_out.join(format!("logs/merge-{fail_merge}.log"));
    assert_eq!(
        (failed.0.as_str(), failed.2.as_str()),
        ("FAILED", "2:0"),
        "merge job of the failing study: {failed:?}\n{}",
        tail(&fail_log, 20)
    );
    let log = String::from_utf8_lossy(&read(&fail_log)).to_string();
    assert!(
        log.contains("FAIL") && log.contains("no contact loss"),
        "{log}"
    );
    eprintln!(
        "clean run and failing merge: {:.1} s",
        started.elapsed().as_secs_f64()
    );

    // 2. Faults: task 2 cancelled and task 3 requeued, both mid-shard. 400 variants per
    // shard in chunks of 8 (50 chunks): long enough to strike after the first chunk. With
    // 100 per shard a shard of the debug build took 1.5 s on a 2-core AMD EPYC once the
    // CPU kernel had got faster, and task 3 finished before it could be requeued.
    let big = RunSize {
        samples: 1600,
        chunk_variants: 8,
    };
    let faults = runs.join("faults");
    let reference = single_run(&passing, &runs.join("single_1600"), &big);
    let (array, merge) = cluster.script(&["submit"], &passing, &faults, &big);
    let cancelled_chunks = wait_mid_shard(&cluster, &faults.join("shard_2"));
    let o = cluster
        .cmd("scancel")
        .arg(format!("{array}_2"))
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "scancel: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let requeued_chunks = wait_mid_shard(&cluster, &faults.join("shard_3"));
    let task3 = format!("{array}_3");
    let o = cluster
        .cmd("scontrol")
        .args(["requeue", &task3])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "scontrol requeue: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    // A requeued job waits ~2 minutes (Slurm's BeginTime) before it may start again;
    // release it once it is pending, but not within the second of the requeue: slurmd
    // refuses a credential issued no later (in whole seconds) than the revocation of the
    // killed attempt's ("Job credential revoked"), and the task would then fail.
    let t = Instant::now();
    loop {
        let j = cluster.job(&task3);
        if j.0 == "PENDING" && t.elapsed() > Duration::from_secs(2) {
            let o = cluster
                .cmd("scontrol")
                .args(["update", &format!("JobId={task3}"), "StartTime=now"])
                .output()
                .unwrap();
            if o.status.success() {
                break;
            }
        }
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "requeued task 3: {j:?}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let task2 = cluster.wait(&format!("{array}_2"));
    assert_eq!(task2.0, "CANCELLED", "task 2 after scancel: {task2:?}");
    assert!(!faults.join("shard_2/shard.json").exists());
    let task3_end = cluster.wait(&task3);
    assert_eq!(task3_end.0, "COMPLETED", "requeued task 3: {task3_end:?}");
    // The requeued attempt resumed: it read back at least the chunks seen before the
    // requeue (more may have been written before SIGTERM arrived), and not all of them.
    let log3 = faults.join(format!("logs/shard-{array}_3.log"));
    let text3 = String::from_utf8_lossy(&read(&log3)).to_string();
    assert!(text3.contains("DUE TO JOB REQUEUE"), "{text3}");
    let resumed3 = resumed_variants(&log3).unwrap_or_else(|| panic!("no resumed line: {text3}"));
    assert!(
        resumed3 >= requeued_chunks as u64 * big.chunk_variants && resumed3 < big.samples / 4,
        "task 3 resumed {resumed3} variants, {requeued_chunks} chunks of 8 were done: {text3}"
    );
    // The merge waited on a task that was cancelled: Slurm cancels it
    // (--kill-on-invalid-dep) instead of leaving it pending for ever.
    let first_merge = cluster.wait(&merge);
    assert_eq!(
        (first_merge.0.as_str(), first_merge.1.as_str()),
        ("CANCELLED", "DependencyNeverSatisfied"),
        "merge after a cancelled task: {first_merge:?}"
    );
    assert!(!faults.join("merged").exists());

    // `retry 2`: task 2 alone, resuming, then a new merge.
    let (retry_array, retry_merge) = cluster.script(&["retry", "2"], &passing, &faults, &big);
    let merged = cluster.wait(&retry_merge);
    assert_eq!(
        (merged.0.as_str(), merged.2.as_str()),
        ("COMPLETED", "0:0"),
        "merge after retry: {merged:?}\n{}",
        tail(&faults.join(format!("logs/merge-{retry_merge}.log")), 20)
    );
    let log2 = faults.join(format!("logs/shard-{retry_array}_2.log"));
    let resumed2 = resumed_variants(&log2)
        .unwrap_or_else(|| panic!("retried task 2 did not resume: {}", tail(&log2, 10)));
    assert!(
        resumed2 >= cancelled_chunks as u64 * big.chunk_variants && resumed2 < big.samples / 4,
        "task 2 resumed {resumed2} variants after {cancelled_chunks} chunks"
    );
    let reference = finish(reference);
    assert!(
        reference.status.success(),
        "{}",
        String::from_utf8_lossy(&reference.stderr)
    );
    assert!(
        read(&faults.join("merged/variants.csv")) == read(&runs.join("single_1600/variants.csv")),
        "variants.csv after a cancelled+retried and a requeued task differs from the single run's"
    );
    eprintln!(
        "Slurm test ({}): {:.1} s; task 2 cancelled after {cancelled_chunks} chunk(s), resumed {resumed2}; task 3 requeued after {requeued_chunks}, resumed {resumed3}",
        version(),
        started.elapsed().as_secs_f64()
    );
}

/// `retry` checks its shard numbers before it submits anything (no Slurm needed).
#[test]
fn retry_refuses_shard_numbers_outside_1_to_shards() {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/slurm/valvetol-array.sbatch");
    let out = std::env::temp_dir().join(format!("valvetol_slurm_retry_{}", std::process::id()));
    for (args, expected) in [
        (vec!["retry"], "usage:"),
        (
            vec!["retry", "5"],
            "shard '5' is not a number from 1 to SHARDS=4",
        ),
        (
            vec!["retry", "0"],
            "shard '0' is not a number from 1 to SHARDS=4",
        ),
        (
            vec!["retry", "2", "x"],
            "shard 'x' is not a number from 1 to SHARDS=4",
        ),
        (vec!["bogus"], "usage:"),
    ] {
        let o = Command::new("bash")
            .arg(&script)
            .args(&args)
            .env("STUDY", "study.toml")
            .env("OUT", &out)
            .env("SHARDS", "4")
            .output()
            .expect("bash");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!out.exists(), "{args:?} created {}", out.display());
    }
}
