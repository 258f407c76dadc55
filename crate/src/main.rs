//! `c2t`: the command-line facade over the core library. It parses arguments, reads and
//! writes files, and keeps time; everything else happens in the library.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Args, Parser, Subcommand};

use c2t::generator::DependencyStats;
use c2t::model::backend::DeviceChoice;
use c2t::model::decode::InferenceOptions;
use c2t::rng::derive_seed;
use c2t::{
    generate, solve_with_stop, validate, EnvOptions, GeneratorConfig, Instance, LoadedModel, Plan, Preset, Solver,
    SolverName, Structure, Summary,
};

#[derive(Parser)]
#[command(name = "c2t", version, about = "Precedence-aware multi-UAV task allocation (C2T-JA)")]
struct Cli {
    /// Where the policy network computes: cpu (burn's flex backend) or gpu (wgpu's default
    /// adapter; needs a build with `--features wgpu`).
    #[arg(long, global = true, default_value = "cpu")]
    device: String,
    #[command(subcommand)]
    command: Command,
}

/// The device `--device` names, set once in `main`.
static DEVICE: std::sync::OnceLock<DeviceChoice> = std::sync::OnceLock::new();

/// The device `--device` names (the CPU until `main` has parsed it).
fn device_choice() -> DeviceChoice {
    DEVICE.get().copied().unwrap_or(DeviceChoice::Cpu)
}

/// Opens the device `--device` names.
fn compute_device() -> Result<burn::prelude::Device, Failure> {
    let choice = device_choice();
    choice.open().map_err(|e| Failure(format!("--device {}: {e}", choice.name())))
}

#[derive(Subcommand)]
enum Command {
    /// Generate instances with the scenario generator.
    Generate(GenerateArgs),
    /// List the named presets of the paper's settings.
    Presets,
    /// Solve an instance and write the plan (or the trace).
    Solve(SolveArgs),
    /// Check a plan (or trace) against an instance and print its metrics.
    Validate(ValidateArgs),
    /// Solve every instance in a folder and summarize the results.
    Eval(EvalArgs),
    /// Train a policy network with REINFORCE and a greedy-rollout baseline.
    Train(TrainArgs),
    /// Recompute a model's BatchNorm statistics as plain means over batches drawn as in
    /// training (precise BatchNorm); the weights are kept.
    Calibrate(CalibrateArgs),
    /// Compare solvers on generated instance families, in the paper's table layout.
    Bench(BenchArgs),
    /// Serve the web pages (index.html, web/, pkg/, models/) on localhost.
    Serve(ServeArgs),
}

#[derive(Args)]
struct ServeArgs {
    /// The port; 0 picks a free one.
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// The folder to serve: the repository root.
    #[arg(long, default_value = ".")]
    root: PathBuf,
}

#[derive(Args)]
struct BenchArgs {
    /// A suite of families and methods: one of the paper's experiments, scale (Table I),
    /// structures (Table II) or observability (Table III), or robustness (ours: families
    /// unlike the training mix); `--family` replaces its families, `--solver` adds methods.
    #[arg(long)]
    suite: Option<String>,
    /// An instance family: a preset (T100U4, T120U4-long-chain, ...) or
    /// T<m>U<n>[-<structure>][@<range>], then any of +layout=disk|square|clusters|ring,
    /// +base=annulus|anywhere|centre, +deps=P (0 to 1) and +depth=H. Repeat for several.
    #[arg(long = "family", required_unless_present = "suite")]
    families: Vec<String>,
    /// A method: [LABEL=]greedy | random | search | exact | model:FILE; a model may take
    /// ,samples=N, ,symmetries, ,radius=R (partial observability), and ,then-search=SECONDS
    /// (the search warm-started from the model's plan) or ,budget=SECONDS (the same search,
    /// until model and search together have taken that long); the search and the exact solver
    /// ,time=SECONDS, the search ,iterations=N (with time alone, time is its stop; with
    /// both, the first reached). Repeat for several.
    #[arg(long = "solver", required_unless_present = "suite")]
    solvers: Vec<String>,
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
    /// Print JSON instead of Markdown.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct TrainArgs {
    /// The training configuration (TOML); see `configs/`.
    #[arg(long, required_unless_present = "resume")]
    config: Option<PathBuf>,
    /// The run folder: checkpoint, metrics, curves and the trained model go here.
    #[arg(long)]
    out: PathBuf,
    /// Continue the run in `--out` from its last checkpoint. With `--config`, the config
    /// must be the saved one, except that it may raise `epochs` and `imitation_epochs`
    /// (for epochs still ahead) to extend the run.
    #[arg(long)]
    resume: bool,
    /// Start a new run from this model's weights instead of fresh ones (the network must
    /// be the config's); the optimizer starts afresh.
    #[arg(long, conflicts_with = "resume")]
    init: Option<PathBuf>,
    /// Train this network variant instead of the config's (c2t-ja, am-joint, no-cga,
    /// no-pha, no-ce), so that one config trains each variant of a comparison. The run
    /// folder's config.toml records the variant trained.
    #[arg(long, conflicts_with = "resume")]
    variant: Option<String>,
}

