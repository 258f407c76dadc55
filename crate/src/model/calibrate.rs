//! Precise BatchNorm statistics for inference.
//!
//! BatchNorm normalizes with each batch's own statistics in training and with running
//! averages at inference. burn keeps those as an exponential moving average (momentum
//! 0.1), which weights the last few updates most. For the encoder that is the last few
//! training batches, each drawn from one family of the data mix. For the decoder it is
//! worse: its norm is updated once per round, so the average is dominated by the final
//! rounds of the last batch decoded, where most episodes are over and their UAVs wait at
//! the base. Greedy decoding then normalizes every round's UAV embeddings with the
//! statistics of finished episodes.
//!
//! Calibration replaces the running averages with plain means of the batch statistics
//! that training would compute, over batches drawn as in training: for each encoder norm
//! the mean over the batches, for the decoder's norm the mean over every round of every
//! batch ("precise BatchNorm", Wu and Johnson, *Rethinking "Batch" in BatchNorm*, 2021).
//! The weights are untouched, so a calibrated model is the same network with better
//! inference statistics.
//!
//! Calibration by round ([`calibrate_batch_norm_by_round`]) goes one step further for the
//! decoder: it keeps the mean batch statistics of each round apart
//! ([`RoundNorm`](super::decoder::RoundNorm)), because in training each round is normalized
//! with its own batch's statistics, and those move with the round.

use burn::nn::BatchNorm;
use burn::prelude::*;

use super::decode::{batch_shape, decode_observed, DecodeError, Selection};
use super::decoder::RoundNorm;
use super::features::node_inputs;
use super::{PolicyConfig, PolicyNetwork};
use crate::instance::Instance;

/// A copy of `network` whose BatchNorm running statistics are the mean batch statistics of
/// `batches`, decoded greedily with batch statistics as in training. The copy is frozen
/// for inference (as [`Module::valid`] makes it); `network` itself is left as it was.
///
/// `device` must be an autodiff device and `network` must live on it: only there does
/// BatchNorm take its training path (batch statistics, and updates of the running ones).
pub fn calibrate_batch_norm(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    batches: &[Vec<Instance>],
    device: &Device,
) -> Result<PolicyNetwork, DecodeError> {
    Ok(calibrate(network, config, batches, device)?.0)
}

/// As [`calibrate_batch_norm`], and the decoder also keeps each round's mean batch
/// statistics for inference (a [`RoundNorm`] of as many rounds as the longest calibration
/// episode). Returns the network's configuration with `round_statistics` set to that
/// count, which is what builds the network again from a model file.
pub fn calibrate_batch_norm_by_round(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    batches: &[Vec<Instance>],
    device: &Device,
) -> Result<(PolicyConfig, PolicyNetwork), DecodeError> {
    let (mut calibrated, per_round) = calibrate(network, config, batches, device)?;
    let rounds = per_round.len();
    let (means, vars): (Vec<Tensor<2>>, Vec<Tensor<2>>) = per_round
        .into_iter()
        .map(|(mean, var, count)| {
            let d = mean.dims()[0];
            (mean.div_scalar(count as f64).reshape([1, d]), var.div_scalar(count as f64).reshape([1, d]))
        })
        .unzip();
    let device = device.clone().without_autodiff();
    let round_norm =
        RoundNorm::from_statistics(Tensor::cat(means, 0).to_device(&device), Tensor::cat(vars, 0).to_device(&device));
    calibrated.decoder.set_round_norm(Some(round_norm));
    Ok((config.clone().with_round_statistics(Some(rounds)), calibrated))
}

