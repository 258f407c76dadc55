//! The training configuration, read from TOML: every field with its default (the paper's
//! budget), the checks, and what a resumed run may change.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::beam::Beam;
use crate::model::decode::{TeacherOrder, TeacherScoring};
use crate::model::{PolicyConfig, Variant};

#[cfg(doc)]
use super::LabelSet;
use super::{DataSampler, DataSpec, OneOf, Span, TrainError};

/// A training configuration, read from TOML. Every field has a default
/// ([`TrainConfig::default`], the paper's budget), so a config names only what differs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// The network variant (c2t-ja, am-joint, no-cga, no-pha, no-ce).
    pub variant: Variant,
    /// Overrides of the variant's network configuration (d_model, n_heads, ...).
    pub model: BTreeMap<String, toml::Value>,
    pub seed: u64,
    pub epochs: usize,
    pub instances_per_epoch: usize,
    pub batch_size: usize,
    pub validation_instances: usize,
    pub learning_rate: f64,
    pub learning_rate_decay: f64,
    pub grad_clip_norm: f64,
    /// The one-sided paired t-test level for baseline updates.
    pub baseline_p_value: f64,
    /// The data mix; each batch draws one spec by weight.
    pub data: Vec<DataSpec>,
    /// Epochs of imitation before REINFORCE, counted in `epochs`: a warm start beyond the
    /// paper, in which the policy learns to pick the search solver's plans (maximizing
    /// their log-probability). Default 0: the paper's method from the first epoch.
    pub imitation_epochs: usize,
    /// Search iterations per teacher plan in the imitation epochs. Default 200.
    pub teacher_iterations: usize,
    /// Beyond the paper: search teacher plans per instance, each its own search (its own
    /// seed) from the same start and, under `policy-prefix`, after the same kept rounds.
    /// With more than one, an instance's imitation loss is minus the log of the summed
    /// probabilities of its best plans (those that complete the most tasks, or at most
    /// `teacher_plan_slack` fewer), so that the network learns to pick any of several
    /// equally good plans instead of one of them, and most of the gradient goes to the
    /// plan it already finds likeliest. Only with the search as the teacher (not with
    /// labels or `teacher_beam`). Default 1: one plan, and the loss is its negative
    /// log-probability.
    pub teacher_plans: usize,
    /// With `teacher_plans` above 1: how many tasks fewer than its instance's best plan a
    /// plan may complete and still count among the best in the loss. Default 0: only the
    /// plans that tie the best.
    pub teacher_plan_slack: f64,
    /// Where the teacher's search starts in the imitation epochs: `greedy`, the greedy
    /// heuristic's plan (the default), or `policy`, the policy's own greedy plan, so that
    /// the teacher corrects the policy's plans rather than showing it someone else's (an
    /// expert-iteration step: the teacher is never worse than the policy's own plan, and
    /// its trajectories stay near the states the policy visits), or `policy-prefix`, the
    /// teacher takes over the policy's greedy episode after a random number of its rounds
    /// (uniform from none to all but the last) and only the teacher's rounds are scored, so
    /// that the network learns the teacher's moves in states its own moves lead to, with its
    /// own moves as the history the decoder attends over (a DAgger-style relabelling).
    pub teacher_start: TeacherStart,
    /// Beyond the paper: in the REINFORCE epochs, the imitation loss of each batch's
    /// instances (as the imitation epochs compute it, with their teacher settings:
    /// `teacher_start`, `teacher_iterations`, `teacher_order`, `teacher_scoring` or
    /// `teacher_beam`) times this weight is added to REINFORCE's loss, so that one step
    /// follows both gradients.
    /// The imitation loss is a sum of log-probabilities over an episode's rounds and its
    /// gradient is tens of times REINFORCE's, so useful weights are small (at 0.02 the
    /// term's gradient is about twice REINFORCE's on the index's C2T-JA, docs/TRAINING.md).
    /// Default 0: REINFORCE alone.
    pub imitation_weight: f64,
    /// A beam (`"2x2"`, say) makes the imitation teacher the baseline network's own beam
    /// search with greedy rollouts ([`crate::model::decode::beam_search`]) instead of the
    /// search solver: the policy learns to pick in one greedy pass what its last accepted
    /// version finds by searching (expert iteration with the policy's own search), and the
    /// teacher improves whenever the t-test accepts the policy. The teacher's rounds are
    /// its own picks in its own order. Default: none, the search solver teaches.
    pub teacher_beam: Option<Beam>,
    /// Beyond the paper: the imitation teacher is the best of the baseline network's greedy
    /// plans on the 8 symmetries of each instance ([`crate::symmetry`]; a symmetry keeps
    /// every distance and every node's number, so each view's plan is a plan for the
    /// instance), scored on the instance as it is, as `teacher_beam`'s plans are: only where
    /// it completes more than the greedy plan on the instance itself, from the first round
    /// where the two part. The network learns to make on every view the choices it makes on
    /// its best one. Not with `teacher_beam`, `teacher_start` or `labels`. Default: false.
    pub teacher_views: bool,
    /// A labelled set ([`LabelSet`], made by `c2t label`) as the imitation teacher: the
    /// imitation epochs' batches are the set's instances with their stored plans, walked
    /// pass after pass in a shuffled order, instead of instances drawn from `data` and
    /// searched anew. The set's batch size must be `batch_size`. A path (`c2t train` reads
    /// it relative to the config file's folder, or to the home folder after `~/`); the
    /// caller reads the file. Default: none.
    pub labels: Option<String>,
    /// How many of the labelled set's instances the run imitates: its first ones, in whole
    /// batches. `c2t train` records what the set holds when a run starts, so that a run
    /// resumed after the set has grown walks the same set. Default: all of them.
    pub label_instances: Option<usize>,
    /// Whether each labelled instance is imitated under one of the 8 symmetries of the
    /// square (`crate::symmetry`), drawn afresh per instance and batch, instead of as it
    /// was labelled. The symmetries keep every distance, so the stored plan stays the
    /// teacher's plan, and a set walked many times is seen in up to 8 forms of each
    /// instance. Default: false.
    pub label_symmetries: bool,
    /// How a teacher's round is scored in the imitation epochs: `trace`, its pairs in UAV
    /// order (the default, and what the shipped imitation models were trained with), or
    /// `policy`, in the order the network prefers, so that the loss is the probability of
    /// the teacher's joint action as a set rather than also of an order of the UAVs the
    /// network cannot see (see [`TeacherOrder`]).
    pub teacher_order: TeacherOrder,
    /// How imitation scores a teacher's rounds: `rounds`, one after the other as decoding
    /// runs (the default), or `side-by-side`, chunks of rounds in one pass of the decoder
    /// (see [`TeacherScoring`]; needs `[model] frozen_decoder_statistics = true`).
    pub teacher_scoring: TeacherScoring,
    /// The REINFORCE baseline: `greedy-rollout`, the paper's (a copy of the policy decodes
    /// greedily), or `shared`, a POMO-style shared baseline: every instance is sampled once
    /// on each of its first `shared_views` symmetries of the square, and each episode's
    /// advantage is its reward minus the mean of its instance's episodes. The t-test still
    /// decides, on the validation set, which policy is kept as the model.
    pub baseline: BaselineKind,
    /// Episodes per instance under the shared baseline, one per symmetry (2 to 8). Default 8.
    pub shared_views: usize,
    /// Under the shared baseline, the factor on the advantage of each instance's best
    /// episodes (beyond the paper: the leader reward of POMO-based training, which trains
    /// for the best of the episodes rather than their mean; see
    /// [`super::loss::shared_advantages`]). At least 1. Default 1: the plain shared baseline.
    pub leader_reward: f64,
    /// The temperature REINFORCE samples its episodes at (beyond the paper): pairs drawn
    /// from the softmax of the logits over it, and scored with that distribution's
    /// log-probabilities, so the step follows the gradient of the expected completion of
    /// the tempered policy. Greedy decoding is the same at every temperature; below 1 the
    /// episodes keep closer to the greedy plan. Default 1, the paper's.
    pub sampling_temperature: f64,
    /// Data-parallel workers. Each takes an equal share of every batch on a thread of its
    /// own, with its own copy of the policy; their gradients are summed in worker order
    /// (the all-reduce of distributed data-parallel training) before one optimizer step.
    /// As in DDP without synchronized BatchNorm, each worker normalizes with its own
    /// share's statistics and the running statistics kept are the first worker's. The
    /// results depend on the number of workers, so it is part of the config. Default 1:
    /// the paper's single-device step.
    pub workers: usize,
    /// Instances a worker decodes and back-propagates at once. A worker's share of a batch
    /// larger than this is taken in consecutive chunks of at most `micro_batch` instances,
    /// each back-propagated before the next and their gradients summed before the one
    /// optimizer step (gradient accumulation), so a large batch needs the memory of a small
    /// one. Each chunk is computed as a worker's share at its
    /// offset would be (its own BatchNorm statistics, its own sampling seed), so one worker
    /// with `micro_batch = m` gives the gradients of `batch_size / m` workers. Default 0:
    /// each share at once.
    pub micro_batch: usize,
    /// Batches of the data mix on which each epoch's policy has its BatchNorm statistics
    /// recomputed as plain means before it is validated, and so before it may become the
    /// baseline and the model (see [`crate::model::calibrate`]). Default 0: burn's running
    /// averages, as the paper's training leaves them.
    pub calibration_batches: usize,
    /// Weight averaging beyond the paper: after every optimizer step a moving average of
    /// the policy's weights moves `1 - average_decay` of the way towards them (see
    /// [`crate::model::average`]), and at the end of each epoch the average, not the policy
    /// itself, is calibrated, validated and may become the baseline and the model. Training
    /// goes on from the policy. Between 0 and 1; default 0: no averaging, the paper's way.
    pub average_decay: f64,
    /// Where REINFORCE's episodes are decoded: `core`, the core's f64 MDP with one read of
    /// the picks per round, or `device`, the MDP on the device's tensors with one read of
    /// the done flags per round and the picks replayed through the core at the end (see
    /// [`crate::model::tensor_env`]). Imitation always scores the teacher's picks in the
    /// core's MDP. Default `core`.
    pub environment: EnvironmentKind,
}

