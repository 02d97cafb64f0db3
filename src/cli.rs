//! Command-line interface: `run` (whole, or one `--shard I/N`), `merge`, `check`, `model`,
//! `keys`, `report`, `trace`.
//!
//! Contract: parses arguments, calls the library, prints. Exit codes ([`EXIT_CODES`]):
//! 0 ran (or valid), 1 invalid study, failed run or refused merge, 2 with `--strict` when
//! any verdict is FAIL or INCONCLUSIVE (a shard has no verdicts: `--strict` belongs on
//! the merge), 64 a usage error (unknown option, missing or malformed argument: EX_USAGE
//! of sysexits.h, so a pipeline tells a typo from a failed sign-off), 128 + the signal
//! (130, 143) for a run stopped by SIGINT or SIGTERM (`crate::interrupt`). Errors go to stderr,
//! one line each, naming file, line and key (or folder and mismatch); a study with
//! several errors gets one line per error.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use clap::{Parser, Subcommand, ValueEnum};

use crate::analysis;
use crate::model::Model;
use crate::report;
use crate::runner::{self, RunOptions};
use crate::stats::Verdict;
use crate::study::{BackendChoice, Study};

/// Exit code of a usage error (`EX_USAGE` of sysexits.h).
pub const EXIT_USAGE: i32 = 64;

/// The exit codes, as `--help` prints them.
pub const EXIT_CODES: &str = "Exit codes: 0 done (or the study is valid); 1 invalid study, failed run or refused merge; \
2 with --strict, a verdict is FAIL or INCONCLUSIVE; 64 usage error (unknown option, missing or malformed argument).";

