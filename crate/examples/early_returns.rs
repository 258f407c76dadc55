//! How often a plan sends a UAV home while it could still reach a task: in a labelled set's
//! teacher plans, and in the greedy plans of models or of training checkpoints on the same
//! instances. A UAV that returns early completes nothing more, so a student that learns the
//! teacher's early returns as choices loses the tasks it would have done.
//!
//! ```text
//! cargo run --release --example early_returns -- [--return-when-stuck] LABELS BATCHES [MODEL.c2t | CHECKPOINT.c2tckpt]...
//! ```
//!
//! With `--return-when-stuck`, every network decodes under that rule
//! (`PolicyConfig::return_when_stuck`) whatever its file says.
//!
//! For each plan source it prints the mean completion rate, the returns per instance, the
//! share of them made while some task was feasible for that UAV at the round's start (a
//! teammate's earlier pick in the same round may have taken it: a teacher's round lists its
//! pairs in UAV order, not in an order of picks), and the mean count of such tasks at those
//! returns. Checkpoints are calibrated on the same instances first.

use burn::prelude::*;
use c2t::model::calibrate::calibrate_batch_norm;
use c2t::model::decode::{Decoding, Selection};
use c2t::model::store::from_bytes;
use c2t::train::labels::LabelSet;
use c2t::train::restore;
use c2t::{Env, EnvOptions, Instance, Trace, BASE};

/// Returns, returns with a feasible task, and the feasible tasks at those returns.
fn early_returns(instance: &Instance, trace: &Trace) -> (usize, usize, usize) {
    let mut env = Env::new(instance, EnvOptions::default());
    let (mut returns, mut early, mut left) = (0, 0, 0);
    for round in &trace.rounds {
        let mask = env.mask();
        for &(u, j) in &round.assignments {
            if j == BASE {
                returns += 1;
                let open = mask.row(u).iter().skip(1).filter(|&&f| f).count();
                if open > 0 {
                    early += 1;
                    left += open;
                }
            }
        }
        env.step_pairs(&round.assignments).expect("a plan's rounds are feasible");
    }
    (returns, early, left)
}

fn report(name: &str, instances: &[Instance], traces: &[Trace]) {
    let (mut returns, mut early, mut left, mut rate) = (0, 0, 0, 0.0);
    for (instance, trace) in instances.iter().zip(traces) {
        let (r, e, l) = early_returns(instance, trace);
        returns += r;
        early += e;
        left += l;
        rate += trace.reward / instance.num_tasks() as f64;
    }
    let n = instances.len() as f64;
    println!(
        "{name}: {:.2}% done, {:.2} returns per instance, {:.1}% early, {:.1} tasks open at an early return",
        100.0 * rate / n,
        returns as f64 / n,
        100.0 * early as f64 / returns.max(1) as f64,
        left as f64 / early.max(1) as f64
    );
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let rule = args.first().is_some_and(|a| a == "--return-when-stuck");
    if rule {
        args.remove(0);
    }
    let [labels, batches, sources @ ..] = args.as_slice() else {
        eprintln!("usage: early_returns [--return-when-stuck] LABELS BATCHES [MODEL.c2t | CHECKPOINT.c2tckpt]...");
        std::process::exit(2);
    };
    let text = std::fs::read_to_string(labels).expect("the labelled set");
    let set = LabelSet::read(&text).expect("a labelled set").set;
    let count: usize = batches.parse().expect("a batch count");
    let mut instance_batches = Vec::new();
    let (mut instances, mut teachers) = (Vec::new(), Vec::new());
    for b in 0..count {
        let batch = set.header.batch(b).expect("the batch's instances");
        for (instance, label) in batch.iter().zip(&set.batches[b]) {
            let plan = label.plan(instance);
            teachers.push(c2t::replay(instance, &plan, EnvOptions::default()).expect("a feasible plan").trace());
            instances.push(instance.clone());
        }
        instance_batches.push(batch);
    }
    report("teacher", &instances, &teachers);
    let device = Device::flex();
    for source in sources {
        let bytes = std::fs::read(source).expect("the model or checkpoint");
        let (mut config, network) = if source.ends_with(".c2tckpt") {
            let training = device.clone().autodiff();
            let (train, state) = restore(&bytes, &training).expect("a checkpoint");
            let config = train.policy_config().expect("the model config");
            let calibrated =
                calibrate_batch_norm(&state.policy, &config, &instance_batches, &training).expect("calibrated");
            (config, calibrated)
        } else {
            let (header, network) = from_bytes(&bytes, &device).expect("a model");
            (header.config, network)
        };
        if rule {
            config.return_when_stuck = Some(true);
        }
        let mut traces = Vec::new();
        for batch in &instance_batches {
            let refs: Vec<&Instance> = batch.iter().collect();
            let decoded = Decoding::new(&network, &config, &device)
                .selection(Selection::Greedy)
                .scored(false)
                .run(&refs)
                .unwrap();
            traces.extend(decoded.rollouts.into_iter().map(|r| r.trace));
        }
        report(source, &instances, &traces);
    }
}