/// Where episodes are decoded in training; see [`TrainConfig::environment`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EnvironmentKind {
    #[default]
    Core,
    Device,
}

/// Where the imitation teacher's search starts; see [`TrainConfig::teacher_start`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TeacherStart {
    #[default]
    Greedy,
    Policy,
    #[serde(rename = "policy-prefix")]
    PolicyPrefix,
}

/// The REINFORCE baseline; see [`TrainConfig::baseline`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BaselineKind {
    #[default]
    GreedyRollout,
    Shared,
}

impl Default for TrainConfig {
    /// The paper's method and budget: 150 epochs of 128,000 instances in batches of 512,
    /// Adam at 1e-4 decayed by 0.995 per epoch, gradients clipped to norm 3, the t-test at
    /// 0.05 on 2,048 validation instances of Mixed T100U4 at range 1.8, seed 126; nothing
    /// beyond the paper.
    fn default() -> Self {
        TrainConfig {
            variant: Variant::C2tJa,
            model: BTreeMap::new(),
            seed: 126,
            epochs: 150,
            instances_per_epoch: 128_000,
            batch_size: 512,
            validation_instances: 2048,
            learning_rate: 1e-4,
            learning_rate_decay: 0.995,
            grad_clip_norm: 3.0,
            baseline_p_value: 0.05,
            data: vec![DataSpec {
                structure: OneOf::One("mixed".into()),
                tasks: Span::One(100),
                uavs: Span::One(4),
                range: Span::One(1.8),
                layout: None,
                base: None,
                deps: None,
                depth: None,
                weight: 1.0,
            }],
            imitation_epochs: 0,
            teacher_iterations: 200,
            teacher_plans: 1,
            teacher_plan_slack: 0.0,
            teacher_start: TeacherStart::default(),
            imitation_weight: 0.0,
            teacher_beam: None,
            teacher_views: false,
            labels: None,
            label_instances: None,
            label_symmetries: false,
            teacher_order: TeacherOrder::default(),
            teacher_scoring: TeacherScoring::default(),
            baseline: BaselineKind::default(),
            shared_views: 8,
            leader_reward: 1.0,
            sampling_temperature: 1.0,
            workers: 1,
            micro_batch: 0,
            calibration_batches: 0,
            average_decay: 0.0,
            environment: EnvironmentKind::default(),
        }
    }
}