#[derive(Args)]
struct CalibrateArgs {
    /// The model to calibrate.
    #[arg(long)]
    model: PathBuf,
    /// A training configuration (TOML) whose data mix, batch size and seed the
    /// calibration batches are drawn with: the model's own, from its run folder or card.
    #[arg(long)]
    config: PathBuf,
    /// Number of calibration batches.
    #[arg(long, default_value_t = 16)]
    batches: usize,
    /// Also keep the decoder's statistics round by round (see `RoundNorm`): each round
    /// is normalized at inference as training normalizes it, with that round's statistics.
    #[arg(long)]
    by_round: bool,
    /// Where to write the calibrated model (may be `--model` itself).
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
struct GenerateArgs {
    /// A preset from `c2t presets`, for instance T100U4; other size flags override it.
    #[arg(long)]
    preset: Option<String>,
    /// A family as `c2t bench --family` names it (a preset or T<m>U<n>[-<structure>][@<range>],
    /// for instance T100U4-divergent@2.0): with the same --seed, the instances that bench
    /// draws for it. Other size flags override it.
    #[arg(long, conflicts_with = "preset")]
    family: Option<String>,
    /// Dependency structure: mixed, long-chain, convergent or divergent.
    #[arg(long)]
    structure: Option<String>,
    /// Number of tasks.
    #[arg(long)]
    tasks: Option<usize>,
    /// Number of UAVs.
    #[arg(long)]
    uavs: Option<usize>,
    /// Flight range of every UAV.
    #[arg(long, allow_negative_numbers = true)]
    range: Option<f64>,
    /// Seed of the batch; instance i of a batch depends only on the seed and i.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of instances.
    #[arg(long, default_value_t = 1)]
    count: u64,
    /// A folder to write `NAME.json` files into, or `-` for standard output (one instance).
    #[arg(long, default_value = "-")]
    out: String,
}

#[derive(Args)]
struct SolverArgs {
    /// The solver: greedy, random or model.
    #[arg(long, default_value = "greedy")]
    solver: String,
    /// The model file for `--solver model` (a `.c2t` file); the shipped C2T-JA model,
    /// models/cpu-pomo-lowlr-c2t-ja/model.c2t, by default.
    #[arg(long)]
    model: Option<PathBuf>,
    /// With `--solver model`: also sample this many episodes and keep the best plan.
    #[arg(long, default_value_t = 0)]
    samples: usize,
    /// With `--solver model`: decode all 8 symmetries of the square and keep the best plan.
    #[arg(long)]
    symmetries: bool,
    /// With `--solver search` or `exact`: stop after this many seconds, keeping the best
    /// plan so far. Given alone, it is the search's only stop; given with `--iterations`,
    /// the search stops at whichever limit it reaches first.
    #[arg(long)]
    time_limit: Option<f64>,
    /// With `--solver search`: stop after this many iterations (deterministic for `--seed`).
    /// Default: 2000 when no `--time-limit` is given, no limit when one is.
    #[arg(long)]
    iterations: Option<usize>,
    /// With `--solver search`: start from this plan (a model's, say) instead of the greedy one.
    #[arg(long)]
    warm_start: Option<PathBuf>,
    /// Seed of randomized solvers.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Partial observability: tasks become known within this distance of the base or a UAV.
    #[arg(long, allow_negative_numbers = true)]
    perception_radius: Option<f64>,
}

#[derive(Args)]
struct SolveArgs {
    /// The instance file (`-` for standard input).
    instance: String,
    #[command(flatten)]
    solver: SolverArgs,
    /// Where to write the plan; `-` for standard output.
    #[arg(long, default_value = "-")]
    out: String,
    /// Write a `c2t-trace/1` (the plan with every round's joint action and state) instead.
    #[arg(long)]
    trace: bool,
}

#[derive(Args)]
struct ValidateArgs {
    /// The instance file.
    instance: String,
    /// The plan file, or a trace file (`-` for standard input).
    plan: String,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct EvalArgs {
    /// A folder of instance files (every `*.json` in it).
    dir: PathBuf,
    #[command(flatten)]
    solver: SolverArgs,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

/// An error for the user: printed on standard error, exit status 1.
struct Failure(String);

impl<E: std::fmt::Display> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure(e.to_string())
    }
}

type Outcome = Result<(), Failure>;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match DeviceChoice::parse(&cli.device) {
        Ok(choice) => {
            DEVICE.get_or_init(|| choice);
            Ok(())
        }
        Err(e) => Err(Failure(format!("--device: {e}"))),
    };
    let result = result.and_then(|()| match cli.command {
        Command::Generate(args) => run_generate(args),
        Command::Presets => run_presets(),
        Command::Solve(args) => run_solve(args),
        Command::Validate(args) => run_validate(args),
        Command::Eval(args) => run_eval(args),
        Command::Train(args) => run_train(args),
        Command::Calibrate(args) => run_calibrate(args),
        Command::Bench(args) => run_bench(args),
        Command::Serve(args) => run_serve(args),
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure(message)) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

fn read_input(path: &str) -> Result<String, Failure> {
    let mut text = String::new();
    if path == "-" {
        std::io::stdin().read_to_string(&mut text).map_err(|e| Failure(format!("standard input: {e}")))?;
    } else {
        text = std::fs::read_to_string(path).map_err(|e| Failure(format!("{path}: {e}")))?;
    }
    Ok(text)
}

fn read_instance(path: &str) -> Result<Instance, Failure> {
    Instance::from_json(&read_input(path)?).map_err(|e| Failure(format!("{path}: {e}")))
}

/// Writes a file by way of a temporary file and a rename, so that an interrupted write
/// never leaves a half-written file where a good one was.
fn write_atomic(path: &Path, text: impl AsRef<[u8]>) -> Outcome {
    let file_name = path.file_name().ok_or_else(|| Failure(format!("{}: not a file path", path.display())))?;
    let temporary = path.with_file_name(format!(".{}.tmp", file_name.to_string_lossy()));
    std::fs::write(&temporary, text).map_err(|e| Failure(format!("{}: {e}", temporary.display())))?;
    std::fs::rename(&temporary, path).map_err(|e| Failure(format!("{}: {e}", path.display())))?;
    Ok(())
}

fn write_output(out: &str, text: &str) -> Outcome {
    if out == "-" {
        std::io::stdout().write_all(text.as_bytes()).map_err(|e| Failure(format!("standard output: {e}")))?;
        Ok(())
    } else {
        write_atomic(Path::new(out), text)
    }
}

fn env_options(radius: Option<f64>) -> Result<EnvOptions, Failure> {
    match radius {
        None => Ok(EnvOptions::full_information()),
        Some(r) => Ok(EnvOptions::with_perception_radius(r)?),
    }
}

#[cfg(feature = "exact")]
fn exact_solver(time_limit: Option<f64>, warm: Option<Plan>) -> Result<Solver, Failure> {
    Ok(Solver::Exact(c2t::exact::MipOptions { time_limit, ..Default::default() }, warm))
}

#[cfg(not(feature = "exact"))]
fn exact_solver(_: Option<f64>, _: Option<Plan>) -> Result<Solver, Failure> {
    Err(Failure("this c2t was built without the exact solver: build with `--features exact`".into()))
}

/// For `c2t solve --solver exact`: solves, and prints the MIP's status, objective, bound
/// and gap on stderr. `None` for the other solvers.
#[cfg(feature = "exact")]
fn solve_exact_reporting(
    instance: &Instance,
    env: EnvOptions,
    solver: &Solver,
) -> Result<Option<c2t::Rollout>, Failure> {
    if let Solver::Exact(options, warm) = solver {
        let start = c2t::solve::start_plan(instance, env, warm.as_ref())?;
        let started = Instant::now();
        let result = c2t::exact::solve_mip(instance, options, Some(&start))?;
        eprintln!(
            "exact: status {:?}, objective {}, bound {:.4}, gap {:.2}%, {} rounds, {} variables, {:.2}s",
            result.status,
            result.objective,
            result.bound,
            100.0 * result.gap,
            result.rounds,
            result.variables,
            started.elapsed().as_secs_f64()
        );
        let env = c2t::replay(instance, &result.plan, EnvOptions::default())?;
        return Ok(Some(c2t::Rollout { plan: env.plan(), trace: env.trace(), reward: env.reward() }));
    }
    Ok(None)
}

#[cfg(not(feature = "exact"))]
fn solve_exact_reporting(_: &Instance, _: EnvOptions, _: &Solver) -> Result<Option<c2t::Rollout>, Failure> {
    Ok(None)
}

fn warm_start_of(solver: &Solver) -> Option<&Plan> {
    match solver {
        Solver::Search(_, warm) => warm.as_ref(),
        #[cfg(feature = "exact")]
        Solver::Exact(_, warm) => warm.as_ref(),
        _ => None,
    }
}

/// The search's stop rule: a time limit if one is given, and a progress line on standard
/// error every two seconds when `verbose`.
fn stopwatch(limit: Option<f64>, verbose: bool) -> impl FnMut(c2t::search::SearchProgress) -> bool {
    let start = Instant::now();
    let mut last_report = 0.0;
    move |progress| {
        let elapsed = start.elapsed().as_secs_f64();
        if verbose && elapsed - last_report >= 2.0 {
            last_report = elapsed;
            eprintln!(
                "search: {:.0}s, iteration {}, best reward {}, current {}",
                elapsed, progress.iteration, progress.best_reward, progress.current_reward
            );
        }
        limit.is_none_or(|l| elapsed < l)
    }
}

/// Loads a model file onto the `--device`.
fn load_model(path: &Path) -> Result<LoadedModel, Failure> {
    let bytes = std::fs::read(path).map_err(|e| Failure(format!("{}: {e}", path.display())))?;
    let device = compute_device()?;
    let (header, network) =
        c2t::model::store::from_bytes(&bytes, &device).map_err(|e| Failure(format!("{}: {e}", path.display())))?;
    Ok(LoadedModel { header, network, device })
}

/// The search's iteration limit: the one given, else none when a time limit is the stop,
/// else the default.
fn search_iterations(iterations: Option<usize>, time_limit: Option<f64>) -> usize {
    match (iterations, time_limit) {
        (Some(n), _) => n,
        (None, Some(_)) => usize::MAX,
        (None, None) => c2t::search::SearchOptions::default().iterations,
    }
}

/// Builds the solver the flags name; `seed` feeds the randomized ones.
fn build_solver(args: &SolverArgs, seed: u64, model: Option<&LoadedModel>) -> Result<Solver, Failure> {
    let name = SolverName::parse(&args.solver).map_err(Failure)?;
    if name != SolverName::Model && (args.model.is_some() || args.samples > 0 || args.symmetries) {
        return Err(Failure("--model, --samples and --symmetries go with --solver model".into()));
    }
    if name != SolverName::Search && args.iterations.is_some() {
        return Err(Failure("--iterations goes with --solver search".into()));
    }
    if !matches!(name, SolverName::Search | SolverName::Exact)
        && (args.time_limit.is_some() || args.warm_start.is_some())
    {
        return Err(Failure("--time-limit and --warm-start go with --solver search or exact".into()));
    }
    Ok(match name {
        SolverName::Greedy => Solver::Greedy,
        SolverName::Random => Solver::Random(seed),
        SolverName::Search | SolverName::Exact => {
            let warm = match &args.warm_start {
                Some(path) => {
                    let text = read_input(&path.to_string_lossy())?;
                    Some(
                        Plan::from_plan_or_trace_json(&text)
                            .map_err(|e| Failure(format!("{}: {e}", path.display())))?,
                    )
                }
                None => None,
            };
            if args.time_limit.is_some_and(|t| !(t.is_finite() && t > 0.0)) {
                return Err(Failure("--time-limit must be a positive number of seconds".into()));
            }
            if name == SolverName::Exact {
                return exact_solver(args.time_limit, warm);
            }
            let options = c2t::search::SearchOptions {
                iterations: search_iterations(args.iterations, args.time_limit),
                seed,
                ..Default::default()
            };
            Solver::Search(options, warm)
        }
        SolverName::Model => {
            let model = model.ok_or_else(|| {
                Failure(format!("--solver model needs --model FILE (the shipped model {DEFAULT_MODEL} is missing)"))
            })?;
            let options = InferenceOptions { samples: args.samples, symmetries: args.symmetries };
            Solver::Model(Box::new(model.clone()), options)
        }
    })
}

/// The shipped C2T-JA model, used by `--solver model` without `--model`.
const DEFAULT_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/cpu-pomo-lowlr-c2t-ja/model.c2t");
/// The index of the shipped models, by variant (the web page reads it too).
const MODEL_INDEX: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/index.json");

fn model_for(args: &SolverArgs) -> Result<Option<LoadedModel>, Failure> {
    match (&args.model, args.solver.as_str()) {
        (Some(path), _) => load_model(path).map(Some),
        (None, "model") if Path::new(DEFAULT_MODEL).is_file() => load_model(Path::new(DEFAULT_MODEL)).map(Some),
        _ => Ok(None),
    }
}

fn generator_config(args: &GenerateArgs) -> Result<GeneratorConfig, Failure> {
    let mut config = match (&args.preset, &args.family) {
        (Some(name), _) => Preset::find(name)?.config(),
        (None, Some(name)) => c2t::bench::Family::parse(name)?.config,
        (None, None) => {
            let missing: Vec<&str> = [("--tasks", args.tasks.is_none()), ("--uavs", args.uavs.is_none())]
                .iter()
                .filter(|(_, absent)| *absent)
                .map(|(flag, _)| *flag)
                .collect();
            if !missing.is_empty() {
                return Err(Failure(format!("without --preset or --family, give {}", missing.join(" and "))));
            }
            GeneratorConfig::new(Structure::Mixed, 0, 0, 1.8)
        }
    };
    if let Some(s) = &args.structure {
        config.structure = Structure::parse(s)?;
    }
    config.tasks = args.tasks.unwrap_or(config.tasks);
    config.uavs = args.uavs.unwrap_or(config.uavs);
    config.range = args.range.unwrap_or(config.range);
    Ok(config)
}

fn run_generate(args: GenerateArgs) -> Outcome {
    let config = generator_config(&args)?;
    if args.count == 0 {
        return Err(Failure("--count must be at least 1".into()));
    }
    if args.out == "-" && args.count > 1 {
        return Err(Failure("more than one instance needs --out DIR".into()));
    }
    let mut stats = Vec::new();
    let dir = Path::new(&args.out);
    if args.out != "-" {
        std::fs::create_dir_all(dir).map_err(|e| Failure(format!("{}: {e}", dir.display())))?;
    }
    for index in 0..args.count {
        let instance = generate(&config, args.seed, index)?;
        stats.push(DependencyStats::of(&instance));
        if args.out == "-" {
            write_output("-", &instance.to_json())?;
        } else {
            write_atomic(&dir.join(format!("{}.json", instance.name())), instance.to_json())?;
        }
    }
    let n = stats.len() as f64;
    eprintln!(
        "generated {} {} {} instance(s), range {}, seed {}: {:.1} dependencies on average, {:.0}% of tasks involved, longest path {} hops{}",
        args.count,
        config.size_label(),
        config.structure,
        config.range,
        args.seed,
        stats.iter().map(|s| s.dependencies as f64).sum::<f64>() / n,
        100.0 * stats.iter().map(|s| s.involved_fraction).sum::<f64>() / n,
        stats.iter().map(|s| s.longest_path).max().unwrap_or(0),
        if args.out == "-" { String::new() } else { format!(", written to {}", dir.display()) },
    );
    Ok(())
}

fn run_presets() -> Outcome {
    println!("{:<20} {:<12} {:>6} {:>5} {:>6}", "preset", "structure", "tasks", "uavs", "range");
    for p in c2t::PRESETS {
        println!("{:<20} {:<12} {:>6} {:>5} {:>6}", p.name, p.structure, p.tasks, p.uavs, p.range);
    }
    Ok(())
}

fn run_solve(args: SolveArgs) -> Outcome {
    let instance = read_instance(&args.instance)?;
    let model = model_for(&args.solver)?;
    let solver = build_solver(&args.solver, args.solver.seed, model.as_ref())?;
    let solver_name = solver.name();
    let options = env_options(args.solver.perception_radius)?;
    if let Some(warm) = warm_start_of(&solver) {
        let report = validate(&instance, warm);
        if !report.is_valid() {
            return Err(Failure(format!(
                "--warm-start: the plan is not valid for this instance: {}",
                report.violations[0]
            )));
        }
    }
    let outcome = match solve_exact_reporting(&instance, options, &solver)? {
        Some(outcome) => outcome,
        None => solve_with_stop(&instance, options, &solver, &mut stopwatch(args.solver.time_limit, true))?,
    };
    let report = validate(&instance, &outcome.plan);
    if !report.is_valid() {
        // Never hand out a plan that breaks the rules; this would be a bug in a solver.
        return Err(Failure(format!("solver {solver_name} produced an invalid plan: {}", report.violations[0])));
    }
    let text = if args.trace { outcome.trace.to_json() } else { outcome.plan.to_json() };
    write_output(&args.out, &text)?;
    let m = &report.metrics;
    eprintln!(
        "{}: {solver_name}: ATCR {:.2}% ({} of {} tasks), {} rounds",
        args.instance, m.atcr, m.tasks_done, m.tasks, m.rounds
    );
    Ok(())
}

fn run_validate(args: ValidateArgs) -> Outcome {
    let instance = read_instance(&args.instance)?;
    let plan =
        Plan::from_plan_or_trace_json(&read_input(&args.plan)?).map_err(|e| Failure(format!("{}: {e}", args.plan)))?;
    let report = validate(&instance, &plan);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let m = &report.metrics;
        if !plan.instance.is_empty() && plan.instance != instance.name() {
            eprintln!("warning: the plan is for instance {:?}, the instance is {:?}", plan.instance, instance.name());
        }
        println!(
            "ATCR {:.2}%: {} of {} tasks, reward {}, {} rounds",
            m.atcr, m.tasks_done, m.tasks, m.reward, m.rounds
        );
        for (u, (d, r)) in m.distance.iter().zip(&m.remaining).enumerate() {
            println!("  UAV {u}: {} tasks, distance {d:.4}, remaining {r:.4}", plan.routes[u].len());
        }
    }
    if report.is_valid() {
        if !args.json {
            println!("valid");
        }
        Ok(())
    } else {
        for violation in &report.violations {
            eprintln!("violation: {violation}");
        }
        Err(Failure(format!("the plan breaks {} rule(s)", report.violations.len())))
    }
}

/// Every `*.json` file directly in `dir`, sorted by name.
fn instance_files(dir: &Path) -> Result<Vec<PathBuf>, Failure> {
    let entries = std::fs::read_dir(dir).map_err(|e| Failure(format!("{}: {e}", dir.display())))?;
    let mut files = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| Failure(format!("{}: {e}", dir.display())))?.path();
        if path.extension().is_some_and(|x| x == "json") && path.is_file() {
            files.push(path);
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(Failure(format!("{}: no *.json instance files", dir.display())));
    }
    Ok(files)
}