/// Monte-Carlo tolerance analysis of valve-train dynamics.
#[derive(Parser, Debug)]
#[command(name = "valvetol", version, about, after_help = EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum BackendArg {
    Cpu,
    Gpu,
    Auto,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a study: sample variants, integrate, write variants.csv and summary.json.
    Run {
        /// Study file (TOML).
        study: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Override the study's sample count (1 to 1e9, as in the study file).
        #[arg(long, value_parser = parse_samples)]
        samples: Option<u64>,
        /// Override the study's seed (0 to 2^63 − 1, as in the study file).
        #[arg(long, value_parser = parse_seed, allow_hyphen_values = true)]
        seed: Option<u64>,
        /// Backend.
        #[arg(long, value_enum)]
        backend: Option<BackendArg>,
        /// Exit 2 when any verdict is FAIL or INCONCLUSIVE.
        #[arg(long)]
        strict: bool,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Overwrite an output folder that holds a finished run (or start an interrupted
        /// one over).
        #[arg(long)]
        force: bool,
        /// Continue an interrupted run in the output folder from its finished chunks
        /// (`DIR/partial/`); the results equal an uninterrupted run's.
        #[arg(long, conflicts_with = "force")]
        resume: bool,
        /// Variants per checkpoint chunk written to `DIR/partial/` (default 256 on the CPU,
        /// 16384 on a GPU; a resumed run keeps the chunking it started with).
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
        chunk_variants: Option<u64>,
        /// Run only the I-th of N contiguous slices of the variants (1 ≤ I ≤ N) and write
        /// a shard (shard.json, results.bin) for `valvetol merge` instead of a report.
        #[arg(long, value_name = "I/N")]
        shard: Option<crate::merge::ShardSpec>,
        /// Change one key of the study for this run, without editing the file:
        /// `section.key=VALUE` or `section.key.field=VALUE` (a field of an inline table,
        /// e.g. `lash.clearance_mm.nominal=0.18`, `valve.mass_g.tol=0.5`); VALUE is TOML
        /// (a number, a "quoted string", `{ nominal = 45, tol = 0.9 }`). Repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
        set: Vec<String>,
    },
    /// Merge the shard folders of one run (`run --shard I/N`, all N of them) into a
    /// finished run: variants.csv, summary.json and the reports, as a single run writes.
    Merge {
        /// Shard folders, in any order.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Exit 2 when any verdict is FAIL or INCONCLUSIVE.
        #[arg(long)]
        strict: bool,
        /// Overwrite an output folder that holds a finished run.
        #[arg(long)]
        force: bool,
    },
    /// Validate a study without running it.
    Check {
        /// Study file (TOML).
        study: PathBuf,
        /// Change one key of the study, as `run --set` does. Repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
        set: Vec<String>,
    },
    /// Print the assembled network: coordinates, elements, equilibrium, natural frequencies.
    Model {
        /// Study file (TOML).
        study: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Print the reference of every study key (Markdown).
    Keys,
    /// List the GPU adapters wgpu sees (what `--backend gpu|auto` can use).
    Devices,
    /// Re-render report.html, summary.md and criteria.xml of a finished run folder from
    /// its summary.json, variants.csv and traces/ (no re-run).
    Report {
        /// Output folder of `valvetol run`.
        dir: PathBuf,
    },
    /// Compare two finished runs (before and after a change): verdicts, and the
    /// difference of each criterion's judged quantity with its interval, in
    /// compare.html and compare.md.
    Compare {
        /// The run before (A).
        run_a: PathBuf,
        /// The run after (B).
        run_b: PathBuf,
        /// Folder for compare.html and compare.md (created).
        #[arg(long)]
        out: PathBuf,
    },
    /// Record the full time history of one variant (or the nominal train) at one speed:
    /// trace.csv, trace.json and SVG plots.
    Trace {
        /// Study file (TOML).
        study: PathBuf,
        /// Variant index (as in variants.csv).
        #[arg(long, conflicts_with = "nominal", required_unless_present = "nominal")]
        variant: Option<u64>,
        /// Trace the nominal train (no tolerances, no cam errors) instead of a variant.
        #[arg(long)]
        nominal: bool,
        /// Camshaft speed, rpm, in (0, 100000] (default: the study's first speed); the
        /// same as --camshaft-rpm.
        #[arg(long, visible_alias = "camshaft-rpm", allow_hyphen_values = true)]
        speed: Option<f64>,
        /// Engine speed, rpm (2 × camshaft on a four-stroke engine), instead of --speed.
        #[arg(long, conflicts_with = "speed", allow_hyphen_values = true)]
        engine_rpm: Option<f64>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Record every N-th integration step (default: about 3600 samples per revolution;
        /// 1 records every step).
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
        every: Option<u64>,
        /// The run's sample count, where it overrode the study's (variant draws of some
        /// sampling designs depend on it).
        #[arg(long, value_parser = parse_samples)]
        samples: Option<u64>,
        /// The run's seed, where it overrode the study's.
        #[arg(long, value_parser = parse_seed, allow_hyphen_values = true)]
        seed: Option<u64>,
    },
}

/// `--samples`: the study file's rule (1 to [`crate::study::MAX_SAMPLES`]).
fn parse_samples(s: &str) -> Result<u64, String> {
    let n: u64 = s
        .trim()
        .parse()
        .map_err(|_| format!("expected a whole number of variants, got `{s}`"))?;
    crate::study::check_samples(n)
}

/// `--seed`: the study file's rule (0 to [`crate::study::MAX_SEED`]).
fn parse_seed(s: &str) -> Result<u64, String> {
    let t = s.trim();
    if let Some(rest) = t.strip_prefix('-') {
        if rest.parse::<u64>().is_ok() {
            return Err(format!(
                "expected an integer in [0, {}], got {t}",
                crate::study::MAX_SEED
            ));
        }
    }
    match t.parse::<u64>() {
        Ok(n) => crate::study::check_seed(n),
        // Beyond u64: the same sentence as for any seed above the cap.
        Err(_) if !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit()) => Err(format!(
            "expected an integer in [0, {}], got {t}",
            crate::study::MAX_SEED
        )),
        Err(_) => Err(format!("expected an integer seed, got `{s}`")),
    }
}

/// Prints an error to stderr, one `error:` line per line of it (a study with several
/// errors names each on its own line).
fn print_error(e: &dyn std::fmt::Display) {
    for line in e.to_string().lines() {
        eprintln!("error: {line}");
    }
}

/// Runs the command line; returns the exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // Help and version are what was asked for; everything else (including bare
            // `valvetol`, which prints the help because a subcommand is missing) is a
            // usage error.
            use clap::error::ErrorKind;
            let code = match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => 0,
                _ => EXIT_USAGE,
            };
            let _ = e.print();
            return code;
        }
    };
    match cli.command {
        Command::Run {
            study,
            out,
            samples,
            seed,
            backend,
            strict,
            quiet,
            force,
            resume,
            chunk_variants,
            shard,
            set,
        } => {
            let backend = backend.map(|b| match b {
                BackendArg::Cpu => BackendChoice::Cpu,
                BackendArg::Gpu => BackendChoice::Gpu,
                BackendArg::Auto => BackendChoice::Auto,
            });
            cmd_run(
                study,
                out,
                RunOptions {
                    samples,
                    seed,
                    backend,
                },
                RunFlags {
                    strict,
                    quiet,
                    force,
                    resume,
                    chunk_variants,
                    shard,
                    set,
                },
            )
        }
        Command::Merge {
            shards,
            out,
            strict,
            force,
        } => cmd_merge(&shards, &out, strict, force),
        Command::Check { study, set } => cmd_check(study, &set),
        Command::Model { study, json } => cmd_model(study, json),
        Command::Keys => {
            print!("{}", crate::study::schema::key_reference());
            0
        }
        Command::Devices => cmd_devices(),
        Command::Report { dir } => match crate::outdir::claim_existing(&dir)
            .map_err(anyhow::Error::from)
            .and_then(|_held| report::write_reports(&dir))
        {
            Ok(files) => {
                for f in files {
                    eprintln!("wrote {}", f.display());
                }
                0
            }
            Err(e) => {
                eprintln!("error: {e}");
                1
            }
        },
        Command::Compare { run_a, run_b, out } => {
            match report::compare::compare(&run_a, &run_b, &out) {
                Ok(files) => {
                    for f in files {
                        println!("wrote {}", f.display());
                    }
                    0
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    1
                }
            }
        }
        Command::Trace {
            study,
            variant,
            nominal,
            speed,
            engine_rpm,
            out,
            every,
            samples,
            seed,
        } => cmd_trace(
            study,
            TraceArgs {
                variant: if nominal { None } else { variant },
                speed: match (speed, engine_rpm) {
                    (Some(c), _) => Some(TraceSpeed::Camshaft(c)),
                    (None, Some(e)) => Some(TraceSpeed::Engine(e)),
                    (None, None) => None,
                },
                out,
                every,
                samples,
                seed,
            },
        ),
    }
}