impl TrainConfig {
    /// Parses a TOML training configuration and checks it.
    pub fn from_toml(text: &str) -> Result<Self, TrainError> {
        let config: TrainConfig = toml::from_str(text).map_err(|e| TrainError::Config(e.to_string()))?;
        let policy_config = config.policy_config()?;
        // Each data spec must be something the generator accepts; checked once here rather
        // than on every batch.
        for (i, sampler) in config.generators()?.iter().enumerate() {
            for end in sampler.ends() {
                end.check().map_err(|e| TrainError::Config(format!("data[{i}]: {e}")))?;
            }
        }
        let positive = [
            ("epochs", config.epochs),
            ("instances_per_epoch", config.instances_per_epoch),
            ("batch_size", config.batch_size),
            ("validation_instances", config.validation_instances),
            ("workers", config.workers),
        ];
        for (name, value) in positive {
            if value == 0 {
                return Err(TrainError::Config(format!("{name} must be at least 1")));
            }
        }
        if config.imitation_epochs > config.epochs {
            return Err(TrainError::Config(format!(
                "imitation_epochs ({}) counts within epochs ({})",
                config.imitation_epochs, config.epochs
            )));
        }
        if !(2..=8).contains(&config.shared_views) {
            return Err(TrainError::Config(format!(
                "shared_views ({}) must be between 2 and 8, the symmetries of the square",
                config.shared_views
            )));
        }
        if !(config.leader_reward.is_finite() && config.leader_reward >= 1.0) {
            return Err(TrainError::Config(format!(
                "leader_reward ({}) must be a finite number of at least 1",
                config.leader_reward
            )));
        }
        if config.leader_reward != 1.0 && config.baseline != BaselineKind::Shared {
            return Err(TrainError::Config(
                "leader_reward goes with baseline = \"shared\": it weighs the best of an instance's episodes".into(),
            ));
        }
        config.checked_sampling_temperature()?;
        if config.workers > config.batch_size {
            return Err(TrainError::Config(format!(
                "workers ({}) must not exceed batch_size ({})",
                config.workers, config.batch_size
            )));
        }
        if config.teacher_scoring == TeacherScoring::SideBySide && policy_config.frozen_decoder_statistics != Some(true)
        {
            return Err(TrainError::Config(
                "teacher_scoring = \"side-by-side\" needs [model] frozen_decoder_statistics = true: with batch \
                 statistics each round is normalized by its own batch"
                    .into(),
            ));
        }
        if config.teacher_beam.is_some() && config.teacher_start != TeacherStart::Greedy {
            return Err(TrainError::Config(
                "teacher_start goes with the search teacher, not with teacher_beam (the beam search starts from \
                 nothing)"
                    .into(),
            ));
        }
        if config.teacher_views && (config.teacher_beam.is_some() || config.teacher_start != TeacherStart::Greedy) {
            return Err(TrainError::Config(
                "teacher_views names the teacher (the baseline's best view); teacher_beam and teacher_start name \
                 other teachers"
                    .into(),
            ));
        }
        let searching_teacher = config.teacher_beam.is_none() && !config.teacher_views && config.labels.is_none();
        if !(config.imitation_weight.is_finite() && config.imitation_weight >= 0.0) {
            return Err(TrainError::Config(format!(
                "imitation_weight ({}) must be a number of at least 0",
                config.imitation_weight
            )));
        }
        let imitating = config.imitation_epochs > 0 || config.imitation_weight > 0.0;
        if config.imitation_weight > 0.0 && config.labels.is_some() {
            return Err(TrainError::Config(
                "imitation_weight: the labelled set teaches only the imitation epochs; the REINFORCE epochs' \
                 imitation term needs the search or the beam as its teacher (remove labels)"
                    .into(),
            ));
        }
        if config.teacher_plans == 0 {
            return Err(TrainError::Config("teacher_plans must be at least 1".into()));
        }
        if config.teacher_plans > 1 && !searching_teacher {
            return Err(TrainError::Config(format!(
                "teacher_plans ({}) is for the search teacher; the labelled set, teacher_beam and teacher_views give \
                 one plan per instance (set teacher_plans = 1 or remove labels, teacher_beam and teacher_views)",
                config.teacher_plans
            )));
        }
        if !(config.teacher_plan_slack.is_finite() && config.teacher_plan_slack >= 0.0) {
            return Err(TrainError::Config(format!(
                "teacher_plan_slack ({}) must be a number of tasks of at least 0",
                config.teacher_plan_slack
            )));
        }
        if imitating && searching_teacher && config.teacher_iterations == 0 {
            return Err(TrainError::Config("teacher_iterations must be at least 1 for imitation".into()));
        }
        if config.labels.is_some() {
            if config.imitation_epochs == 0 {
                return Err(TrainError::Config(
                    "labels: the labelled set teaches the imitation epochs, and imitation_epochs is 0".into(),
                ));
            }
            if config.teacher_beam.is_some() || config.teacher_views || config.teacher_start != TeacherStart::Greedy {
                return Err(TrainError::Config(
                    "labels: the labelled set is the teacher; teacher_beam, teacher_views and teacher_start name \
                     other teachers"
                        .into(),
                ));
            }
        }
        if config.label_symmetries && config.labels.is_none() {
            return Err(TrainError::Config("label_symmetries: there is no labelled set (labels)".into()));
        }
        if !(0.0..1.0).contains(&config.average_decay) {
            return Err(TrainError::Config(format!(
                "average_decay ({}) must be at least 0 and below 1",
                config.average_decay
            )));
        }
        if !(config.learning_rate > 0.0 && config.learning_rate_decay > 0.0 && config.grad_clip_norm > 0.0) {
            return Err(TrainError::Config(
                "learning_rate, learning_rate_decay and grad_clip_norm must be positive".into(),
            ));
        }
        Ok(config)
    }

