//! REINFORCE with a greedy-rollout baseline (section IV.C), with checkpoints that resume
//! exactly.
//!
//! Each batch: the policy samples an episode per instance (on an autodiff device), the
//! baseline network decodes the same instances greedily, and the loss is
//! `-mean((R - R_b) * log π(Π))` with `R` and `R_b` the episodes' completion rates (reward
//! over total reward, so that sizes mix) and the baseline detached. Adam, gradients
//! clipped by norm. After each epoch the policy is decoded greedily on a fixed validation
//! set and copied into the baseline when a one-sided paired t-test says it is better
//! (p below the configured level); the learning rate is multiplied by its decay.
//!
//! Everything random is derived from the seed, the epoch and the batch number (instances
//! from the portable generator, the sampling's Gumbel noise from the core's seeded
//! generator, per batch and worker share), so a run resumed from the checkpoint of epoch
//! `e` repeats epoch `e + 1` exactly as an uninterrupted run would. Options beyond the
//! paper (imitation of the search, the shared baseline, weight averaging, calibration,
//! data-parallel workers) are the config's; docs/TRAINING.md describes each.
//!
//! This module does the work on values; reading the config file, writing checkpoints and
//! logs, and the progress display belong to the caller, through [`TrainObserver`].
//!
//! - [`config`]: the configuration and its checks;
//! - [`data`]: the data mix and the batches drawn from it;
//! - [`labels`]: labelled sets, instances solved once by the search, for imitation;
//! - `step`: one optimizer step over data-parallel workers;
//! - [`loss`]: the REINFORCE and imitation losses;
//! - [`checkpoint`]: saving and restoring a run;
//! - [`calibrate`]: calibrating a saved model's BatchNorm statistics.

pub mod calibrate;
pub mod checkpoint;
pub mod config;
pub mod data;
pub mod labels;
pub mod loss;
mod step;

pub use calibrate::*;
pub use checkpoint::*;
pub use config::*;
pub use data::*;
pub use labels::*;
pub use loss::*;
use step::*;

use burn::module::Module;
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::instance::Instance;
use crate::model::average::move_average;
use crate::model::calibrate::calibrate_batch_norm;
use crate::model::decode::{DecodeError, Decoding};
use crate::model::store::{self, StoreError};
use crate::model::{PolicyConfig, PolicyNetwork};
use crate::rng::derive_seed;
use crate::stats::paired_t_test_greater;

/// Why training could not start or go on.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("training config: {0}")]
    Config(String),
    #[error("training config: data[{index}]: {source}")]
    Data { index: usize, source: DataError },
    #[error(transparent)]
    Decode(#[from] DecodeError),
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    #[error("training: {0}")]
    Worker(String),
}

/// Everything that changes during training; a checkpoint stores exactly this.
#[derive(Clone)]
pub struct TrainState {
    /// Epochs completed.
    pub epoch: usize,
    pub learning_rate: f64,
    pub policy: PolicyNetwork,
    pub baseline: PolicyNetwork,
    pub optimizer: ModuleOptimizer,
    /// The moving average of the policy's weights, when the config averages them
    /// (`average_decay`); without autodiff.
    pub average: Option<PolicyNetwork>,
    /// The baseline's greedy completion rate on each validation instance.
    pub baseline_validation: Vec<f64>,
    /// Every epoch's record so far.
    pub history: Vec<EpochRecord>,
}

impl TrainState {
    /// The baseline's mean greedy completion rate on the validation set, in percent: what
    /// the next epoch's policy is tested against.
    pub fn baseline_validation_atcr(&self) -> f64 {
        mean_percent(&self.baseline_validation)
    }
}

/// The mean of completion rates, in percent (0 for none).
fn mean_percent(rates: &[f64]) -> f64 {
    100.0 * rates.iter().sum::<f64>() / rates.len().max(1) as f64
}

/// What an epoch trains by.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// The paper's method. Metrics lines from before phases were recorded are these.
    #[default]
    Reinforce,
    /// Learning the search's plans.
    Imitation,
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Phase::Reinforce => "reinforce",
            Phase::Imitation => "imitation",
        })
    }
}