/// Arguments of `valvetol trace` (the variant is `None` for the nominal train).
struct TraceArgs {
    variant: Option<u64>,
    speed: Option<TraceSpeed>,
    out: PathBuf,
    every: Option<u64>,
    samples: Option<u64>,
    seed: Option<u64>,
}

/// The speed of `valvetol trace`, as given.
#[derive(Debug, Clone, Copy)]
enum TraceSpeed {
    /// `--speed` / `--camshaft-rpm`.
    Camshaft(f64),
    /// `--engine-rpm`.
    Engine(f64),
}

impl TraceSpeed {
    fn flag(self) -> String {
        match self {
            TraceSpeed::Camshaft(r) => format!("--speed {r}"),
            TraceSpeed::Engine(r) => format!("--engine-rpm {r}"),
        }
    }
}

/// Checks a speed of `valvetol trace` and gives it in camshaft rpm: a finite speed in
/// (0, [`crate::study::MAX_RPM`]] camshaft rpm.
fn check_trace_speed(speed: TraceSpeed) -> Result<f64, String> {
    let (rpm, cam) = match speed {
        TraceSpeed::Camshaft(r) => (r, r),
        TraceSpeed::Engine(r) => (r, r / 2.0),
    };
    if cam.is_finite() && cam > 0.0 && cam <= crate::study::MAX_RPM {
        Ok(cam)
    } else {
        Err(match speed {
            TraceSpeed::Camshaft(_) => format!(
                "--speed {rpm}: expected a camshaft speed in (0, {}] rpm, as in a study's camshaft_rpm (or give --engine-rpm)",
                crate::study::MAX_RPM
            ),
            TraceSpeed::Engine(_) => format!(
                "--engine-rpm {rpm}: expected an engine speed in (0, {}] rpm, as in a study's engine_rpm",
                2.0 * crate::study::MAX_RPM
            ),
        })
    }
}

/// `valvetol trace`: validates the variant and the speed against the study, then writes
/// the time history.
fn cmd_trace(path: PathBuf, args: TraceArgs) -> i32 {
    let s = match Study::load(&path) {
        Ok(s) => runner::apply_options(
            s,
            &RunOptions {
                samples: args.samples,
                seed: args.seed,
                backend: None,
            },
        ),
        Err(e) => {
            print_error(&e);
            return 1;
        }
    };
    if let Some(v) = args.variant {
        if v >= s.samples {
            eprintln!(
                "error: --variant {v}: {} has variants 0 to {} ({} samples{}); give an index of variants.csv",
                path.display(),
                s.samples - 1,
                s.samples,
                if args.samples.is_some() { ", from --samples" } else { "" }
            );
            return 1;
        }
    }
    let rpm = match args.speed {
        Some(r) => match check_trace_speed(r) {
            Ok(r) => r,
            Err(m) => {
                eprintln!("error: {m}");
                return 1;
            }
        },
        None => s.speeds_camshaft_rpm[0],
    };
    let flag = args
        .speed
        .map_or_else(|| "the first study speed".to_string(), TraceSpeed::flag);
    if !s.speeds_camshaft_rpm.iter().any(|x| (x - rpm).abs() < 1e-9) {
        let list = |k: f64| {
            s.speeds_camshaft_rpm
                .iter()
                .map(|x| crate::report::traces::rpm_label(k * x))
                .collect::<Vec<_>>()
                .join(", ")
        };
        eprintln!(
            "warning: {flag}: {} rpm camshaft ({} rpm engine) is not one of the study's speeds (camshaft {} rpm = engine {} rpm): the trace is made, but no run of this study has a row at this speed",
            crate::report::traces::rpm_label(rpm),
            crate::report::traces::rpm_label(2.0 * rpm),
            list(1.0),
            list(2.0)
        );
    }
    eprintln!(
        "tracing at {} rpm camshaft ({} rpm engine)",
        crate::report::traces::rpm_label(rpm),
        crate::report::traces::rpm_label(2.0 * rpm)
    );
    // The time grid of this speed must be bounded like a run's before it is allocated.
    let grid = Model::new(&s)
        .and_then(|m| crate::metrics::MetricLayout::for_study(&s, &m).map(|_| m))
        .map_err(|e| e.to_string())
        .and_then(|m| {
            crate::integrate::plan::plan_for_study(&s, &m, rpm).map_err(|e| e.to_string())
        })
        .and_then(|p| {
            crate::model::work::check_steps_per_revolution(&p, s.step.is_some())
                .map_err(|m| format!("{flag}: {m}"))
        });
    if let Err(m) = grid {
        for line in m.lines() {
            eprintln!("error: {line}");
        }
        return 1;
    }
    let every = args.every.map(|e| e.min(usize::MAX as u64) as usize);
    let written = crate::pipeline::histories::trace_one(&s, args.variant, rpm, every)
        .and_then(|t| report::traces::write_single_trace(&s, &t, &args.out));
    match written {
        Ok(files) => {
            for f in files {
                eprintln!("wrote {}", f.display());
            }
            0
        }
        Err(e) => {
            print_error(&e);
            1
        }
    }
}