    /// Checks that `self` may continue a run saved under `saved` after `completed` epochs:
    /// a run can be extended (more epochs, or more imitation epochs still ahead of it) but
    /// nothing else may change, because every completed epoch must keep the meaning it was
    /// trained with. Returns what differs otherwise.
    pub fn check_extends(&self, saved: &TrainConfig, completed: usize) -> Result<(), TrainError> {
        let mut same = self.clone();
        same.epochs = saved.epochs;
        same.imitation_epochs = saved.imitation_epochs;
        if same != *saved {
            return Err(TrainError::Config(
                "differs from the configuration saved in the checkpoint in more than epochs and imitation_epochs"
                    .into(),
            ));
        }
        if self.epochs < completed {
            return Err(TrainError::Config(format!(
                "epochs ({}) is below the {completed} epochs the run has completed",
                self.epochs
            )));
        }
        // The phase of every completed epoch must stay what it was.
        let phase_changes = |config: &TrainConfig| config.imitation_epochs.min(completed);
        if phase_changes(self) != phase_changes(saved) {
            return Err(TrainError::Config(format!(
                "imitation_epochs {} would change the phase of epochs the run has completed (it ran {} imitation epochs of {completed})",
                self.imitation_epochs,
                phase_changes(saved)
            )));
        }
        Ok(())
    }