/// What one epoch did; a line of the metrics log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    pub epoch: usize,
    #[serde(default)]
    pub phase: Phase,
    pub learning_rate: f64,
    /// Mean completion rate of the episodes trained on, in percent: the policy's samples
    /// under REINFORCE, the teacher's plans under imitation.
    pub train_atcr: f64,
    /// Mean completion rate of what they are measured against, in percent: the greedy
    /// baseline's episodes under REINFORCE, the plans the teacher's search starts from
    /// under imitation (the greedy heuristic's, or the policy's; see `teacher_start`).
    pub baseline_train_atcr: f64,
    pub mean_loss: f64,
    /// Mean gradient L2 norm before clipping.
    pub mean_grad_norm: f64,
    /// Under `imitation_weight`, the mean imitation term of the REINFORCE epoch's batches
    /// (before the weight; `mean_loss` includes it weighted).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_imitation_loss: Option<f64>,
    /// Greedy validation ATCR of the policy and of the baseline (before any update), in percent.
    pub validation_atcr: f64,
    pub baseline_validation_atcr: f64,
    /// One-sided paired t-test p-value that the policy beats the baseline.
    pub p_value: f64,
    pub baseline_updated: bool,
    pub instances: usize,
    pub seconds: f64,
}

/// Progress of one batch, for a progress display.
#[derive(Debug, Clone, Copy)]
pub struct BatchProgress {
    pub epoch: usize,
    pub batch: usize,
    pub batches: usize,
    pub instances: usize,
    pub train_atcr: f64,
    pub loss: f64,
    /// Whether the epoch imitates the search (else it is REINFORCE).
    pub imitation: bool,
    /// Seconds since the epoch began.
    pub seconds: f64,
}

/// The caller's hooks: time, progress and where checkpoints go.
pub trait TrainObserver {
    /// Seconds since some fixed moment (the core keeps no clock).
    fn now(&self) -> f64;
    fn batch_done(&mut self, progress: BatchProgress);
    /// Called after every epoch with the new state; the caller writes the checkpoint.
    fn epoch_done(&mut self, config: &TrainConfig, state: &TrainState, record: &EpochRecord) -> Result<(), TrainError>;
}

fn completion_rates(instances: &[Instance], rewards: impl Iterator<Item = f64>) -> Vec<f64> {
    instances
        .iter()
        .zip(rewards)
        .map(|(instance, reward)| {
            let total = instance.total_reward();
            if total > 0.0 {
                reward / total
            } else {
                0.0
            }
        })
        .collect()
}

/// Greedy completion rates of a network on instances, decoded in chunks of `chunk`.
pub fn greedy_rates(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instances: &[Instance],
    chunk: usize,
    device: &Device,
) -> Result<Vec<f64>, TrainError> {
    let mut rates = Vec::with_capacity(instances.len());
    for part in instances.chunks(chunk.max(1)) {
        let refs: Vec<&Instance> = part.iter().collect();
        let decoded = Decoding::new(network, config, device).scored(false).run(&refs)?;
        rates.extend(completion_rates(part, decoded.rollouts.iter().map(|r| r.reward)));
    }
    Ok(rates)
}

/// A frozen copy of a network for greedy decoding: no autodiff, and BatchNorm running
/// statistics of its own. `clone` and `fork` would share the running statistics with the
/// original, so a baseline made that way would keep drifting with the policy; `valid`
/// first folds every pending update into them (a plain read may lag one update behind)
/// and then gives the copy its own.
pub fn frozen_copy(network: &PolicyNetwork) -> PolicyNetwork {
    network.valid()
}

fn optimizer(config: &TrainConfig) -> ModuleOptimizer {
    AdamConfig::new().with_grad_clipping(Some(GradientClippingConfig::Norm(config.grad_clip_norm as f32))).init()
}

/// The starting state: a fresh policy (seeded), the baseline a copy of it.
pub fn initial_state(config: &TrainConfig, device: &Device) -> Result<TrainState, TrainError> {
    initial_state_from(config, None, device)
}

