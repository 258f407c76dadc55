//! `c2t validate`: a plan or trace checked against its instance.

use anyhow::{bail, Context, Result};
use c2t::{validate, Plan};

use crate::files::{read_input, read_instance};

#[derive(clap::Args)]
pub struct ValidateArgs {
    /// The instance file.
    instance: String,
    /// The plan file, or a trace file (`-` for standard input).
    plan: String,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: ValidateArgs) -> Result<()> {
    let instance = read_instance(&args.instance)?;
    let plan = Plan::from_plan_or_trace_json(&read_input(&args.plan)?).with_context(|| args.plan.clone())?;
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
    if !report.is_valid() {
        for violation in &report.violations {
            eprintln!("violation: {violation}");
        }
        bail!("the plan breaks {} rule(s)", report.violations.len());
    }
    if !args.json {
        println!("valid");
    }
    Ok(())
}