fn cmd_devices() -> i32 {
    let adapters = crate::integrate::gpu::list_adapters();
    if adapters.is_empty() {
        println!(
            "no GPU adapter (for a software one, install Mesa's lavapipe: mesa-vulkan-drivers)"
        );
    }
    for a in &adapters {
        let kind = if a.hardware { "hardware" } else { "software" };
        println!("{kind:<8}  {a}");
    }
    let auto = match crate::integrate::gpu::GpuContext::hardware() {
        Ok(Some(c)) => format!("gpu on {}", c.describe()),
        _ => format!("cpu ({})", runner::cpu_device()),
    };
    println!("--backend auto uses: {auto}");
    0
}

/// Everything `check` and `run` verify before a variant is integrated: the study, its
/// model, the time grids, the memory and the work (bounded, with its estimated time).
fn check_before_integrating(
    study: &Study,
) -> Result<
    (
        Model,
        Vec<crate::integrate::plan::SpeedPlan>,
        crate::model::work::WorkEstimate,
    ),
    runner::RunError,
> {
    let m = Model::new(study)?;
    crate::metrics::MetricLayout::for_study(study, &m)?;
    let p = runner::plans(study, &m)?;
    runner::check_memory(study, &m, &p)?;
    let w = crate::model::work::check(study, &p, m.nominal.coordinates.len())?;
    Ok((m, p, w))
}

fn cmd_check(path: PathBuf, set: &[String]) -> i32 {
    let checked = load_study(&path, set)
        .map_err(runner::RunError::from)
        .and_then(|s| check_before_integrating(&s).map(|(m, p, w)| (s, m, p, w)));
    match checked {
        Ok((s, m, p, w)) => {
            if let Err(why) = crate::integrate::trace::nominal_follows_cam(&s, &m) {
                eprintln!("error: {}: {why}", path.display());
                return 1;
            }
            let samples = match s.auto_samples {
                // `samples = "auto"`: the count is decided as the run goes.
                Some(a) => format!(
                    "samples = \"auto\" ({} to at most {} samples)",
                    a.initial, a.max
                ),
                None => format!("{} samples", s.samples),
            };
            let nominal_top = m
                .modes
                .iter()
                .map(|x| x.frequency_hz)
                .fold(f64::NAN, f64::max);
            println!(
                "{}: valid — {} ({}), {samples}, {} speed(s), {} tolerance(s), {} coordinates, highest natural frequency {:.1} Hz nominal \
                 ({:.1} Hz at the stiffest tolerance corner, which sizes the step), step {:.3} µs",
                path.display(),
                s.name,
                s.topology,
                p.len(),
                s.tolerances().len(),
                m.nominal.coordinates.len(),
                nominal_top,
                m.highest_frequency_hz(),
                p.iter().map(|x| x.step).fold(f64::INFINITY, f64::min) * 1e6
            );
            println!(
                "work: {} variants × {} speed(s) × {} revolutions, up to {} steps per revolution = {:.3e} variant-steps; estimated run time on the CPU backend: {} (measured on {}; a GPU is faster)",
                w.variants,
                w.speeds,
                s.revolutions,
                w.max_steps_per_revolution,
                w.variant_steps,
                crate::model::work::describe_duration(w.cpu_seconds),
                crate::model::work::CPU_COST_MACHINE
            );
            print_preflight(&s, &m, &p, true);
            0
        }
        Err(e) => {
            print_error(&e);
            1
        }
    }
}