/// The starting state of a run that begins from a trained model's weights (a model file's
/// bytes) rather than fresh ones: the policy is the model, the baseline a copy of it, and
/// the optimizer starts afresh. The model must be of the configured network.
pub fn initial_state_from(
    config: &TrainConfig,
    model: Option<&[u8]>,
    device: &Device,
) -> Result<TrainState, TrainError> {
    let policy_config = config.policy_config()?;
    device.seed(config.seed);
    let training = device.clone().autodiff();
    let policy = match model {
        None => policy_config.init(&training).map_err(|e| TrainError::Config(format!("[model]: {e}")))?,
        Some(bytes) => {
            let (mut header, mut network) = store::from_bytes(bytes, &training)?;
            // Per-round inference statistics belong to one calibration of one network:
            // training starts without them, and its own calibrations measure afresh.
            header.config.round_statistics = None;
            network.decoder.set_round_norm(None);
            // Freezing the decoder's statistics is a way of training the same network: a
            // model trained either way may start a run of the other, which then trains
            // with the model's calibrated statistics.
            header.config.frozen_decoder_statistics = policy_config.frozen_decoder_statistics;
            network.decoder.set_frozen_statistics(policy_config.frozen_decoder_statistics.unwrap_or(false));
            // So is the factor of the mixing logits: the stored logits are rescaled so that
            // the starting network computes what the model computes.
            header.config.logit_scale = policy_config.logit_scale;
            network.encoder.set_logit_scale(policy_config.logit_scale.unwrap_or(1.0));
            // The return rule is one of decoding, not of the weights.
            header.config.return_when_stuck = policy_config.return_when_stuck;
            // So is the glimpse's mask: the weights are those of the same network, which
            // then attends to fewer nodes.
            header.config.masked_glimpse = policy_config.masked_glimpse;
            // A model without the distance prior may start a run that has one: the prior
            // starts from its initial weights on top of the model's logits.
            let wants_prior = policy_config.distance_prior.unwrap_or(false);
            if wants_prior && network.decoder.distance_prior().is_none() {
                header.config.distance_prior = policy_config.distance_prior;
                network.decoder.set_distance_prior(Some(crate::model::decoder::DISTANCE_PRIOR_INITIAL), &training);
            }
            if header.config.distance_prior.unwrap_or(false) == wants_prior {
                header.config.distance_prior = policy_config.distance_prior;
            }
            // So may a model without the density prior: it starts from its initial weight.
            // The config was checked, so a run that wants it has the distance prior by now.
            let wants_density = policy_config.density_prior.unwrap_or(false);
            if wants_density && network.decoder.density_prior().is_none() {
                network.decoder.set_density_prior(Some(crate::model::decoder::DENSITY_PRIOR_INITIAL), &training);
                header.config.density_prior = policy_config.density_prior;
            }
            if header.config.density_prior.unwrap_or(false) == wants_density {
                header.config.density_prior = policy_config.density_prior;
            }
            if header.config != policy_config {
                return Err(TrainError::Config(format!(
                    "the starting model is a different network than the config's: {:?} against {:?}",
                    header.config, policy_config
                )));
            }
            network
        }
    };
    let baseline = match config.calibration_batches {
        0 => frozen_copy(&policy),
        count => calibrate_batch_norm(&policy, &policy_config, &calibration_batches(config, count)?, &training)?,
    };
    let validation = validation_set(config)?;
    let chunk = config.batch_size;
    let baseline_validation =
        greedy_rates(&baseline, &policy_config, &validation, chunk, &device.clone().without_autodiff())?;
    Ok(TrainState {
        epoch: 0,
        learning_rate: config.learning_rate,
        average: (config.average_decay > 0.0).then(|| frozen_copy(&policy)),
        policy,
        baseline,
        optimizer: optimizer(config),
        baseline_validation,
        history: Vec::new(),
    })
}

/// Each instance of a labelled batch under one of the 8 symmetries of the square, drawn
/// per instance from the batch's seed (`label_symmetries`).
fn label_views(instances: &[Instance], batch_seed: u64) -> Vec<Instance> {
    let symmetries = crate::symmetry::SYMMETRIES as u64;
    instances
        .iter()
        .enumerate()
        .map(|(i, instance)| {
            // A stream of its own: the search teacher seeds instance i with `offset + i`.
            let k = derive_seed(batch_seed, i as u64 | 1 << 40) % symmetries;
            crate::symmetry::transformed(instance, k as usize)
        })
        .collect()
}

