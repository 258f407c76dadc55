//! `c2t eval`: every instance of a folder solved, checked and summarized.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Result};
use c2t::model::backend::DeviceChoice;
use c2t::rng::derive_seed;
use c2t::{solve_with_stop, validate, Summary};

use crate::files::{instance_files, read_instance};
use crate::solver::{stopwatch, SolverArgs};

#[derive(clap::Args)]
pub struct EvalArgs {
    /// A folder of instance files (every `*.json` in it).
    dir: PathBuf,
    #[command(flatten)]
    solver: SolverArgs,
    /// Solve this many instances at a time, each on a thread of its own (see `c2t bench
    /// --jobs`): the plans of one job, each instance's time its own.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=256))]
    jobs: u32,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: EvalArgs, device: DeviceChoice) -> Result<()> {
    let model = args.solver.model(device)?;
    let solver = args.solver.build(0, model.as_ref())?;
    let options = args.solver.env_options()?;
    let files = instance_files(&args.dir)?;
    let instances = files.iter().map(|file| read_instance(&file.to_string_lossy())).collect::<Result<Vec<_>>>()?;
    let solve_one = |i: usize| -> Result<(f64, f64)> {
        let (file, instance) = (&files[i], &instances[i]);
        let solver = solver.reseeded(derive_seed(args.solver.seed, i as u64));
        let start = Instant::now();
        let outcome = solve_with_stop(instance, options, &solver, &mut stopwatch(args.solver.time_limit, false))?;
        let outcome = args.solver.then_search(instance, outcome)?;
        let seconds = start.elapsed().as_secs_f64();
        let report = validate(instance, &outcome.plan);
        if !report.is_valid() {
            bail!("{}: solver {} produced an invalid plan: {}", file.display(), solver.name(), report.violations[0]);
        }
        Ok((report.metrics.atcr, seconds))
    };
    let (mut atcr, mut seconds) = (Vec::new(), Vec::new());
    for solved in crate::solver::in_order(files.len(), args.jobs as usize, solve_one) {
        let (a, s) = solved?;
        atcr.push(a);
        seconds.push(s);
    }
    let name = args.solver.label(solver.name());
    let atcr = Summary::of(&atcr);
    let time = Summary::of(&seconds);
    if args.json {
        let summary = serde_json::json!({
            "solver": solver.name().name(),
            "then_search_seconds": args.solver.then_search,
            "instances": files.len(),
            "dir": args.dir.display().to_string(),
            "perception_radius": args.solver.perception_radius,
            "atcr": atcr,
            "seconds_per_instance": time,
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{name} on {} instances from {}: ATCR {:.3} ± {:.3} % (95% CI), {:.6} s per instance; every plan valid",
            files.len(),
            args.dir.display(),
            atcr.mean,
            atcr.ci95,
            time.mean
        );
    }
    Ok(())
}
