//! `c2t`: the command-line tool over the c2t library. It parses arguments, reads and writes
//! files, keeps time and prints; planning, training and checking happen in the library.
//! One module per subcommand, and [`files`] and [`solver`] for what several share.

mod bench;
mod calibrate;
mod eval;
mod files;
mod generate;
mod label;
mod serve;
mod solve;
mod solver;
mod train;
mod validate;

use std::process::ExitCode;

use c2t::model::backend::DeviceChoice;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "c2t", version, about = "Precedence-aware multi-UAV task allocation (C2T-JA)")]
struct Cli {
    /// Where the policy network computes: cpu (burn's flex backend) or gpu (wgpu's default
    /// adapter; needs a build with `--features wgpu`).
    #[arg(long, global = true, default_value = "cpu", value_parser = DeviceChoice::parse)]
    device: DeviceChoice,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Generate instances with the scenario generator.
    Generate(generate::GenerateArgs),
    /// List the named presets of the paper's settings.
    Presets,
    /// Solve an instance and write the plan (or the trace).
    Solve(solve::SolveArgs),
    /// Check a plan (or trace) against an instance and print its metrics.
    Validate(validate::ValidateArgs),
    /// Solve every instance in a folder and summarize the results.
    Eval(eval::EvalArgs),
    /// Train a policy network: REINFORCE with a greedy-rollout baseline (the paper's), or
    /// with a shared baseline, after imitation of the search or of a labelled set (see the
    /// config).
    Train(train::TrainArgs),
    /// Label a set of instances for imitation: each solved once by the search, the seeds and
    /// plans written as JSON lines.
    Label(label::LabelArgs),
    /// Recompute a model's BatchNorm statistics as plain means over batches drawn as in
    /// training (precise BatchNorm); the weights are kept.
    Calibrate(calibrate::CalibrateArgs),
    /// Compare solvers on generated instance families, in the paper's table layout.
    Bench(bench::BenchArgs),
    /// Serve the web pages (index.html, web/, pkg/, models/) on localhost.
    Serve(serve::ServeArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let device = cli.device;
    let result = match cli.command {
        Command::Generate(args) => generate::run(args),
        Command::Presets => generate::presets(),
        Command::Solve(args) => solve::run(args, device),
        Command::Validate(args) => validate::run(args),
        Command::Eval(args) => eval::run(args, device),
        Command::Train(args) => train::run(args, device),
        Command::Label(args) => label::run(args),
        Command::Calibrate(args) => calibrate::run(args, device),
        Command::Bench(args) => bench::run(args, device),
        Command::Serve(args) => serve::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
