//! `c2t bench`: methods side by side on generated instance families, in the paper's table
//! layout, or one of the suites.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use c2t::bench::{BenchRow, Family, Method, MethodKind, Suite, SuiteMethod, SuiteModel};
use c2t::model::backend::DeviceChoice;
use c2t::model::decode::InferenceOptions;
use c2t::rng::derive_seed;
use c2t::search::SearchOptions;
use c2t::{generate, solve_with_stop, validate, EnvOptions, Instance, Solver, Summary};

use crate::files::load_model;
use crate::solver::{search_after, stopwatch};

/// The index of the shipped models, by variant (the web page reads it too).
const MODEL_INDEX: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/index.json");

#[derive(clap::Args)]
pub struct BenchArgs {
    /// A suite of families and methods: one of the paper's experiments, scale (Table I),
    /// structures (Table II) or observability (Table III), or robustness (ours: families
    /// unlike the training mix); `--family` replaces its families, `--solver` adds methods.
    #[arg(long, value_parser = Suite::parse)]
    suite: Option<Suite>,
    /// An instance family: a preset (T100U4, T120U4-long-chain, ...) or
    /// T<m>U<n>[-<structure>][@<range>], then any of +layout=disk|square|clusters|ring,
    /// +base=annulus|anywhere|centre, +deps=P (0 to 1) and +depth=H. Repeat for several.
    #[arg(long = "family", required_unless_present = "suite", value_parser = Family::parse)]
    families: Vec<Family>,
    /// A method: [LABEL=]greedy | random | search | exact | model:FILE; a model may take
    /// ,samples=N, ,beam=WIDTHxEXPANSION (beam search with greedy rollouts), ,symmetries,
    /// ,radius=R (partial observability), and ,then-search=SECONDS
    /// (the search warm-started from the model's plan) or ,budget=SECONDS (the same search,
    /// until model and search together have taken that long); the search and the exact solver
    /// ,time=SECONDS, the search ,iterations=N (with time alone, time is its stop; with
    /// both, the first reached). Repeat for several.
    #[arg(long = "solver", required_unless_present = "suite")]
    solvers: Vec<Method>,
    /// Instances per family (default 100, or 10 for a suite).
    #[arg(long)]
    count: Option<u64>,
    /// For a suite: the time limit of the search and the exact solver, in seconds.
    #[arg(long, default_value_t = 2.0)]
    time_limit: f64,
    /// For a suite: the model index naming the models by variant.
    #[arg(long, default_value = MODEL_INDEX)]
    models: PathBuf,
    /// Seed of the instances (each family draws instances 0..count of this seed).
    #[arg(long, default_value_t = 2026)]
    seed: u64,
    /// Also compare every method with the one of this label, instance by instance: the mean
    /// difference of their ATCR with its 95% interval, and the instances each is ahead on.
    /// Given several times, every method is compared with each of them in turn.
    #[arg(long, value_name = "LABEL")]
    paired_against: Vec<String>,
    /// Solve this many instances at a time, each on a thread of its own (one per core at
    /// most is wise: a timed method's budget is wall-clock time). The plans, and so the
    /// ATCR, are those of one job; each instance's time is its own.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=256))]
    jobs: u32,
    /// Print JSON instead of Markdown.
    #[arg(long)]
    json: bool,
}

/// The models of the model index (`models/index.json`), by variant.
fn suite_models(index: &Path) -> Result<Vec<SuiteModel>> {
    #[derive(serde::Deserialize)]
    struct Index {
        models: Vec<Entry>,
    }
    #[derive(serde::Deserialize)]
    struct Entry {
        id: String,
        label: String,
        file: String,
    }
    let text = std::fs::read_to_string(index).with_context(|| index.display().to_string())?;
    let parsed: Index = serde_json::from_str(&text).with_context(|| index.display().to_string())?;
    let root = index.parent().and_then(Path::parent).unwrap_or(Path::new("."));
    Ok(parsed
        .models
        .into_iter()
        .map(|m| SuiteModel { variant: m.id, label: m.label, file: root.join(&m.file).to_string_lossy().into_owned() })
        .collect())
}

/// What the run was measured on, for the tables.
fn machine(device: DeviceChoice) -> serde_json::Value {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let threads = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    serde_json::json!({ "cpu": cpu, "threads": threads, "os": std::env::consts::OS, "arch": std::env::consts::ARCH, "backend": device.backend() })
}

/// The solver a method runs, its model loaded onto the device; the random policy is
/// reseeded per instance.
fn solver_of(method: &Method, device: DeviceChoice) -> Result<Solver> {
    Ok(match &method.kind {
        MethodKind::Greedy => Solver::Greedy,
        MethodKind::Random => Solver::Random(0),
        MethodKind::Search { iterations } => {
            Solver::Search(SearchOptions { iterations: *iterations, ..Default::default() }, None)
        }
        MethodKind::Exact => Solver::exact(method.time_limit, None)?,
        MethodKind::Model { file, samples, temperature, symmetries, beam } => Solver::Model(
            Box::new(load_model(Path::new(file), device)?),
            InferenceOptions {
                samples: *samples,
                temperature: *temperature,
                symmetries: *symmetries,
                seed: 0,
                beam: *beam,
            },
        ),
    })
}

/// How one instance went for a method: its ATCR and seconds, or the solver's refusal.
type Solved = std::result::Result<(f64, f64), String>;