fn run_eval(args: EvalArgs) -> Outcome {
    let model = model_for(&args.solver)?;
    let solver_name = build_solver(&args.solver, 0, model.as_ref())?.name();
    let options = env_options(args.solver.perception_radius)?;
    let files = instance_files(&args.dir)?;
    let (mut atcr, mut seconds) = (Vec::new(), Vec::new());
    for (i, file) in files.iter().enumerate() {
        let instance = read_instance(&file.to_string_lossy())?;
        let solver = build_solver(&args.solver, derive_seed(args.solver.seed, i as u64), model.as_ref())?;
        let start = Instant::now();
        let outcome = solve_with_stop(&instance, options, &solver, &mut stopwatch(args.solver.time_limit, false))?;
        seconds.push(start.elapsed().as_secs_f64());
        let report = validate(&instance, &outcome.plan);
        if !report.is_valid() {
            return Err(Failure(format!(
                "{}: solver {solver_name} produced an invalid plan: {}",
                file.display(),
                report.violations[0]
            )));
        }
        atcr.push(report.metrics.atcr);
    }
    let atcr = Summary::of(&atcr);
    let time = Summary::of(&seconds);
    if args.json {
        let summary = serde_json::json!({
            "solver": solver_name.name(),
            "instances": files.len(),
            "dir": args.dir.display().to_string(),
            "perception_radius": args.solver.perception_radius,
            "atcr": atcr,
            "seconds_per_instance": time,
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{solver_name} on {} instances from {}: ATCR {:.3} ± {:.3} % (95% CI), {:.6} s per instance; every plan valid",
            files.len(),
            args.dir.display(),
            atcr.mean,
            atcr.ci95,
            time.mean
        );
    }
    Ok(())
}

/// The trainer's link to the terminal and the run folder.
struct RunFolder {
    dir: PathBuf,
    started: Instant,
}

impl RunFolder {
    fn write(&self, name: &str, bytes: &[u8]) -> Result<(), c2t::train::TrainError> {
        let path = self.dir.join(name);
        let temporary = self.dir.join(format!(".{name}.tmp"));
        std::fs::write(&temporary, bytes)
            .and_then(|()| std::fs::rename(&temporary, &path))
            .map_err(|e| c2t::train::TrainError::Checkpoint(format!("{}: {e}", path.display())))
    }
}

impl c2t::train::TrainObserver for RunFolder {
    fn now(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    fn batch_done(&mut self, p: c2t::train::BatchProgress) {
        let elapsed = p.seconds.max(1e-9);
        let rate = p.instances as f64 / elapsed;
        let left = elapsed / p.batch as f64 * (p.batches - p.batch) as f64;
        let what = if p.imitation { "teacher ATCR" } else { "sampled ATCR" };
        eprint!(
            "\repoch {} batch {}/{} | {:.1} instances/s | {what} {:.2}% | loss {:+.5} | epoch done in {:.0}s   ",
            p.epoch, p.batch, p.batches, rate, p.train_atcr, p.loss, left
        );
    }

    fn epoch_done(
        &mut self,
        config: &c2t::train::TrainConfig,
        state: &c2t::train::TrainState,
        record: &c2t::train::EpochRecord,
    ) -> Result<(), c2t::train::TrainError> {
        eprintln!(
            "\repoch {} ({}): validation ATCR {:.3}% (baseline {:.3}%, p = {:.4}{}), train ATCR {:.3}%, {:.0}s{}",
            record.epoch,
            record.phase,
            record.validation_atcr,
            record.baseline_validation_atcr,
            record.p_value,
            if record.baseline_updated { ", baseline updated" } else { "" },
            record.train_atcr,
            record.seconds,
            " ".repeat(20)
        );
        // The checkpoint first: everything else can be rebuilt from it.
        self.write("checkpoint.c2tckpt", &c2t::train::checkpoint_bytes(config, state)?)?;
        let metrics: String =
            state.history.iter().map(|r| serde_json::to_string(r).expect("records serialize") + "\n").collect();
        self.write("metrics.jsonl", metrics.as_bytes())?;
        let curve = |name, f: fn(&c2t::train::EpochRecord) -> f64| c2t::plot::Series {
            name,
            points: state.history.iter().map(|r| (r.epoch as f64, f(r))).collect(),
        };
        let svg = c2t::plot::line_chart(
            "Training curves",
            "epoch",
            "ATCR (%)",
            &[
                curve("validation (policy)", |r| r.validation_atcr),
                curve("validation (baseline)", |r| r.baseline_validation_atcr),
                curve("train (sampled, or the teacher's when imitating)", |r| r.train_atcr),
            ],
            false,
        );
        self.write("curves.svg", svg.as_bytes())?;
        let mut metadata = std::collections::BTreeMap::new();
        metadata.insert("variant".to_string(), config.variant.clone());
        // The model is the baseline, which is this epoch's policy only if the t-test
        // accepted it: its epoch and validation ATCR are those of the last acceptance.
        let accepted = state.history.iter().rev().find(|r| r.baseline_updated);
        metadata.insert("epochs".to_string(), accepted.map_or(0, |r| r.epoch).to_string());
        metadata.insert(
            "validation_atcr".to_string(),
            format!(
                "{:.3}",
                if record.baseline_updated { record.validation_atcr } else { record.baseline_validation_atcr }
            ),
        );
        if config.calibration_batches > 0 {
            metadata.insert("batch_norm".to_string(), c2t::train::calibration_note(config, config.calibration_batches));
        }
        let model = c2t::model::store::to_bytes(&config.policy_config()?, &state.baseline.clone(), metadata)?;
        // The baseline is the best policy the t-test has accepted, so it is the model to use.
        self.write("model.c2t", &model)
    }
}

fn run_train(args: TrainArgs) -> Outcome {
    std::fs::create_dir_all(&args.out).map_err(|e| Failure(format!("{}: {e}", args.out.display())))?;
    let device = compute_device()?;
    let checkpoint = args.out.join("checkpoint.c2tckpt");
    let (config, state) = if args.resume {
        let bytes = std::fs::read(&checkpoint).map_err(|e| Failure(format!("{}: {e}", checkpoint.display())))?;
        let (saved, state) =
            c2t::train::restore(&bytes, &device).map_err(|e| Failure(format!("{}: {e}", checkpoint.display())))?;
        if let Some(path) = &args.config {
            let given = c2t::train::TrainConfig::from_toml(&read_input(&path.to_string_lossy())?)
                .map_err(|e| Failure(format!("{}: {e}", path.display())))?;
            given.check_extends(&saved, state.epoch).map_err(|e| Failure(format!("{}: {e}", path.display())))?;
            if given != saved {
                eprintln!(
                    "extending {} to {} epochs ({} of imitation)",
                    args.out.display(),
                    given.epochs,
                    given.imitation_epochs
                );
                write_atomic(&args.out.join("config.toml"), given.to_toml())?;
            }
            eprintln!("resuming {} after epoch {}", args.out.display(), state.epoch);
            (given, state)
        } else {
            eprintln!("resuming {} after epoch {}", args.out.display(), state.epoch);
            (saved, state)
        }
    } else {
        if checkpoint.exists() {
            return Err(Failure(format!("{} already holds a run: pass --resume to continue it", args.out.display())));
        }
        let path = args.config.as_ref().expect("clap requires --config without --resume");
        let mut config = c2t::train::TrainConfig::from_toml(&read_input(&path.to_string_lossy())?)
            .map_err(|e| Failure(format!("{}: {e}", path.display())))?;
        if let Some(variant) = &args.variant {
            c2t::model::Variant::parse(variant).map_err(|e| Failure(format!("--variant: {e}")))?;
            config.variant = variant.clone();
        }
        write_atomic(&args.out.join("config.toml"), config.to_toml())?;
        let start = match &args.init {
            Some(path) => Some(std::fs::read(path).map_err(|e| Failure(format!("{}: {e}", path.display())))?),
            None => None,
        };
        let state = c2t::train::initial_state_from(&config, start.as_deref(), &device).map_err(|e| {
            Failure(match &args.init {
                Some(path) => format!("{}: {e}", path.display()),
                None => e.to_string(),
            })
        })?;
        (config, state)
    };
    let mut folder = RunFolder { dir: args.out.clone(), started: Instant::now() };
    let state = c2t::train::train(&config, state, &device, &mut folder)?;
    eprintln!("trained {} epochs; the model is {}", state.epoch, args.out.join("model.c2t").display());
    Ok(())
}

fn run_calibrate(args: CalibrateArgs) -> Outcome {
    let bytes = std::fs::read(&args.model).map_err(|e| Failure(format!("{}: {e}", args.model.display())))?;
    let config = c2t::train::TrainConfig::from_toml(&read_input(&args.config.to_string_lossy())?)
        .map_err(|e| Failure(format!("{}: {e}", args.config.display())))?;
    let calibrated = c2t::train::calibrate_model(&bytes, &config, args.batches, args.by_round, &compute_device()?)
        .map_err(|e| Failure(format!("{}: {e}", args.model.display())))?;
    write_atomic(&args.out, calibrated)?;
    eprintln!("calibrated {} on {} batches; wrote {}", args.model.display(), args.batches, args.out.display());
    Ok(())
}

/// A method of `c2t bench`, parsed from its `--solver` spec.
struct BenchMethod {
    label: String,
    solver: Solver,
    time_limit: Option<f64>,
    /// The perception radius the method plans under, if any.
    radius: Option<f64>,
    /// The search warm-started from the solver's plan, if any.
    then_search: Option<ThenSearch>,
}

/// How long the search that follows a model's plan runs.
#[derive(Clone, Copy)]
enum ThenSearch {
    /// This many seconds after the model's plan.
    For(f64),
    /// Until the whole method has taken this many seconds, the model's decoding included
    /// (no search at all when the model took them).
    Until(f64),
}

fn bench_solver(spec: &str) -> Result<BenchMethod, Failure> {
    let (label, rest) = match spec.split_once('=') {
        Some((label, rest)) if !label.contains([':', ',']) => (Some(label.to_string()), rest),
        _ => (None, spec),
    };
    let mut parts = rest.split(',');
    let kind = parts.next().unwrap_or_default();
    let mut options = InferenceOptions::default();
    let mut search = c2t::search::SearchOptions::default();
    let mut iterations = None;
    let mut time_limit = None;
    let (mut radius, mut then_search) = (None, None);
    let number = |n: &str| n.parse::<f64>().ok().filter(|x| x.is_finite() && *x > 0.0);
    for option in parts {
        match option.split_once('=') {
            Some(("radius", r)) => {
                radius = Some(
                    number(r).ok_or_else(|| Failure(format!("--solver {spec}: radius must be a positive distance")))?,
                )
            }
            Some(("then-search", t)) if kind.starts_with("model:") && then_search.is_none() => {
                then_search = Some(ThenSearch::For(
                    number(t)
                        .ok_or_else(|| Failure(format!("--solver {spec}: then-search must be positive seconds")))?,
                ))
            }
            Some(("budget", t)) if kind.starts_with("model:") && then_search.is_none() => {
                then_search = Some(ThenSearch::Until(
                    number(t).ok_or_else(|| Failure(format!("--solver {spec}: budget must be positive seconds")))?,
                ))
            }
            Some(("samples", n)) => {
                options.samples =
                    n.parse().map_err(|_| Failure(format!("--solver {spec}: samples must be a number")))?
            }
            Some(("time", t)) if kind == "search" || kind == "exact" => {
                time_limit =
                    Some(number(t).ok_or_else(|| Failure(format!("--solver {spec}: time must be positive seconds")))?)
            }
            Some(("iterations", n)) if kind == "search" => {
                iterations =
                    Some(n.parse().map_err(|_| Failure(format!("--solver {spec}: iterations must be a number")))?)
            }
            None if option == "symmetries" => options.symmetries = true,
            _ => return Err(Failure(format!("--solver {spec}: unknown option {option:?}"))),
        }
    }
    search.iterations = search_iterations(iterations, time_limit);
    let solver = match kind.split_once(':') {
        Some(("model", path)) => Solver::Model(Box::new(load_model(Path::new(path))?), options),
        _ if options != InferenceOptions::default() => {
            return Err(Failure(format!("--solver {spec}: samples and symmetries go with model:FILE")))
        }
        _ => match SolverName::parse(kind).map_err(Failure)? {
            SolverName::Greedy => Solver::Greedy,
            SolverName::Random => Solver::Random(0),
            SolverName::Model => return Err(Failure(format!("--solver {spec}: write model:FILE"))),
            SolverName::Search => Solver::Search(search, None),
            SolverName::Exact => exact_solver(time_limit, None)?,
        },
    };
    Ok(BenchMethod { label: label.unwrap_or_else(|| spec.to_string()), solver, time_limit, radius, then_search })
}

/// The models of the model index (`models/index.json`), by variant.
fn suite_models(index: &Path) -> Result<Vec<c2t::bench::SuiteModel>, Failure> {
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
    let text = std::fs::read_to_string(index).map_err(|e| Failure(format!("{}: {e}", index.display())))?;
    let parsed: Index = serde_json::from_str(&text).map_err(|e| Failure(format!("{}: {e}", index.display())))?;
    let root = index.parent().and_then(Path::parent).unwrap_or(Path::new("."));
    Ok(parsed
        .models
        .into_iter()
        .map(|m| c2t::bench::SuiteModel {
            variant: m.id,
            label: m.label,
            file: root.join(&m.file).to_string_lossy().into_owned(),
        })
        .collect())
}

/// What the run was measured on, for the tables.
fn machine() -> serde_json::Value {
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
    serde_json::json!({ "cpu": cpu, "threads": threads, "os": std::env::consts::OS, "arch": std::env::consts::ARCH, "backend": device_choice().backend() })
}

fn run_bench(args: BenchArgs) -> Outcome {
    let suite = args.suite.as_deref().map(c2t::bench::Suite::parse).transpose().map_err(Failure)?;
    let count = args.count.unwrap_or(if suite.is_some() { 10 } else { 100 });
    let mut family_names = args.families.clone();
    let mut specs = Vec::new();
    let mut missing = Vec::new();
    if let Some(suite) = suite {
        if !(args.time_limit.is_finite() && args.time_limit > 0.0) {
            return Err(Failure("--time-limit must be positive seconds".into()));
        }
        if family_names.is_empty() {
            family_names = suite.families();
        }
        for method in suite.methods(&suite_models(&args.models)?, args.time_limit) {
            match method.missing {
                None => specs.push(method.spec),
                Some(reason) => missing.push((method.spec, reason)),
            }
        }
    }
    specs.extend(args.solvers.iter().cloned());
    let families = family_names.iter().map(|f| c2t::bench::Family::parse(f)).collect::<Result<Vec<_>, _>>()?;
    let solvers = specs.iter().map(|s| bench_solver(s)).collect::<Result<Vec<_>, _>>()?;
    let mut rows = Vec::new();
    for family in &families {
        let instances = (0..count).map(|i| generate(&family.config, args.seed, i)).collect::<Result<Vec<_>, _>>()?;
        for method in &solvers {
            let label = &method.label;
            let env = env_options(method.radius)?;
            let (mut atcr, mut seconds) = (Vec::new(), Vec::new());
            let mut failed = None;
            for (i, instance) in instances.iter().enumerate() {
                let solver = match &method.solver {
                    Solver::Random(_) => Solver::Random(derive_seed(args.seed, i as u64)),
                    other => other.clone(),
                };
                let start = Instant::now();
                let solved = solve_with_stop(instance, env, &solver, &mut stopwatch(method.time_limit, false))
                    .and_then(|outcome| {
                        let seconds = match method.then_search {
                            None => return Ok(outcome),
                            Some(ThenSearch::For(seconds)) => seconds,
                            Some(ThenSearch::Until(budget)) => budget - start.elapsed().as_secs_f64(),
                        };
                        if seconds <= 0.0 {
                            return Ok(outcome);
                        }
                        // The search plans with full information, from the model's plan.
                        solve_with_stop(
                            instance,
                            EnvOptions::default(),
                            &Solver::Search(
                                c2t::search::SearchOptions { iterations: usize::MAX, ..Default::default() },
                                Some(outcome.plan),
                            ),
                            &mut stopwatch(Some(seconds), false),
                        )
                    });
                let outcome = match solved {
                    Ok(outcome) => outcome,
                    Err(e) => {
                        // A solver that refuses an instance (the exact one on large sizes) gets
                        // no results on the family, with its reason, rather than ending the run.
                        eprintln!("{}: {label}: {e}", instance.name());
                        failed = Some(e.to_string());
                        break;
                    }
                };
                seconds.push(start.elapsed().as_secs_f64());
                let report = validate(instance, &outcome.plan);
                if !report.is_valid() {
                    return Err(Failure(format!(
                        "{}: {label} produced an invalid plan: {}",
                        instance.name(),
                        report.violations[0]
                    )));
                }
                atcr.push(report.metrics.atcr);
            }
            if failed.is_none() {
                eprintln!("{}: {label}: ATCR {}", family.name, Summary::of(&atcr));
            }
            rows.push(c2t::bench::BenchRow {
                family: family.name.clone(),
                method: label.clone(),
                atcr: Summary::of(&atcr),
                seconds: Summary::of(&seconds),
                gap: 0.0,
                failed,
            });
        }
    }
    for (spec, reason) in &missing {
        for family in &families {
            rows.push(c2t::bench::BenchRow {
                family: family.name.clone(),
                method: spec.clone(),
                atcr: Summary::of(&[]),
                seconds: Summary::of(&[]),
                gap: 0.0,
                failed: Some(reason.clone()),
            });
        }
    }
    c2t::bench::fill_gaps(&mut rows);
    let machine = machine();
    if args.json {
        let out = serde_json::json!({ "suite": suite.map(|s| s.name()), "count": count, "seed": args.seed, "machine": machine, "rows": rows });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        if let Some(suite) = suite {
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
    }
    Ok(())
}

fn run_serve(args: ServeArgs) -> Outcome {
    match c2t_serve::serve(&args.root, args.port) {
        Ok(never) => match never {},
        Err(e) => Err(Failure(e.to_string())),
    }
}