/// What a study can decide and its doubtful values (`crate::preflight`), and with
/// `defaults` every default in force (`crate::defaults`): on stdout for `check`, on
/// stderr at the start of `run` (whose stdout stays clean).
fn print_preflight(
    study: &Study,
    model: &Model,
    plans: &[crate::integrate::plan::SpeedPlan],
    defaults: bool,
) {
    let lines = crate::preflight::preflight(study, model).lines();
    let out = |l: &str| {
        if defaults {
            println!("{l}");
        } else {
            eprintln!("{l}");
        }
    };
    lines.iter().for_each(|l| out(l));
    if defaults {
        out("defaults in force (keys the study leaves out):");
        for d in crate::defaults::defaults_in_force(study, plans) {
            let v = d.value.as_str().map_or(d.value.to_string(), str::to_string);
            let unit = if d.unit == "-" { "" } else { d.unit.as_str() };
            out(&format!("  {} = {v} {unit} — {}", d.key, d.effect));
        }
    }
}

fn cmd_model(path: PathBuf, as_json: bool) -> i32 {
    // The criteria are checked against the train's metrics as a run checks them.
    let built = Study::load(&path).and_then(|s| {
        let m = Model::new(&s)?;
        crate::metrics::MetricLayout::for_study(&s, &m)?;
        Ok((s, m))
    });
    let (study, model) = match built {
        Ok(x) => x,
        Err(e) => {
            print_error(&e);
            return 1;
        }
    };
    if as_json {
        let v = serde_json::json!({
            "study": study.name,
            "topology": model.nominal.topology,
            "network": model.nominal,
            "equilibrium": model.equilibrium,
            "modes": model.modes,
        });
        println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
        return 0;
    }
    let text = crate::model::describe(&study, &model);
    // Ends with a newline, so a shell prompt does not follow on the last line.
    if text.ends_with('\n') {
        print!("{text}");
    } else {
        println!("{text}");
    }
    0
}

/// Flags of `valvetol run`.
struct RunFlags {
    strict: bool,
    quiet: bool,
    force: bool,
    resume: bool,
    chunk_variants: Option<u64>,
    shard: Option<crate::merge::ShardSpec>,
    set: Vec<String>,
}

/// The result of a run on stdout (progress and warnings go to stderr): one line per
/// criterion, then the overall verdict, in the words the reports use.
fn print_verdicts(summary: &crate::analysis::Summary) {
    use crate::report::data::verdict_word;
    for c in &summary.criteria {
        println!("  {:<13} {}", verdict_word(c.verdict), c.criterion.name);
    }
    println!("  overall: {}", verdict_word(summary.overall_verdict));
}

/// Loads a study with `--set` changes applied to its text (see [`apply_sets`]).
fn load_study(path: &Path, sets: &[String]) -> Result<Study, crate::study::StudyError> {
    if sets.is_empty() {
        return Study::load(path);
    }
    let file = || path.display().to_string();
    let text =
        crate::study::read_text_file(path, "the study file", crate::study::MAX_STUDY_FILE_BYTES)
            .map_err(|m| crate::study::StudyError::new(file(), None, "(file)", m))?;
    let changed = apply_sets(&text, sets)
        .map_err(|m| crate::study::StudyError::new(file(), None, "--set", m))?;
    Study::parse(&changed, path)
}

/// Applies `--set KEY=VALUE` changes to study text, keeping its layout (so the lines of
/// later errors still point at the file's own lines): `KEY` is a dotted path of a
/// section that exists, a key, and optionally a field of the key's inline table; a
/// `[[criteria]]` table is addressed by its 1-based number (`criteria.2.below`). A new
/// key may be added to an existing section or inline table; a new section may not (a
/// misspelt section would otherwise pass unnoticed into a run).
///
/// # Errors
/// The `--set` argument and what is wrong with it.
pub fn apply_sets(text: &str, sets: &[String]) -> Result<String, String> {
    let mut doc: toml_edit::DocumentMut = text
        .parse()
        .map_err(|e| format!("the study is not valid TOML, so no key can be set in it: {e}"))?;
    for arg in sets {
        let (key, raw) = arg.split_once('=').ok_or_else(|| {
            format!("{arg:?}: expected KEY=VALUE, e.g. --set lash.clearance_mm.nominal=0.18")
        })?;
        let parts: Vec<&str> = key.trim().split('.').map(str::trim).collect();
        if parts.len() < 2 || parts.iter().any(|p| p.is_empty()) {
            return Err(format!(
                "{arg:?}: expected section.key[.field]=VALUE, e.g. valve.mass_g.tol=0.5"
            ));
        }
        let value: toml_edit::Value = raw.trim().parse().map_err(|_| {
            format!(
                "{arg:?}: {:?} is not a TOML value: write a number (0.18), a quoted string (\"lhs\") or an inline table ({{ nominal = 45, tol = 0.9 }})",
                raw.trim()
            )
        })?;
        set_in(doc.as_item_mut(), &parts, 0, value, arg)?;
    }
    Ok(doc.to_string())
}