/// Runs the epochs from `state.epoch` to `config.epochs`. `labels` is the labelled set the
/// config names (`labels`), read by the caller; none when it names none.
pub fn train(
    config: &TrainConfig,
    mut state: TrainState,
    labels: Option<&LabelSet>,
    device: &Device,
    observer: &mut dyn TrainObserver,
) -> Result<TrainState, TrainError> {
    let policy_config = config.policy_config()?;
    let labels = match (&config.labels, labels) {
        (None, _) => None,
        (Some(path), None) => return Err(TrainError::Config(format!("labels: the labelled set {path} was not given"))),
        (Some(path), Some(set)) => {
            set.header.check()?;
            if set.header.batch_size != config.batch_size {
                return Err(TrainError::Config(format!(
                    "labels: {path} was labelled in batches of {}, and batch_size is {}",
                    set.header.batch_size, config.batch_size
                )));
            }
            let count = set
                .batches_of(config.label_instances.unwrap_or(set.len()))
                .map_err(|e| TrainError::Config(format!("labels: {path}: {e}")))?;
            Some((set, count))
        }
    };
    let training = device.clone().autodiff();
    let inference = device.clone().without_autodiff();
    let validation = validation_set(config)?;
    let calibration = (config.calibration_batches > 0)
        .then(|| calibration_batches(config, config.calibration_batches))
        .transpose()?;
    let batches = config.batches_per_epoch();
    while state.epoch < config.epochs {
        let epoch = state.epoch + 1;
        let started = observer.now();
        let (mut sampled_sum, mut baseline_sum, mut loss_sum, mut norm_sum, mut count) = (0.0, 0.0, 0.0, 0.0, 0usize);
        let mut imitation_sum = 0.0;
        let imitation = epoch <= config.imitation_epochs;
        for batch in 0..batches {
            let labelled = match labels {
                Some((set, count)) if imitation => {
                    Some(&set.batches[LabelSet::batch_for(count, config.seed, batches, epoch, batch)])
                }
                _ => None,
            };
            let batch_seed = derive_seed(config.seed, (epoch as u64) << 32 | batch as u64 | 1 << 63);
            let instances = match (labels, labelled) {
                (Some((set, _)), Some(batch_labels)) => {
                    let instances = set.header.batch(batch_labels[0].batch)?;
                    if config.label_symmetries {
                        label_views(&instances, batch_seed)
                    } else {
                        instances
                    }
                }
                _ => training_batch(config, epoch, batch)?,
            };
            let step = BatchStep {
                config,
                policy_config: &policy_config,
                baseline: &state.baseline,
                imitation,
                labelled: labelled.map(|l| l.as_slice()),
                batch_seed,
                training: &training,
                inference: &inference,
            };
            let StepResult { loss: loss_value, grads, rates: r, baseline_rates: rb, imitation_loss } =
                step.run(&state.policy, &instances)?;
            let mut norm = GradNorm { grads: &grads, sum: 0.0 };
            state.policy.visit(&mut norm);
            let norm = norm.sum.sqrt();
            state.policy = state.optimizer.step(state.learning_rate, state.policy, grads);
            if let Some(average) = state.average.take() {
                state.average = Some(move_average(average, &frozen_copy(&state.policy), 1.0 - config.average_decay));
            }
            let n = instances.len();
            sampled_sum += r.iter().sum::<f64>();
            baseline_sum += rb.iter().sum::<f64>();
            loss_sum += loss_value * n as f64;
            imitation_sum += imitation_loss * n as f64;
            norm_sum += norm * n as f64;
            count += n;
            observer.batch_done(BatchProgress {
                epoch,
                batch: batch + 1,
                batches,
                instances: count,
                train_atcr: 100.0 * r.iter().sum::<f64>() / n as f64,
                loss: loss_value,
                imitation,
                seconds: observer.now() - started,
            });
        }
        // The network this epoch offers as the model: the policy, or its weight average.
        let offered = state.average.as_ref().unwrap_or(&state.policy);
        let evaluated = match &calibration {
            Some(batches) => calibrate_batch_norm(offered, &policy_config, batches, &training)?,
            None => frozen_copy(offered),
        };
        let policy_validation = greedy_rates(&evaluated, &policy_config, &validation, config.batch_size, &inference)?;
        let p_value = paired_t_test_greater(&policy_validation, &state.baseline_validation);
        let record = EpochRecord {
            epoch,
            phase: if imitation { Phase::Imitation } else { Phase::Reinforce },
            learning_rate: state.learning_rate,
            train_atcr: 100.0 * sampled_sum / count as f64,
            baseline_train_atcr: 100.0 * baseline_sum / count as f64,
            mean_loss: loss_sum / count as f64,
            mean_grad_norm: norm_sum / count as f64,
            mean_imitation_loss: (!imitation && config.imitation_weight > 0.0).then(|| imitation_sum / count as f64),
            validation_atcr: mean_percent(&policy_validation),
            baseline_validation_atcr: state.baseline_validation_atcr(),
            p_value,
            baseline_updated: p_value < config.baseline_p_value,
            instances: count,
            seconds: observer.now() - started,
        };
        if record.baseline_updated {
            state.baseline = evaluated;
            state.baseline_validation = policy_validation;
        }
        state.learning_rate *= config.learning_rate_decay;
        state.epoch = epoch;
        state.history.push(record.clone());
        observer.epoch_done(config, &state, &record)?;
    }
    Ok(state)
}

#[cfg(test)]
mod tests;