    /// The sampling temperature of REINFORCE's episodes, refused unless finite and positive.
    pub(super) fn checked_sampling_temperature(&self) -> Result<crate::temperature::Temperature, TrainError> {
        crate::temperature::Temperature::new(self.sampling_temperature as f32).ok_or_else(|| {
            TrainError::Config(format!(
                "sampling_temperature ({}) must be finite and positive",
                self.sampling_temperature
            ))
        })
    }

    /// Writes the configuration as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a training config always serializes")
    }

    /// The network configuration: the variant's, with the overrides applied.
    pub fn policy_config(&self) -> Result<PolicyConfig, TrainError> {
        let mut json = serde_json::to_value(PolicyConfig::variant(self.variant)).expect("configs serialize");
        for (key, value) in &self.model {
            let slot =
                json.get_mut(key).ok_or_else(|| TrainError::Config(format!("[model]: unknown field {key:?}")))?;
            *slot = serde_json::to_value(value).map_err(|e| TrainError::Config(e.to_string()))?;
        }
        let config: PolicyConfig =
            serde_json::from_value(json).map_err(|e| TrainError::Config(format!("[model]: {e}")))?;
        config.check().map_err(|e| TrainError::Config(format!("[model]: {e}")))?;
        Ok(config)
    }

    pub(super) fn generators(&self) -> Result<Vec<DataSampler>, TrainError> {
        if self.data.is_empty() {
            return Err(TrainError::Config("data: at least one [[data]] entry is needed".into()));
        }
        self.data
            .iter()
            .enumerate()
            .map(|(i, spec)| {
                if !(spec.weight.is_finite() && spec.weight > 0.0) {
                    return Err(TrainError::Config(format!("data[{i}].weight must be positive")));
                }
                DataSampler::new(spec).map_err(|source| TrainError::Data { index: i, source })
            })
            .collect()
    }

    /// Batches per epoch (the last one may be smaller).
    pub fn batches_per_epoch(&self) -> usize {
        self.instances_per_epoch.div_ceil(self.batch_size)
    }
}
