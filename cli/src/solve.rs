//! `c2t solve`: one instance, one plan (or trace), checked before it is written.

use std::time::Instant;

use anyhow::{bail, Result};
use c2t::model::backend::DeviceChoice;
use c2t::validate;

use crate::files::{read_instance, write_output};
use crate::solver::{stopwatch, SolverArgs};

#[derive(clap::Args)]
pub struct SolveArgs {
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

pub fn run(args: SolveArgs, device: DeviceChoice) -> Result<()> {
    let instance = read_instance(&args.instance)?;
    let model = args.solver.model(device)?;
    let solver = args.solver.build(args.solver.seed, model.as_ref())?;
    let options = args.solver.env_options()?;
    if let Some(warm) = solver.warm_start() {
        let report = validate(&instance, warm);
        if !report.is_valid() {
            bail!("--warm-start: the plan is not valid for this instance: {}", report.violations[0]);
        }
    }
    let started = Instant::now();
    let solved =
        c2t::solve::solve_reporting(&instance, options, &solver, &mut stopwatch(args.solver.time_limit, true))?;
    if let Some(mip) = solved.mip {
        eprintln!("exact: {mip}, {:.2}s", started.elapsed().as_secs_f64());
    }
    let outcome = args.solver.then_search(&instance, solved.rollout)?;
    let report = validate(&instance, &outcome.plan);
    if !report.is_valid() {
        // Never hand out a plan that breaks the rules; this would be a bug in a solver.
        bail!("solver {} produced an invalid plan: {}", solver.name(), report.violations[0]);
    }
    let text = if args.trace { outcome.trace.to_json() } else { outcome.plan.to_json() };
    write_output(&args.out, &text)?;
    let m = &report.metrics;
    eprintln!(
        "{}: {}: ATCR {:.2}% ({} of {} tasks), {} rounds",
        args.instance,
        args.solver.label(solver.name()),
        m.atcr,
        m.tasks_done,
        m.tasks,
        m.rounds
    );
    Ok(())
}