/// The calibrated copy, and the decoder norm's batch statistics summed per round (mean,
/// variance, and how many batches reached the round).
#[allow(clippy::type_complexity)]
fn calibrate(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    batches: &[Vec<Instance>],
    device: &Device,
) -> Result<(PolicyNetwork, Vec<(Tensor<1>, Tensor<1>, usize)>), DecodeError> {
    if batches.is_empty() || batches.iter().any(Vec::is_empty) {
        return Err(DecodeError::EmptyBatch);
    }
    // The copy takes BatchNorm's training path (an autodiff device, training flags on) but
    // tracks no gradients: nothing is differentiated here, and burn 0.22 keeps the graph of
    // a tracked forward until the next backward pass: a calibration at batch 64 took the
    // training process to 14.7 GB that way.
    let mut net = network.valid().train().no_grad();
    let encoder_momenta: Vec<f64> = net.encoder.batch_norms_mut().map(|norm| norm.momentum).collect();
    let decoder_momentum = net.decoder.batch_norm_mut().momentum;

    // The encoder: with momentum 1/k at batch k a running average is the plain mean of
    // the k batch statistics so far. Each layer sees the batch-normalized output of the
    // one before, as in training.
    for (k, batch) in batches.iter().enumerate() {
        let momentum = 1.0 / (k + 1) as f64;
        net.encoder.batch_norms_mut().for_each(|norm| norm.momentum = momentum);
        let refs: Vec<&Instance> = batch.iter().collect();
        let (_, nodes, _) = batch_shape(&refs)?;
        let _ = net.encode(&node_inputs(&refs, None, config.channel_hops(), nodes, device));
    }

    // The decoder: momentum 0 freezes the encoder's averages while the batches are decoded
    // again, and momentum 1 leaves the decoder's norm holding the batch statistics of the
    // round just run, which a clone (sharing the running state) adds up after each round.
    net.encoder.batch_norms_mut().for_each(|norm| norm.momentum = 0.0);
    net.decoder.batch_norm_mut().momentum = 1.0;
    let observed: BatchNorm = net.decoder.batch_norm_mut().clone();
    let mut sums: Option<(Tensor<1>, Tensor<1>)> = None;
    let mut rounds = 0usize;
    // The per-round sums hold the same statistics grouped by round; the plain mean keeps
    // its own running sum, in the order the rounds ran, so that plain calibration does not
    // depend on how the rounds are grouped.
    let mut per_round: Vec<(Tensor<1>, Tensor<1>, usize)> = Vec::new();
    for batch in batches {
        let refs: Vec<&Instance> = batch.iter().collect();
        let mut round = 0;
        decode_observed(&net, config, &refs, Selection::Greedy, device, &mut || {
            let (mean, var) = (observed.running_mean.value_sync(), observed.running_var.value_sync());
            match per_round.get_mut(round) {
                Some((sum_mean, sum_var, count)) => {
                    *sum_mean = sum_mean.clone().add(mean.clone());
                    *sum_var = sum_var.clone().add(var.clone());
                    *count += 1;
                }
                None => per_round.push((mean.clone(), var.clone(), 1)),
            }
            round += 1;
            sums = Some(match sums.take() {
                None => (mean, var),
                Some((sum_mean, sum_var)) => (sum_mean.add(mean), sum_var.add(var)),
            });
            rounds += 1;
        })?;
    }
    let (sum_mean, sum_var) = sums.ok_or(DecodeError::EmptyBatch)?;
    let norm = net.decoder.batch_norm_mut();
    norm.running_mean.update(sum_mean.div_scalar(rounds as f64));
    norm.running_var.update(sum_var.div_scalar(rounds as f64));

    // The momenta are the model's own again, should the copy be trained further.
    for (norm, momentum) in net.encoder.batch_norms_mut().zip(encoder_momenta) {
        norm.momentum = momentum;
    }
    net.decoder.batch_norm_mut().momentum = decoder_momentum;
    // The copy measures with batch statistics; any per-round statistics it came with are
    // the old network's and are dropped.
    net.decoder.set_round_norm(None);
    // `valid` folds the pending updates into the running statistics.
    let per_round = per_round.into_iter().map(|(mean, var, count)| (mean.detach(), var.detach(), count)).collect();
    Ok((net.valid(), per_round))
}