/// Sets `parts[at..]` below `item` (see [`apply_sets`]).
fn set_in(
    item: &mut toml_edit::Item,
    parts: &[&str],
    at: usize,
    value: toml_edit::Value,
    arg: &str,
) -> Result<(), String> {
    use toml_edit::{Item, Value};
    let part = parts[at];
    let here = parts[..=at].join(".");
    let above = parts[..at].join(".");
    let last = at + 1 == parts.len();
    match item {
        Item::Table(t) if last => {
            if t.get(part).is_some_and(|x| !x.is_value()) {
                return Err(format!(
                    "{arg:?}: {here} is a table, not a key: set one of its keys"
                ));
            }
            t[part] = Item::Value(value);
            Ok(())
        }
        Item::Table(t) => match t.get_mut(part) {
            Some(next) => set_in(next, parts, at + 1, value, arg),
            None => Err(format!(
                "{arg:?}: the study has no {here} (a --set changes a key of an existing section: check the spelling)"
            )),
        },
        Item::ArrayOfTables(a) => {
            let n = a.len();
            let k: usize = part
                .parse()
                .ok()
                .filter(|k| (1..=n).contains(k))
                .ok_or_else(|| {
                    format!("{arg:?}: {above} holds {n} tables, numbered 1 to {n}: got {part:?}")
                })?;
            if last {
                return Err(format!(
                    "{arg:?}: {here} is a table, not a key: set one of its keys"
                ));
            }
            let t = a
                .get_mut(k - 1)
                .ok_or_else(|| format!("{arg:?}: {above} has no table {k}"))?;
            let mut as_item = Item::Table(std::mem::take(t));
            let r = set_in(&mut as_item, parts, at + 1, value, arg);
            if let Item::Table(back) = as_item {
                *t = back;
            }
            r
        }
        Item::Value(Value::InlineTable(t)) if last => {
            t.insert(part, value);
            Ok(())
        }
        Item::Value(Value::InlineTable(_)) => Err(format!(
            "{arg:?}: {above} is an inline table, and its field {part} has no fields of its own"
        )),
        _ => Err(format!(
            "{arg:?}: {above} is a single value, not a table: set the whole key, e.g. --set '{above}={{ nominal = …, tol = … }}'"
        )),
    }
}

fn cmd_run(path: PathBuf, out: PathBuf, opts: RunOptions, flags: RunFlags) -> i32 {
    run_steps(path, out, opts, flags).unwrap_or_else(|code| code)
}

/// The steps of `valvetol run`, in order; a step that ends the command early returns
/// `Err(exit code)` after saying why.
fn run_steps(path: PathBuf, out: PathBuf, opts: RunOptions, flags: RunFlags) -> Result<i32, i32> {
    let RunFlags {
        strict,
        quiet,
        force,
        resume,
        chunk_variants,
        shard,
        set,
    } = flags;
    let study = load_run_study(&path, &opts, &set, shard.is_some())?;
    run_preflight(&study)?;
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let _held = claim_folder(&out, &command)?;
    let partial = out.join("partial");
    prepare_folder(&out, &partial, resume, force)?;
    let bar = progress_bar(quiet);
    let backend = select_backend(&study)?;
    bar.set_message(format!("{} on {}", study.name, backend.device()));
    let checkpoint = runner::Checkpoint {
        dir: partial.clone(),
        resume,
        chunk_variants,
    };
    // From here a signal stops the run at the next chunk or file (crate::interrupt).
    let _graceful = crate::interrupt::Graceful::enter();
    let output = run_variants(study, &backend, &bar, &checkpoint, shard, &partial)?;
    if let Some(spec) = shard {
        return Ok(finish_shard(&output, spec, &out, &partial, &command));
    }
    let summary = analyse_and_write(&output, &out, &partial, &command)?;
    print_run_end(&output, &summary, &out);
    if strict && summary.overall_verdict != Verdict::Pass {
        return Ok(2);
    }
    Ok(0)
}

/// Loads the study with its `--set`s and options, refusing what cannot be sharded.
fn load_run_study(
    path: &Path,
    opts: &RunOptions,
    set: &[String],
    sharded: bool,
) -> Result<Study, i32> {
    let study = match load_study(path, set) {
        Ok(s) => runner::apply_options(s, opts),
        Err(e) => {
            print_error(&e);
            return Err(1);
        }
    };
    if sharded && study.auto_samples.is_some() {
        eprintln!(
            "error: {}: [study] samples = \"auto\" decides its sample count as it runs, so it cannot be split into shards: give a sample count (--samples N) to run shards",
            path.display()
        );
        return Err(1);
    }
    if sharded && study.sobol_base_samples.is_some() {
        eprintln!(
            "error: {}: [sensitivity] method = \"sobol\" runs its design beside the whole run and is not split into shards: leave [sensitivity] out of a sharded study",
            path.display()
        );
        return Err(1);
    }
    Ok(study)
}

/// Checks everything that can be checked before a variant runs, and prints the preflight.
fn run_preflight(study: &Study) -> Result<(), i32> {
    // Everything that can be checked before a variant runs is checked before the folder
    // is touched (the run checks it again: the model is cheap).
    let checking = crate::pipeline::timing::phase("preflight");
    let checked = check_before_integrating(study);
    drop(checking);
    match checked {
        Ok((m, p, _)) => print_preflight(study, &m, &p, false),
        Err(e) => {
            print_error(&e);
            return Err(1);
        }
    }
    Ok(())
}