/// One method on one family's instances, `jobs` at a time: every plan checked, a row of the
/// table. A solver that refuses an instance (the exact one on large sizes) gets a row with
/// its reason, the first refusal in instance order, rather than ending the run.
fn measure(
    family: &Family,
    instances: &[Instance],
    method: &Method,
    solver: &Solver,
    seed: u64,
    jobs: usize,
) -> Result<BenchRow> {
    let label = &method.label;
    let env = EnvOptions::with_optional_radius(method.radius)?;
    let solve_one = |i: usize| -> Result<Solved> {
        let instance = &instances[i];
        let solver = match solver {
            Solver::Random(_) => Solver::Random(derive_seed(seed, i as u64)),
            other => other.clone(),
        };
        let start = Instant::now();
        let solved =
            solve_with_stop(instance, env, &solver, &mut stopwatch(method.time_limit, false)).and_then(|outcome| {
                let seconds = method.then_search.map(|then| then.seconds_left(start.elapsed().as_secs_f64()));
                search_after(instance, outcome, seconds)
            });
        let outcome = match solved {
            Ok(outcome) => outcome,
            Err(e) => return Ok(Err(e.to_string())),
        };
        let seconds = start.elapsed().as_secs_f64();
        let report = validate(instance, &outcome.plan);
        if !report.is_valid() {
            bail!("{}: {label} produced an invalid plan: {}", instance.name(), report.violations[0]);
        }
        Ok(Ok((report.metrics.atcr, seconds)))
    };
    let (mut atcr, mut seconds) = (Vec::new(), Vec::new());
    let mut failed = None;
    for (i, solved) in crate::solver::in_order(instances.len(), jobs, solve_one).enumerate() {
        match solved? {
            Ok((a, s)) => {
                atcr.push(a);
                seconds.push(s);
            }
            Err(e) => {
                eprintln!("{}: {label}: {e}", instances[i].name());
                failed = Some(e);
                break;
            }
        }
    }
    if failed.is_none() {
        eprintln!("{}: {label}: ATCR {}", family.name, Summary::of(&atcr));
    }
    Ok(BenchRow {
        family: family.name.clone(),
        method: label.clone(),
        atcr: Summary::of(&atcr),
        seconds: Summary::of(&seconds),
        gap: 0.0,
        failed,
        per_instance: atcr,
    })
}

pub fn run(args: BenchArgs, device: DeviceChoice) -> Result<()> {
    let count = args.count.unwrap_or(if args.suite.is_some() { 10 } else { 100 });
    let mut families = args.families.clone();
    let mut methods = Vec::new();
    let mut missing = Vec::new();
    if let Some(suite) = args.suite {
        if !(args.time_limit.is_finite() && args.time_limit > 0.0) {
            bail!("--time-limit must be positive seconds");
        }
        if families.is_empty() {
            families = suite.families().iter().map(|f| Family::parse(f)).collect::<Result<_, _>>()?;
        }
        for method in suite.methods(&suite_models(&args.models)?, args.time_limit) {
            match method {
                SuiteMethod::Ready(method) => methods.push(method),
                SuiteMethod::Missing { label, reason } => missing.push((label, reason)),
            }
        }
    }
    methods.extend(args.solvers.iter().cloned());
    for label in &args.paired_against {
        c2t::bench::check_against(methods.iter().map(|m| m.label.as_str()), label).context("--paired-against")?;
    }
    let solvers = methods.iter().map(|m| solver_of(m, device)).collect::<Result<Vec<_>>>()?;
    let mut rows = Vec::new();
    for family in &families {
        let instances = (0..count).map(|i| generate(&family.config, args.seed, i)).collect::<Result<Vec<_>, _>>()?;
        for (method, solver) in methods.iter().zip(&solvers) {
            rows.push(measure(family, &instances, method, solver, args.seed, args.jobs as usize)?);
        }
    }
    for (label, reason) in &missing {
        for family in &families {
            rows.push(BenchRow {
                family: family.name.clone(),
                method: label.clone(),
                atcr: Summary::of(&[]),
                seconds: Summary::of(&[]),
                gap: 0.0,
                failed: Some(reason.clone()),
                per_instance: Vec::new(),
            });
        }
    }
    c2t::bench::fill_gaps(&mut rows);
    let mut paired = None;
    for label in &args.paired_against {
        let rows = c2t::bench::paired(&rows, label).context("--paired-against")?;
        paired.get_or_insert_with(Vec::new).extend(rows);
    }
    let machine = machine(device);
    if args.json {
        let mut out = serde_json::json!({ "suite": args.suite.map(|s| s.name()), "count": count, "seed": args.seed, "machine": machine, "rows": rows });
        if let Some(paired) = &paired {
            out["paired"] = serde_json::to_value(paired)?;
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        if let Some(suite) = args.suite {
            println!(
                "Suite {}: {count} instances per family from seed {}; search and exact limited to {} s; {} ({} threads), backend {}.\n",
                suite.name(),
                args.seed,
                args.time_limit,
                machine["cpu"].as_str().unwrap_or("unknown"),
                machine["threads"],
                machine["backend"].as_str().unwrap_or("")
            );
        }
        print!("{}", c2t::bench::markdown(&rows));
        if let Some(paired) = &paired {
            print!("\n{}", c2t::bench::paired_markdown(paired));
        }
    }
    Ok(())
}
