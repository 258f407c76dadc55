//! Greedy validation of a training checkpoint's policy under the three ways its
//! BatchNorm can normalize at inference: burn's running averages, plain calibration (one
//! mean over every round) and calibration by round; and, for reference, with batch
//! statistics as in training. The validation set is the run's own, decoded family by
//! family so that no batch is padded (padding would enter the batch statistics).
//!
//! ```text
//! cargo run --release --features exact --example batch_norm_modes -- RUN/checkpoint.c2tckpt [OUT.c2t] [--by-round-only]
//! ```
//!
//! With `OUT.c2t`, the policy calibrated by round is written there as a model file, for
//! `c2t bench` or the page. Calibration uses 16 batches of the run's data mix, as
//! `c2t calibrate` does by default. With `--by-round-only` the tool measures that mode
//! alone. (Before calibration and the batch-statistics mode stopped tracking gradients,
//! whose autodiff graphs burn keeps until a backward pass that never comes here, a C2T-JA
//! calibration at batch 64 and 100 tasks alone took about 13 GB, and the four modes in one
//! process more than 24 GB.)

use burn::prelude::*;
use c2t::model::store::from_bytes;
use c2t::model::PolicyNetwork;
use c2t::train::{calibrate_model, frozen_copy, greedy_rates, restore, validation_set};
use c2t::Instance;

const CALIBRATION_BATCHES: usize = 16;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let by_round_only = args.iter().any(|a| a == "--by-round-only");
    args.retain(|a| a != "--by-round-only");
    let Some(path) = args.first() else {
        return Err("usage: batch_norm_modes CHECKPOINT [OUT.c2t]".into());
    };
    let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
    let device = Device::flex();
    let autodiff = device.clone().autodiff();
    let (config, state) = restore(&bytes, &autodiff).map_err(|e| format!("{path}: {e}"))?;
    let policy_config = config.policy_config()?;
    let all = validation_set(&config)?;
    // The validation set cycles through the data mix, so every `families`-th instance is
    // of one family.
    let families = config.data.len().max(1);
    let groups: Vec<Vec<Instance>> =
        (0..families).map(|g| all.iter().skip(g).step_by(families).cloned().collect()).collect();
    let rate = |network: &PolicyNetwork, device: &Device| -> Result<f64, Box<dyn std::error::Error>> {
        let mut rates = Vec::new();
        for group in &groups {
            rates.extend(greedy_rates(network, &policy_config, group, config.batch_size, device)?);
        }
        Ok(100.0 * rates.iter().sum::<f64>() / rates.len().max(1) as f64)
    };

    let frozen = frozen_copy(&state.policy);
    let model = c2t::model::store::to_bytes(&policy_config, &frozen, Default::default())?;
    let calibrated = |by_round: bool| -> Result<(Vec<u8>, PolicyNetwork), Box<dyn std::error::Error>> {
        let bytes = calibrate_model(&model, &config, CALIBRATION_BATCHES, by_round, &device)?;
        let network = from_bytes(&bytes, &device)?.1;
        Ok((bytes, network))
    };
    let epoch = state.epoch;
    let (by_round_bytes, by_round) = calibrated(true)?;
    let by_round = rate(&by_round, &device)?;
    if by_round_only {
        println!("{path}, after epoch {epoch}: greedy validation ATCR {by_round:.2}% calibrated by round");
    } else {
        let running = rate(&frozen, &device)?;
        let plain = rate(&calibrated(false)?.1, &device)?;
        // The training path of BatchNorm (an autodiff device), tracking no gradients.
        let batch = rate(&state.policy.valid().train().no_grad(), &autodiff)?;
        println!(
            "{path}, after epoch {epoch}: greedy validation ATCR {running:.2}% with running averages, {plain:.2}% calibrated, \
             {by_round:.2}% calibrated by round, {batch:.2}% with batch statistics"
        );
    }
    if let Some(out) = args.get(1) {
        std::fs::write(out, by_round_bytes).map_err(|e| format!("{out}: {e}"))?;
        println!("wrote the policy calibrated by round to {out}");
    }
    Ok(())
}