/// Claims (checks and locks) the output folder for the whole run.
fn claim_folder(out: &Path, command: &str) -> Result<crate::outdir::OutputFolder, i32> {
    // The folder is checked (a folder of valvetol's, no links) and locked for the whole
    // run before anything in it is looked at.
    crate::outdir::OutputFolder::claim(out, command).map_err(|e| {
        eprintln!("error: {e}");
        1
    })
}

/// Decides from what the folder holds (a finished run or shard, an interrupted run)
/// whether the run may go on, and clears what `--force` replaces.
fn prepare_folder(out: &Path, partial: &Path, resume: bool, force: bool) -> Result<(), i32> {
    if let Some(code) = crate::outdir::finished_leftover(out, resume) {
        return Err(code);
    }
    let shard_manifest = out.join(crate::merge::SHARD_MANIFEST);
    if shard_manifest.exists() {
        if !force {
            eprintln!(
                "error: {} already holds a finished shard ({}); use --force to run it again",
                out.display(),
                shard_manifest.display()
            );
            return Err(1);
        }
        // While the shard reruns, the folder must not look finished.
        if let Err(e) = std::fs::remove_file(&shard_manifest) {
            eprintln!("error: cannot remove {}: {e}", shard_manifest.display());
            return Err(1);
        }
    }
    if out.join("summary.json").exists() && !force {
        eprintln!(
            "error: {} already holds a finished run (summary.json); use --force to overwrite it",
            out.display()
        );
        return Err(1);
    }
    if partial.exists() && !resume && !force {
        eprintln!(
            "error: {} holds an interrupted run ({}); use --resume to continue it or --force to start over",
            out.display(),
            partial.display()
        );
        return Err(1);
    }
    if resume && !partial.join("manifest.json").exists() {
        eprintln!(
            "note: {} holds no interrupted run; starting from the first variant",
            out.display()
        );
    }
    if force {
        // The old finished run is replaced: while the new one runs, the folder must not
        // look finished (and an interrupted forced run can then be resumed).
        if let Err(e) = std::fs::remove_file(out.join("summary.json")) {
            if e.kind() != std::io::ErrorKind::NotFound {
                eprintln!(
                    "error: cannot remove {}: {e}",
                    out.join("summary.json").display()
                );
                return Err(1);
            }
        }
    }
    Ok(())
}

/// The run's progress bar: drawn on a terminal unless `--quiet`, hidden otherwise.
fn progress_bar(quiet: bool) -> indicatif::ProgressBar {
    let show = !quiet && std::io::stderr().is_terminal();
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(0);
    b.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} variant-speeds, {left}",
        )
        .map(|st| {
            // Time left from the run's average rate so far, and only once a tenth of
            // the work is done: the first blocks carry the start-up (model, shader,
            // first batch), which a rate from them alone would extrapolate (an
            // estimate of 89 s for a 4 s run).
            st.with_key(
                "left",
                |state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                    let f = state.fraction() as f64;
                    let t = state.elapsed().as_secs_f64();
                    let _ = if f < 0.1 || t < 1.0 {
                        write!(w, "estimating time left")
                    } else {
                        write!(w, "{:.0} s left", t * (1.0 - f) / f)
                    };
                },
            )
        })
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    b
}

/// Picks the backend the study asks for (or the best one available).
fn select_backend(study: &Study) -> Result<runner::Backend, i32> {
    runner::Backend::select(crate::model::friction::backend_choice(study)).map_err(|e| {
        eprintln!("error: {e}");
        1
    })
}

/// Runs the variants (all of them, or the shard's), checkpointing into `partial`; an
/// interrupted or failed run is reported and ends the command.
fn run_variants(
    study: Study,
    backend: &runner::Backend,
    bar: &indicatif::ProgressBar,
    checkpoint: &runner::Checkpoint,
    shard: Option<crate::merge::ShardSpec>,
    partial: &Path,
) -> Result<runner::RunOutput, i32> {
    let progress = |done: u64, total: u64| {
        bar.set_length(total);
        bar.set_position(done);
    };
    let running = crate::pipeline::timing::phase("run");
    let ran = match shard {
        Some(spec) => {
            let range = spec.range(study.samples);
            runner::run_range(study, backend, &progress, Some(checkpoint), range)
        }
        None => runner::run_checkpointed(study, backend, &progress, Some(checkpoint)),
    };
    drop(running);
    let output = match ran {
        Ok(o) => o,
        Err(runner::RunError::Interrupted {
            signal,
            finished,
            total,
        }) => {
            bar.abandon();
            return Err(crate::outdir::report_interrupted(
                signal, finished, total, partial,
            ));
        }
        Err(e) => {
            bar.abandon();
            return Err(crate::outdir::report_run_failed(&e, partial));
        }
    };
    bar.finish_and_clear();
    Ok(output)
}

/// Analyses the run and records its histories, writes the report and drops the
/// checkpoint it no longer needs.
fn analyse_and_write(
    output: &runner::RunOutput,
    out: &Path,
    partial: &Path,
    command: &str,
) -> Result<analysis::Summary, i32> {
    // The analysis (its discretisation check integrates a few trains again) and the
    // histories (they integrate the recorded trains) are independent; side by side they
    // fill the cores that each one's lone one-lane blocks leave idle.
    let (summary, histories) = rayon::join(
        || {
            let _t = crate::pipeline::timing::phase("analysis");
            analysis::analyse_polled(output, &crate::interrupt::check)
        },
        || {
            let _t = crate::pipeline::timing::phase("histories");
            crate::pipeline::histories::record(output)
        },
    );
    let summary = match summary {
        Ok(s) => s,
        Err(signal) => {
            let n = output.variants.len() as u64;
            return Err(crate::outdir::report_interrupted(signal, n, n, partial));
        }
    };
    let writing = crate::pipeline::timing::phase("report");
    let written = histories
        .and_then(|histories| report::write_run(output, &summary, &histories, out, command));
    drop(writing);
    if let Err(e) = written {
        let n = output.variants.len() as u64;
        return Err(crate::outdir::report_write_failed(&e, n, partial));
    }
    // summary.json is in place, written last: the chunks are no longer needed.
    if let Err(e) = runner::discard_checkpoint(partial) {
        eprintln!("warning: {e}");
    }
    Ok(summary)
}

/// Prints the run's warnings, what was resumed, the one-line result and the verdicts.
fn print_run_end(output: &runner::RunOutput, summary: &analysis::Summary, out: &Path) {
    for w in &output.warnings {
        eprintln!("warning: {w}");
    }
    if output.resumed_variants > 0 {
        eprintln!(
            "resumed: {} of {} variants read back from the interrupted run",
            output.resumed_variants, output.study.samples
        );
    }
    eprintln!(
        "{}: {} variants × {} speed(s) on {} in {:.1} s → {}",
        output.study.name,
        output.study.samples,
        output.plans.len(),
        output.device,
        output.run_time_s,
        out.display()
    );
    print_verdicts(summary);
}

/// After a shard's variants ran: writes the shard (no statistics, no report).
fn finish_shard(
    output: &runner::RunOutput,
    spec: crate::merge::ShardSpec,
    out: &std::path::Path,
    partial: &std::path::Path,
    command: &str,
) -> i32 {
    if let Err(e) = crate::merge::write_shard(output, spec, out, command) {
        eprintln!("error: {e}");
        return 1;
    }
    if let Err(e) = runner::discard_checkpoint(partial) {
        eprintln!("warning: {e}");
    }
    let range = spec.range(output.study.samples);
    if output.resumed_variants > 0 {
        eprintln!(
            "resumed: {} of {} variants read back from the interrupted run",
            output.resumed_variants,
            range.end - range.start
        );
    }
    eprintln!(
        "{}: shard {spec}, variants {}..{} of {} × {} speed(s) on {} in {:.1} s → {} (a shard: merge all {} with `valvetol merge`)",
        output.study.name,
        range.start,
        range.end,
        output.study.samples,
        output.plans.len(),
        output.device,
        output.run_time_s,
        out.display(),
        spec.count
    );
    0
}

fn cmd_merge(shards: &[PathBuf], out: &std::path::Path, strict: bool, force: bool) -> i32 {
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let _held = match crate::outdir::OutputFolder::claim(out, &command) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return 1;
        }
    };
    if out.join("summary.json").exists() && !force {
        eprintln!(
            "error: {} already holds a finished run (summary.json); use --force to overwrite it",
            out.display()
        );
        return 1;
    }
    let merged = match crate::merge::merge(shards) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {e}");
            return 1;
        }
    };
    let output = &merged.output;
    let summary = analysis::analyse(output);
    let mut extra = serde_json::Map::new();
    extra.insert("shards".into(), merged.shards.clone());
    let _graceful = crate::interrupt::Graceful::enter();
    let written = crate::pipeline::histories::record(output).and_then(|histories| {
        report::write_run_with(output, &summary, &histories, out, &command, extra)
    });
    if let Err(e) = written {
        if let Some(signal) = e.downcast_ref::<crate::interrupt::Interrupted>() {
            eprintln!(
                "{signal} while the merged run was written: {} holds no finished run; run the same merge again",
                out.display()
            );
            return signal.exit_code();
        }
        eprintln!("error: {e}");
        return 1;
    }
    eprintln!(
        "{}: merged {} shard(s), {} variants × {} speed(s) → {}",
        output.study.name,
        shards.len(),
        output.study.samples,
        output.plans.len(),
        out.display()
    );
    print_verdicts(&summary);
    if strict && summary.overall_verdict != Verdict::Pass {
        return 2;
    }
    0
}
