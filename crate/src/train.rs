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
//! from the portable generator, sampling from the device generator reseeded per batch),
//! so a run resumed from the checkpoint of epoch `e` repeats epoch `e + 1` exactly as an
//! uninterrupted run would.
//!
//! This module does the work on values; reading the config file, writing checkpoints and
//! logs, and the progress display belong to the caller, through [`TrainObserver`].

use std::collections::BTreeMap;

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};

use crate::generator::{generate, BasePlacement, GeneratorConfig, Layout, Structure};
use crate::instance::Instance;
use crate::mdp::EnvOptions;
use crate::model::average::move_average;
use crate::model::calibrate::{calibrate_batch_norm, calibrate_batch_norm_by_round};
use crate::model::decode::{
    decode, decode_on_device, teacher_log_probs_after, teacher_log_probs_side_by_side, transformed, DecodeError,
    Decoded, Selection, TeacherOrder, TeacherScoring,
};
use crate::model::store::{self, StoreError};
use crate::model::{PolicyConfig, PolicyNetwork, Variant};
use crate::rng::{derive_seed, Rng};
use crate::search::{improve_after, SearchOptions};
use crate::stats::student_t_cdf;

/// One kind of training instance in the data mix. Each field is one value, or (where it
/// says so) a range `[low, high]` or a list drawn from anew for every batch, so that one
/// spec can cover a wide distribution of sizes, teams and layouts; every instance of a
/// batch shares the batch's draw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataSpec {
    /// mixed, long-chain, convergent or divergent, or a list of them.
    pub structure: OneOf<String>,
    /// Tasks, or `[low, high]` (inclusive).
    pub tasks: Span<usize>,
    /// UAVs, or `[low, high]` (inclusive).
    pub uavs: Span<usize>,
    /// Every UAV's range, or `[low, high]`.
    pub range: Span<f64>,
    /// Where the tasks lie (disk, square, clusters, ring), or a list. Default disk.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layout: Option<OneOf<String>>,
    /// Where the base lies (annulus, anywhere, centre), or a list. Default annulus.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<OneOf<String>>,
    /// The probability that a task anchors a dependency pattern (0 to 1), or `[low,
    /// high]`. Default the paper's 0.6.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deps: Option<Span<f64>>,
    /// The longest dependency chains, in hops, or `[low, high]`. Default the paper's 3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth: Option<Span<usize>>,
    /// Relative share of the batches. Default 1.
    #[serde(default = "one")]
    pub weight: f64,
}

/// One value, or an inclusive range `[low, high]` drawn from uniformly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Span<T> {
    One(T),
    Range([T; 2]),
}

impl<T: Copy + PartialOrd> Span<T> {
    /// The lowest and highest values.
    fn bounds(&self) -> (T, T) {
        match *self {
            Span::One(v) => (v, v),
            Span::Range([a, b]) => (a, b),
        }
    }
}

/// One value, or a list drawn from uniformly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OneOf<T> {
    One(T),
    Any(Vec<T>),
}

impl<T: Clone> OneOf<T> {
    fn values(&self) -> Vec<T> {
        match self {
            OneOf::One(v) => vec![v.clone()],
            OneOf::Any(vs) => vs.clone(),
        }
    }
}

fn one() -> f64 {
    1.0
}

/// The values a list of names stands for (`default` alone when there is no list), or what
/// is wrong with it.
fn parsed<T, E: std::fmt::Display>(
    names: Option<&OneOf<String>>,
    default: T,
    what: &str,
    parse: impl Fn(&str) -> Result<T, E>,
) -> Result<Vec<T>, String> {
    let Some(names) = names else { return Ok(vec![default]) };
    let names = names.values();
    if names.is_empty() {
        return Err(format!("{what}: the list is empty"));
    }
    names.iter().map(|n| parse(n).map_err(|e| e.to_string())).collect()
}

/// `(low, high)` when `low <= high` (which no NaN is), else what is wrong with it.
fn low_high<T: PartialOrd + Copy + std::fmt::Display>((a, b): (T, T), what: &str) -> Result<(T, T), String> {
    if a <= b {
        Ok((a, b))
    } else {
        Err(format!("{what}: [{a}, {b}] is not a range from low to high"))
    }
}

/// A [`DataSpec`] with its names parsed and its ranges checked: what a batch draws from.
#[derive(Debug, Clone, PartialEq)]
pub struct DataSampler {
    structures: Vec<Structure>,
    tasks: (usize, usize),
    uavs: (usize, usize),
    range: (f64, f64),
    layouts: Vec<Layout>,
    bases: Vec<BasePlacement>,
    deps: (f64, f64),
    depth: (usize, usize),
    /// Relative share of the batches.
    pub weight: f64,
}

impl DataSampler {
    fn new(spec: &DataSpec) -> Result<Self, String> {
        let structures = parsed(Some(&spec.structure), Structure::Mixed, "structure", Structure::parse)?;
        let layouts = parsed(spec.layout.as_ref(), Layout::Disk, "layout", Layout::parse)?;
        let bases = parsed(spec.base.as_ref(), BasePlacement::Annulus, "base", BasePlacement::parse)?;
        let paper = GeneratorConfig::new(Structure::Mixed, 1, 1, 1.0);
        let deps =
            low_high(spec.deps.map_or((paper.anchor_probability, paper.anchor_probability), |d| d.bounds()), "deps")?;
        if !(0.0..=1.0).contains(&deps.0) || !(0.0..=1.0).contains(&deps.1) {
            return Err("deps must lie from 0 to 1".into());
        }
        let depth = low_high(spec.depth.map_or((paper.rings - 1, paper.rings - 1), |d| d.bounds()), "depth")?;
        if depth.0 == 0 {
            return Err("depth must be at least 1 hop".into());
        }
        Ok(Self {
            structures,
            tasks: low_high(spec.tasks.bounds(), "tasks")?,
            uavs: low_high(spec.uavs.bounds(), "uavs")?,
            range: low_high(spec.range.bounds(), "range")?,
            layouts,
            bases,
            deps,
            depth,
            weight: spec.weight,
        })
    }

    /// A generator configuration drawn from the spec. A field with one value draws
    /// nothing, so a spec of single values takes no draws at all.
    fn draw(&self, rng: &mut crate::rng::Rng) -> GeneratorConfig {
        let pick = |rng: &mut crate::rng::Rng, n: usize| if n > 1 { rng.below(n) } else { 0 };
        let between = |rng: &mut crate::rng::Rng, (a, b): (usize, usize)| if a < b { rng.between(a, b) } else { a };
        let uniform = |rng: &mut crate::rng::Rng, (a, b): (f64, f64)| if a < b { rng.uniform(a, b) } else { a };
        let structure = self.structures[pick(rng, self.structures.len())];
        let tasks = between(rng, self.tasks);
        let uavs = between(rng, self.uavs);
        let range = uniform(rng, self.range);
        let mut config = GeneratorConfig::new(structure, tasks, uavs, range);
        config.layout = self.layouts[pick(rng, self.layouts.len())];
        config.base = self.bases[pick(rng, self.bases.len())];
        config.anchor_probability = uniform(rng, self.deps);
        config.rings = between(rng, self.depth) + 1;
        config
    }

    /// The configurations the spec can draw at its two ends (every field at its lowest, then
    /// at its highest), for each structure, layout and base: the generator checks each
    /// field on its own, so these stand for every draw.
    fn ends(&self) -> Vec<GeneratorConfig> {
        let mut ends = Vec::new();
        for &structure in &self.structures {
            for &layout in &self.layouts {
                for &base in &self.bases {
                    for high in [false, true] {
                        let end = |(a, b): (usize, usize)| if high { b } else { a };
                        let range = if high { self.range.1 } else { self.range.0 };
                        let mut config = GeneratorConfig::new(structure, end(self.tasks), end(self.uavs), range);
                        config.layout = layout;
                        config.base = base;
                        config.anchor_probability = if high { self.deps.1 } else { self.deps.0 };
                        config.rings = end(self.depth) + 1;
                        ends.push(config);
                    }
                }
            }
        }
        ends
    }
}

/// A training configuration, read from TOML. The defaults are the paper's budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// The network variant (c2t-ja, am-joint, no-cga, no-pha, no-ce).
    #[serde(default = "default_variant")]
    pub variant: String,
    /// Overrides of the variant's network configuration (d_model, n_heads, ...).
    #[serde(default)]
    pub model: BTreeMap<String, toml::Value>,
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default = "default_epochs")]
    pub epochs: usize,
    #[serde(default = "default_instances")]
    pub instances_per_epoch: usize,
    #[serde(default = "default_batch")]
    pub batch_size: usize,
    #[serde(default = "default_validation")]
    pub validation_instances: usize,
    #[serde(default = "default_lr")]
    pub learning_rate: f64,
    #[serde(default = "default_decay")]
    pub learning_rate_decay: f64,
    #[serde(default = "default_clip")]
    pub grad_clip_norm: f64,
    /// The one-sided paired t-test level for baseline updates.
    #[serde(default = "default_p")]
    pub baseline_p_value: f64,
    /// The data mix; each batch draws one spec by weight.
    #[serde(default = "default_data")]
    pub data: Vec<DataSpec>,
    /// Epochs of imitation before REINFORCE, counted in `epochs`: a warm start beyond the
    /// paper, in which the policy learns to pick the search solver's plans (maximizing
    /// their log-probability). Default 0: the paper's method from the first epoch.
    #[serde(default)]
    pub imitation_epochs: usize,
    /// Search iterations per teacher plan in the imitation epochs. Default 200.
    #[serde(default = "default_teacher_iterations")]
    pub teacher_iterations: usize,
    /// Where the teacher's search starts in the imitation epochs: `greedy`, the greedy
    /// heuristic's plan (the default), or `policy`, the policy's own greedy plan, so that
    /// the teacher corrects the policy's plans rather than showing it someone else's (an
    /// expert-iteration step: the teacher is never worse than the policy's own plan, and
    /// its trajectories stay near the states the policy visits), or `policy-prefix`, the
    /// teacher takes over the policy's greedy episode after a random number of its rounds
    /// (uniform from none to all but the last) and only the teacher's rounds are scored, so
    /// that the network learns the teacher's moves in states its own moves lead to, with its
    /// own moves as the history the decoder attends over (a DAgger-style relabelling).
    #[serde(default)]
    pub teacher_start: TeacherStart,
    /// How a teacher's round is scored in the imitation epochs: `trace`, its pairs in UAV
    /// order (the default, and what the shipped imitation models were trained with), or
    /// `policy`, in the order the network prefers, so that the loss is the probability of
    /// the teacher's joint action as a set rather than also of an order of the UAVs the
    /// network cannot see (see [`TeacherOrder`]).
    #[serde(default)]
    pub teacher_order: TeacherOrder,
    /// How imitation scores a teacher's rounds: `rounds`, one after the other as decoding
    /// runs (the default), or `side-by-side`, chunks of rounds in one pass of the decoder
    /// (see [`TeacherScoring`]; needs `[model] frozen_decoder_statistics = true`).
    #[serde(default)]
    pub teacher_scoring: TeacherScoring,
    /// The REINFORCE baseline: `greedy-rollout`, the paper's (a copy of the policy decodes
    /// greedily), or `shared`, a POMO-style shared baseline: every instance is sampled once
    /// on each of its first `shared_views` symmetries of the square, and each episode's
    /// advantage is its reward minus the mean of its instance's episodes. The t-test still
    /// decides, on the validation set, which policy is kept as the model.
    #[serde(default)]
    pub baseline: BaselineKind,
    /// Episodes per instance under the shared baseline, one per symmetry (2 to 8). Default 8.
    #[serde(default = "default_shared_views")]
    pub shared_views: usize,
    /// Data-parallel workers. Each takes an equal share of every batch on a thread of its
    /// own, with its own copy of the policy; their gradients are summed in worker order
    /// (the all-reduce of distributed data-parallel training) before one optimizer step.
    /// As in DDP without synchronized BatchNorm, each worker normalizes with its own
    /// share's statistics and the running statistics kept are the first worker's. The
    /// results depend on the number of workers, so it is part of the config. Default 1:
    /// the paper's single-device step.
    #[serde(default = "default_workers")]
    pub workers: usize,
    /// Batches of the data mix on which each epoch's policy has its BatchNorm statistics
    /// recomputed as plain means before it is validated, and so before it may become the
    /// baseline and the model (see [`crate::model::calibrate`]). Default 0: burn's running
    /// averages, as the paper's training leaves them.
    #[serde(default)]
    pub calibration_batches: usize,
    /// Weight averaging beyond the paper: after every optimizer step a moving average of
    /// the policy's weights moves `1 - average_decay` of the way towards them (see
    /// [`crate::model::average`]), and at the end of each epoch the average, not the policy
    /// itself, is calibrated, validated and may become the baseline and the model. Training
    /// goes on from the policy. Between 0 and 1; default 0: no averaging, the paper's way.
    #[serde(default)]
    pub average_decay: f64,
    /// Where REINFORCE's episodes are decoded: `core`, the core's f64 MDP with one read of
    /// the picks per round, or `device`, the MDP on the device's tensors with one read of
    /// the done flags per round and the picks replayed through the core at the end (see
    /// [`crate::model::tensor_env`]). Imitation always scores the teacher's picks in the
    /// core's MDP. Default `core`.
    #[serde(default)]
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

fn default_shared_views() -> usize {
    8
}

fn default_workers() -> usize {
    1
}

fn default_teacher_iterations() -> usize {
    200
}

fn default_variant() -> String {
    "c2t-ja".into()
}
fn default_seed() -> u64 {
    126
}
fn default_epochs() -> usize {
    150
}
fn default_instances() -> usize {
    128_000
}
fn default_batch() -> usize {
    512
}
fn default_validation() -> usize {
    2048
}
fn default_lr() -> f64 {
    1e-4
}
fn default_decay() -> f64 {
    0.995
}
fn default_clip() -> f64 {
    3.0
}
fn default_p() -> f64 {
    0.05
}
fn default_data() -> Vec<DataSpec> {
    vec![DataSpec {
        structure: OneOf::One("mixed".into()),
        tasks: Span::One(100),
        uavs: Span::One(4),
        range: Span::One(1.8),
        layout: None,
        base: None,
        deps: None,
        depth: None,
        weight: 1.0,
    }]
}

/// Why training could not start or go on.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("training config: {0}")]
    Config(String),
    #[error(transparent)]
    Decode(#[from] DecodeError),
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    #[error("training: {0}")]
    Worker(String),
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
        if config.imitation_epochs > 0 && config.teacher_iterations == 0 {
            return Err(TrainError::Config("teacher_iterations must be at least 1 for imitation".into()));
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

    /// Writes the configuration as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a training config always serializes")
    }

    /// The network configuration: the variant's, with the overrides applied.
    pub fn policy_config(&self) -> Result<PolicyConfig, TrainError> {
        let variant = Variant::parse(&self.variant).map_err(TrainError::Config)?;
        let mut json = serde_json::to_value(PolicyConfig::variant(variant)).expect("configs serialize");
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

    fn generators(&self) -> Result<Vec<DataSampler>, TrainError> {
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
                DataSampler::new(spec).map_err(|e| TrainError::Config(format!("data[{i}]: {e}")))
            })
            .collect()
    }

    /// Batches per epoch (the last one may be smaller).
    pub fn batches_per_epoch(&self) -> usize {
        self.instances_per_epoch.div_ceil(self.batch_size)
    }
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

/// What one epoch did; a line of the metrics log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    pub epoch: usize,
    /// `reinforce` (the paper's method) or `imitation` (learning the search's plans).
    #[serde(default = "reinforce")]
    pub phase: String,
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
    /// Greedy validation ATCR of the policy and of the baseline (before any update), in percent.
    pub validation_atcr: f64,
    pub baseline_validation_atcr: f64,
    /// One-sided paired t-test p-value that the policy beats the baseline.
    pub p_value: f64,
    pub baseline_updated: bool,
    pub instances: usize,
    pub seconds: f64,
}

fn reinforce() -> String {
    "reinforce".into()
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

/// The validation set: fixed by the seed, drawn from the data mix like the training data.
pub fn validation_set(config: &TrainConfig) -> Result<Vec<Instance>, TrainError> {
    let generators = config.generators()?;
    let seed = derive_seed(config.seed, u64::MAX);
    (0..config.validation_instances)
        .map(|i| {
            // Each instance draws its own configuration from its spec (a spec of single
            // values draws nothing).
            let mut draw = crate::rng::Rng::seed_from(derive_seed(seed, !(i as u64)));
            let generator = generators[i % generators.len()].draw(&mut draw);
            generate(&generator, seed, i as u64).map_err(|e| TrainError::Config(e.to_string()))
        })
        .collect()
}

/// The instances of batch `batch` of epoch `epoch`.
pub fn training_batch(config: &TrainConfig, epoch: usize, batch: usize) -> Result<Vec<Instance>, TrainError> {
    let generators = config.generators()?;
    let total: f64 = generators.iter().map(|g| g.weight).sum();
    let stream = derive_seed(config.seed, (epoch as u64) << 32 | batch as u64);
    let mut draw = crate::rng::Rng::seed_from(stream);
    let mut target = draw.next_f64() * total;
    let mut chosen = &generators[0];
    for sampler in &generators {
        chosen = sampler;
        if target < sampler.weight {
            break;
        }
        target -= sampler.weight;
    }
    // The batch's own configuration, drawn after the spec (no draw for single values).
    let chosen = chosen.draw(&mut draw);
    let start = batch * config.batch_size;
    let size = config.batch_size.min(config.instances_per_epoch.saturating_sub(start));
    (0..size).map(|i| generate(&chosen, stream, i as u64).map_err(|e| TrainError::Config(e.to_string()))).collect()
}

/// The batches BatchNorm is calibrated on
/// ([`calibrate_batch_norm`](crate::model::calibrate::calibrate_batch_norm)): `count` batches of
/// `batch_size` instances drawn from the data mix as training batches are, from a stream
/// of their own (fixed by the seed, apart from every epoch's).
pub fn calibration_batches(config: &TrainConfig, count: usize) -> Result<Vec<Vec<Instance>>, TrainError> {
    // An epoch no run reaches, with room for every batch: its instances are every batch's
    // full `batch_size`.
    let calibration = TrainConfig { instances_per_epoch: config.batch_size * count, ..config.clone() };
    (0..count).map(|b| training_batch(&calibration, u32::MAX as usize, b)).collect()
}

/// A model file with its BatchNorm statistics calibrated on `batches` batches of the
/// config's data mix ([`calibration_batches`]); the weights and the configuration are the
/// file's (`by_round` sets the configuration's `round_statistics`: the decoder then keeps
/// each round's statistics, see [`calibrate_batch_norm_by_round`]), and the header's
/// metadata records the calibration.
pub fn calibrate_model(
    bytes: &[u8],
    config: &TrainConfig,
    batches: usize,
    by_round: bool,
    device: &Device,
) -> Result<Vec<u8>, TrainError> {
    if batches == 0 {
        return Err(TrainError::Config("calibration needs at least one batch".into()));
    }
    let training = device.clone().autodiff();
    let (mut header, network) = store::from_bytes(bytes, &training)?;
    let data = calibration_batches(config, batches)?;
    let (policy_config, calibrated, by) = if by_round {
        let (policy_config, calibrated) = calibrate_batch_norm_by_round(&network, &header.config, &data, &training)?;
        let by = format!(", the decoder by round ({} rounds)", policy_config.round_statistics.unwrap_or(0));
        (policy_config, calibrated, by)
    } else {
        let plain = PolicyConfig { round_statistics: None, ..header.config.clone() };
        (plain, calibrate_batch_norm(&network, &header.config, &data, &training)?, String::new())
    };
    header.metadata.insert("batch_norm".into(), format!("{}{by}", calibration_note(config, batches)));
    Ok(store::to_bytes(&policy_config, &calibrated, header.metadata)?)
}

/// How a model's BatchNorm statistics were calibrated, for its file's metadata.
pub fn calibration_note(config: &TrainConfig, batches: usize) -> String {
    format!(
        "calibrated on {batches} batches of {} instances of the training mix, seed {}",
        config.batch_size, config.seed
    )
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
        let decoded = decode(network, config, &refs, EnvOptions::default(), Selection::Greedy, false, device)?;
        rates.extend(completion_rates(part, decoded.rollouts.iter().map(|r| r.reward)));
    }
    Ok(rates)
}

/// One-sided paired t-test: the p-value of "a is better than b on average".
pub fn paired_t_test_greater(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    if n < 2 {
        return 1.0;
    }
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let mean = d.iter().sum::<f64>() / n as f64;
    let var = d.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
    if var == 0.0 {
        return if mean > 0.0 { 0.0 } else { 1.0 };
    }
    let t = mean / (var / n as f64).sqrt();
    1.0 - student_t_cdf(t, (n - 1) as f64)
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
        None => policy_config.init(&training).map_err(TrainError::Config)?,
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

/// Sums the squared gradients of every float parameter.
struct GradNorm<'a> {
    grads: &'a GradientsParams,
    sum: f64,
}

impl ModuleVisitor for GradNorm<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(grad) = self.grads.get::<D>(param.id) {
            let squared: f32 = grad.square().sum().into_scalar();
            self.sum += squared as f64;
        }
    }
}

/// Runs the epochs from `state.epoch` to `config.epochs`.
pub fn train(
    config: &TrainConfig,
    mut state: TrainState,
    device: &Device,
    observer: &mut dyn TrainObserver,
) -> Result<TrainState, TrainError> {
    let policy_config = config.policy_config()?;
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
        let imitation = epoch <= config.imitation_epochs;
        for batch in 0..batches {
            let instances = training_batch(config, epoch, batch)?;
            let batch_seed = derive_seed(config.seed, (epoch as u64) << 32 | batch as u64 | 1 << 63);
            let step = BatchStep {
                config,
                policy_config: &policy_config,
                baseline: &state.baseline,
                imitation,
                batch_seed,
                training: &training,
                inference: &inference,
            };
            let (loss_value, grads, r, rb) = step.run(&state.policy, &instances)?;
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
        let mean = |v: &[f64]| 100.0 * v.iter().sum::<f64>() / v.len().max(1) as f64;
        let record = EpochRecord {
            epoch,
            phase: if imitation { "imitation".into() } else { reinforce() },
            learning_rate: state.learning_rate,
            train_atcr: 100.0 * sampled_sum / count as f64,
            baseline_train_atcr: 100.0 * baseline_sum / count as f64,
            mean_loss: loss_sum / count as f64,
            mean_grad_norm: norm_sum / count as f64,
            validation_atcr: mean(&policy_validation),
            baseline_validation_atcr: mean(&state.baseline_validation),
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

/// One optimizer step's worth of work on a batch: the loss, its gradients and the
/// completion rates, computed by `config.workers` data-parallel workers.
struct BatchStep<'a> {
    config: &'a TrainConfig,
    policy_config: &'a PolicyConfig,
    baseline: &'a PolicyNetwork,
    imitation: bool,
    batch_seed: u64,
    training: &'a Device,
    inference: &'a Device,
}

/// A worker's result: its share of the batch loss (a value), its gradients and the rates
/// of its instances.
type ShareResult = (f64, GradientsParams, Vec<f64>, Vec<f64>);

impl BatchStep<'_> {
    /// Splits the batch into contiguous shares, one per worker. The first share runs on
    /// this thread with the policy itself (so its BatchNorm running statistics are the
    /// ones kept, updated from one thread as burn expects); the others run on threads of
    /// their own, each with a fresh copy of the policy (`valid().train()`: the same
    /// weights and parameter ids, an autodiff graph and running statistics of its own).
    /// The gradients are then summed in share order, so the step is deterministic.
    fn run(
        &self,
        policy: &PolicyNetwork,
        instances: &[Instance],
    ) -> Result<(f64, GradientsParams, Vec<f64>, Vec<f64>), TrainError> {
        let share = instances.len().div_ceil(self.config.workers.max(1));
        let shares: Vec<(usize, &[Instance])> =
            instances.chunks(share).enumerate().map(|(i, c)| (i * share, c)).collect();
        if shares.len() == 1 {
            return self.share(policy, instances, 0, instances.len());
        }
        let copies: Vec<PolicyNetwork> = shares[1..].iter().map(|_| policy.valid().train()).collect();
        let results: Vec<Result<ShareResult, TrainError>> = std::thread::scope(|scope| {
            let handles: Vec<_> = shares[1..]
                .iter()
                .zip(&copies)
                .map(|(&(offset, part), copy)| scope.spawn(move || self.share(copy, part, offset, instances.len())))
                .collect();
            let mut results = vec![self.share(policy, shares[0].1, 0, instances.len())];
            for handle in handles {
                results.push(
                    handle.join().unwrap_or_else(|_| Err(TrainError::Worker("a data-parallel worker panicked".into()))),
                );
            }
            results
        });
        let mut loss = 0.0;
        let (mut rates, mut baseline_rates) = (Vec::new(), Vec::new());
        let mut parts = Vec::with_capacity(results.len());
        for result in results {
            let (value, grads, r, rb) = result?;
            loss += value;
            rates.extend(r);
            baseline_rates.extend(rb);
            parts.push(grads);
        }
        let mut sum = GradSum { parts, sum: GradientsParams::new() };
        policy.visit(&mut sum);
        Ok((loss, sum.sum, rates, baseline_rates))
    }

    /// One worker's share: `instances` are the batch's from index `offset` on, and the
    /// loss is scaled by their share of the whole batch (`batch_len`), so that the shares'
    /// gradients sum to the gradient of the batch mean.
    fn share(
        &self,
        policy: &PolicyNetwork,
        instances: &[Instance],
        offset: usize,
        batch_len: usize,
    ) -> Result<ShareResult, TrainError> {
        let (loss, r, rb) = if self.imitation {
            imitation_loss(self.config, policy, self.policy_config, instances, offset, self.batch_seed, self.training)?
        } else {
            match self.config.baseline {
                BaselineKind::GreedyRollout => self.greedy_rollout_loss(policy, instances, offset)?,
                BaselineKind::Shared => self.shared_baseline_loss(policy, instances, offset)?,
            }
        };
        let loss = loss.mul_scalar(instances.len() as f64 / batch_len as f64);
        let value: f32 = loss.clone().detach().into_scalar();
        let grads = GradientsParams::from_grads(loss.backward(), policy);
        Ok((value as f64, grads, r, rb))
    }

    /// Decodes a batch in the configured environment: the core's MDP, or the MDP on the
    /// device's tensors.
    fn decode(
        &self,
        network: &PolicyNetwork,
        instances: &[&Instance],
        selection: Selection,
        device: &Device,
    ) -> Result<Decoded, TrainError> {
        Ok(match self.config.environment {
            EnvironmentKind::Core => {
                decode(network, self.policy_config, instances, EnvOptions::default(), selection, false, device)?
            }
            EnvironmentKind::Device => decode_on_device(network, self.policy_config, instances, selection, device)?,
        })
    }

    /// The paper's REINFORCE (equation 15): the policy samples, the baseline network
    /// decodes the same instances greedily, and the advantage is the difference of their
    /// completion rates. Returns the loss and both rates.
    fn greedy_rollout_loss(
        &self,
        policy: &PolicyNetwork,
        instances: &[Instance],
        offset: usize,
    ) -> Result<(Tensor<1>, Vec<f64>, Vec<f64>), TrainError> {
        let refs: Vec<&Instance> = instances.iter().collect();
        let sampling = Selection::SampleSeeded(derive_seed(self.batch_seed, offset as u64));
        let sampled = self.decode(policy, &refs, sampling, self.training)?;
        let greedy = self.decode(self.baseline, &refs, Selection::Greedy, self.inference)?;
        let r = completion_rates(instances, sampled.rollouts.iter().map(|x| x.reward));
        let rb = completion_rates(instances, greedy.rollouts.iter().map(|x| x.reward));
        let advantages: Vec<f64> = r.iter().zip(&rb).map(|(a, b)| a - b).collect();
        Ok((reinforce_loss(&advantages, sampled.log_probs, self.training), r, rb))
    }

    /// REINFORCE with the POMO-style shared baseline: each instance sampled on its first
    /// `shared_views` symmetries, advantages against the mean of its own episodes. The
    /// rates returned are each instance's best episode and the mean (its baseline).
    fn shared_baseline_loss(
        &self,
        policy: &PolicyNetwork,
        instances: &[Instance],
        offset: usize,
    ) -> Result<(Tensor<1>, Vec<f64>, Vec<f64>), TrainError> {
        let views_per = self.config.shared_views;
        let views: Vec<Instance> =
            instances.iter().flat_map(|i| (0..views_per).map(move |k| transformed(i, k))).collect();
        let refs: Vec<&Instance> = views.iter().collect();
        let sampling = Selection::SampleSeeded(derive_seed(self.batch_seed, offset as u64));
        let sampled = self.decode(policy, &refs, sampling, self.training)?;
        let rates = completion_rates(&views, sampled.rollouts.iter().map(|x| x.reward));
        let advantages = shared_advantages(&rates, views_per);
        let best = rates.chunks(views_per).map(|g| g.iter().copied().fold(f64::NEG_INFINITY, f64::max)).collect();
        let mean = rates.chunks(views_per).map(|g| g.iter().sum::<f64>() / g.len() as f64).collect();
        Ok((reinforce_loss(&advantages, sampled.log_probs, self.training), best, mean))
    }
}

/// The REINFORCE loss: minus the mean of each episode's advantage times its
/// log-probability (the advantages are constants, so no gradient flows through them).
fn reinforce_loss(advantages: &[f64], log_probs: Tensor<1>, device: &Device) -> Tensor<1> {
    let advantages: Vec<f32> = advantages.iter().map(|&a| a as f32).collect();
    let n = advantages.len();
    Tensor::<1>::from_data(TensorData::new(advantages, [n]), device).mul(log_probs).neg().mean()
}

/// Each reward minus the mean of its group of `group` consecutive rewards: the advantages
/// under a shared baseline, which sum to zero within every group.
pub fn shared_advantages(rewards: &[f64], group: usize) -> Vec<f64> {
    rewards
        .chunks(group.max(1))
        .flat_map(|g| {
            let mean = g.iter().sum::<f64>() / g.len() as f64;
            g.iter().map(move |r| r - mean)
        })
        .collect()
}

/// Sums the workers' gradients parameter by parameter, in worker order.
struct GradSum {
    parts: Vec<GradientsParams>,
    sum: GradientsParams,
}

impl ModuleVisitor for GradSum {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let mut total: Option<Tensor<D>> = None;
        for part in &mut self.parts {
            if let Some(grad) = part.remove::<D>(param.id) {
                total = Some(match total {
                    Some(t) => t.add(grad),
                    None => grad,
                });
            }
        }
        if let Some(total) = total {
            self.sum.register(param.id, total);
        }
    }
}

/// The imitation loss of a batch: the mean negative log-probability of the teacher's
/// plans (the search from the greedy heuristic's or the policy's greedy plan, seeded per
/// batch; under `policy-prefix` only the rounds after the policy's kept ones). Also returns
/// the teacher's and the starting plans' completion rates.
fn imitation_loss(
    config: &TrainConfig,
    policy: &PolicyNetwork,
    policy_config: &PolicyConfig,
    instances: &[Instance],
    offset: usize,
    batch_seed: u64,
    training: &Device,
) -> Result<(Tensor<1>, Vec<f64>, Vec<f64>), TrainError> {
    let options = EnvOptions::default();
    let refs: Vec<&Instance> = instances.iter().collect();
    let starts: Vec<crate::policy::Rollout> = match config.teacher_start {
        TeacherStart::Greedy => instances
            .iter()
            .map(|instance| {
                crate::policy::rollout(instance, options, &mut crate::policy::GreedyPolicy).map_err(DecodeError::from)
            })
            .collect::<Result<_, _>>()?,
        // Decoded on the training device, so that BatchNorm normalizes with the batch's own
        // statistics as in the loss's pass. In the middle of training the running
        // statistics are those of the last rounds decoded (see `model::calibrate`): greedy
        // decoding with them completed about 10 points fewer tasks than the calibrated
        // policy, and the teacher would have corrected episodes the policy never plays.
        TeacherStart::Policy | TeacherStart::PolicyPrefix => {
            decode(policy, policy_config, &refs, options, Selection::Greedy, false, training)?.rollouts
        }
    };
    let mut teachers = Vec::with_capacity(instances.len());
    let mut greedy_rewards = Vec::with_capacity(instances.len());
    let mut kept_rounds = Vec::with_capacity(instances.len());
    for (i, (instance, start)) in instances.iter().zip(&starts).enumerate() {
        let seed = derive_seed(batch_seed, (offset + i) as u64);
        let search = SearchOptions { iterations: config.teacher_iterations, seed, ..Default::default() };
        // Its own stream, so that the plain teacher's searches stay seeded as before.
        let kept = match config.teacher_start {
            TeacherStart::PolicyPrefix => Rng::seed_from(derive_seed(seed, 1)).below(start.trace.rounds.len().max(1)),
            TeacherStart::Greedy | TeacherStart::Policy => 0,
        };
        teachers.push(improve_after(instance, &start.plan, kept, &search, &mut |_| true));
        greedy_rewards.push(start.reward);
        kept_rounds.push(kept);
    }
    let mut traces = Vec::with_capacity(instances.len());
    for (instance, plan) in instances.iter().zip(&teachers) {
        traces.push(crate::mdp::replay(instance, plan, options).map_err(DecodeError::from)?.trace());
    }
    let teacher_rewards: Vec<f64> = traces.iter().map(|t| t.reward).collect();
    let log_probs = match config.teacher_scoring {
        TeacherScoring::Rounds => teacher_log_probs_after,
        TeacherScoring::SideBySide => teacher_log_probs_side_by_side,
    }(policy, policy_config, &refs, &traces, &kept_rounds, config.teacher_order, training)?;
    Ok((
        log_probs.neg().mean(),
        completion_rates(instances, teacher_rewards.into_iter()),
        completion_rates(instances, greedy_rewards.into_iter()),
    ))
}

/// The JSON part of a checkpoint.
#[derive(Debug, Serialize, Deserialize)]
struct CheckpointHeader {
    format: String,
    config: TrainConfig,
    epoch: usize,
    learning_rate: f64,
    baseline_validation: Vec<f64>,
    history: Vec<EpochRecord>,
    /// Byte lengths of the policy, baseline and optimizer blobs that follow.
    lengths: [usize; 3],
    /// The byte length of the weight average's blob, after those, when there is one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    average_length: Option<usize>,
}

const CHECKPOINT_FORMAT: &str = "c2t-checkpoint/1";

/// Serializes a training state with its config: a u32 header length, the JSON header,
/// then the policy and baseline model files and the optimizer record.
pub fn checkpoint_bytes(config: &TrainConfig, state: &TrainState) -> Result<Vec<u8>, TrainError> {
    let policy_config = config.policy_config()?;
    // Saved through a frozen copy, so that pending BatchNorm updates are folded in first.
    let policy = store::to_bytes(&policy_config, &frozen_copy(&state.policy), BTreeMap::new())?;
    let baseline = store::to_bytes(&policy_config, &state.baseline, BTreeMap::new())?;
    let optimizer = state.optimizer.into_bytes().map_err(|e| TrainError::Checkpoint(e.to_string()))?;
    let average =
        state.average.as_ref().map(|average| store::to_bytes(&policy_config, average, BTreeMap::new())).transpose()?;
    let header = CheckpointHeader {
        format: CHECKPOINT_FORMAT.into(),
        config: config.clone(),
        epoch: state.epoch,
        learning_rate: state.learning_rate,
        baseline_validation: state.baseline_validation.clone(),
        history: state.history.clone(),
        lengths: [policy.len(), baseline.len(), optimizer.len()],
        average_length: average.as_ref().map(Vec::len),
    };
    let header = serde_json::to_vec(&header).map_err(|e| TrainError::Checkpoint(e.to_string()))?;
    let mut bytes = (header.len() as u32).to_le_bytes().to_vec();
    bytes.extend_from_slice(&header);
    bytes.extend_from_slice(&policy);
    bytes.extend_from_slice(&baseline);
    bytes.extend_from_slice(&optimizer);
    if let Some(average) = &average {
        bytes.extend_from_slice(average);
    }
    Ok(bytes)
}

/// Restores a training state (and its config) from [`checkpoint_bytes`].
pub fn restore(bytes: &[u8], device: &Device) -> Result<(TrainConfig, TrainState), TrainError> {
    let bad = |what: &str| TrainError::Checkpoint(what.to_string());
    let (length, rest) = bytes.split_at_checked(4).ok_or_else(|| bad("truncated"))?;
    let length = u32::from_le_bytes(length.try_into().expect("four bytes")) as usize;
    let (header, rest) = rest.split_at_checked(length).ok_or_else(|| bad("truncated header"))?;
    let header: CheckpointHeader = serde_json::from_slice(header).map_err(|e| TrainError::Checkpoint(e.to_string()))?;
    if header.format != CHECKPOINT_FORMAT {
        return Err(bad("not a c2t checkpoint"));
    }
    let [a, b, c] = header.lengths;
    let d = header.average_length.unwrap_or(0);
    if rest.len() != a + b + c + d {
        return Err(bad("the blobs do not match their recorded lengths"));
    }
    if header.average_length.is_some() != (header.config.average_decay > 0.0) {
        return Err(bad("the weight average does not match the config's average_decay"));
    }
    let training = device.clone().autodiff();
    let (_, policy) = store::from_bytes(&rest[..a], &training)?;
    let (_, baseline) = store::from_bytes(&rest[a..a + b], &device.clone().without_autodiff())?;
    let optimizer = optimizer(&header.config)
        .from_bytes(Bytes::from_bytes_vec(rest[a + b..a + b + c].to_vec()))
        .map_err(|e| TrainError::Checkpoint(e.to_string()))?;
    let inference = device.clone().without_autodiff();
    let average = header
        .average_length
        .map(|_| store::from_bytes(&rest[a + b + c..], &inference))
        .transpose()?
        .map(|(_, network)| network);
    let state = TrainState {
        epoch: header.epoch,
        average,
        learning_rate: header.learning_rate,
        policy,
        baseline,
        optimizer,
        baseline_validation: header.baseline_validation,
        history: header.history,
    };
    Ok((header.config, state))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `initial_state` under a lock, with every parameter read before the lock is let go.
    /// The backend draws initial weights lazily, at a parameter's first read, from one
    /// generator per process, and these tests run in parallel: without the lock a seed
    /// would not give the same network on every run.
    fn initial(config: &TrainConfig, device: &Device) -> TrainState {
        struct Touch;
        impl ModuleVisitor for Touch {
            fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
                let _ = param.val();
            }
        }
        static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _guard = LOCK.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let state = initial_state(config, device).unwrap();
        state.policy.visit(&mut Touch);
        state.baseline.visit(&mut Touch);
        state
    }

    const CONFIG: &str = r#"
seed = 5
batch_size = 6
workers = 2
teacher_iterations = 10

[model]
d_model = 16
n_heads = 2
d_ff = 32
n_layers = 1

[[data]]
structure = "mixed"
tasks = 10
uavs = 2
range = 1.8
"#;

    /// A family the untrained network plays badly and a small one can learn: 20 tasks, 2
    /// UAVs and a short range, so that the order of the tasks decides how many get done.
    /// BASELINE, RATE, BATCH and EPOCHS are filled in by each test.
    const LEARNABLE: &str = r#"
seed = 21
epochs = EPOCHS
instances_per_epoch = 256
batch_size = BATCH
validation_instances = 64
learning_rate = RATE
baseline = "BASELINE"

[model]
d_model = 32
n_heads = 2
d_ff = 64
n_layers = 1

[[data]]
structure = "mixed"
tasks = 20
uavs = 2
range = 1.5
"#;

    /// Points of validation ATCR the learning test asks for over the untrained network.
    const LEARNING_MARGIN: f64 = 5.0;

    /// Two workers on their threads give exactly the loss, rates and gradients of the two
    /// shares computed one after the other on this thread and summed in order, for both
    /// phases; and a gradient reaches every parameter that a one-worker step reaches.
    #[test]
    fn data_parallel_workers_sum_their_shares_exactly() {
        let config = TrainConfig::from_toml(CONFIG).unwrap();
        let device = Device::flex();
        let state = initial(&config, &device);
        let policy_config = config.policy_config().unwrap();
        let (training, inference) = (device.clone().autodiff(), device.clone().without_autodiff());
        let instances = training_batch(&config, 1, 0).unwrap();
        let shared = TrainConfig { baseline: BaselineKind::Shared, shared_views: 3, ..config.clone() };
        for (imitation, config) in [(true, &config), (false, &config), (false, &shared)] {
            let step = BatchStep {
                config,
                policy_config: &policy_config,
                baseline: &state.baseline,
                imitation,
                batch_seed: 77,
                training: &training,
                inference: &inference,
            };
            let (loss, grads, rates, baseline_rates) = step.run(&state.policy, &instances).unwrap();

            let (first, second) = instances.split_at(3);
            let a = step.share(&state.policy.valid().train(), first, 0, 6).unwrap();
            let b = step.share(&state.policy.valid().train(), second, 3, 6).unwrap();
            assert_eq!(loss, a.0 + b.0, "imitation {imitation}");
            assert_eq!(rates, [a.2.clone(), b.2.clone()].concat());
            assert_eq!(baseline_rates, [a.3.clone(), b.3.clone()].concat());
            let mut sum = GradSum { parts: vec![a.1, b.1], sum: GradientsParams::new() };
            state.policy.visit(&mut sum);
            let expected = crate::model::gradients(&state.policy, &sum.sum);
            let got = crate::model::gradients(&state.policy, &grads);
            assert_eq!(got, expected, "imitation {imitation}");

            let single = TrainConfig { workers: 1, ..(*config).clone() };
            let one = BatchStep { config: &single, ..step };
            let (_, one_grads, _, _) = one.run(&state.policy.valid().train(), &instances).unwrap();
            let reached = crate::model::gradients(&state.policy, &one_grads);
            assert_eq!(reached.len(), got.len());
            assert!(!got.is_empty());
        }
        assert!(TrainConfig::from_toml(&CONFIG.replace("workers = 2", "workers = 7"))
            .unwrap_err()
            .to_string()
            .contains("must not exceed batch_size"));
        assert!(TrainConfig::from_toml(&CONFIG.replace("workers = 2", "shared_views = 9"))
            .unwrap_err()
            .to_string()
            .contains("between 2 and 8"));
        assert!(TrainConfig::from_toml(&CONFIG.replace("workers = 2", "workers = 0"))
            .unwrap_err()
            .to_string()
            .contains("workers must be at least 1"));
    }

    /// The log-probability `policy` gives each episode (its trace's picks, in the order
    /// they were made), scored on the training device as the loss scores it.
    fn episode_log_probs(
        policy: &PolicyNetwork,
        policy_config: &PolicyConfig,
        views: &[Instance],
        rollouts: &[crate::policy::Rollout],
        device: &Device,
    ) -> Vec<f64> {
        let refs: Vec<&Instance> = views.iter().collect();
        let traces: Vec<crate::plan::Trace> = rollouts.iter().map(|r| r.trace.clone()).collect();
        let log_probs =
            crate::model::decode::teacher_log_probs(policy, policy_config, &refs, &traces, TeacherOrder::Trace, device)
                .unwrap();
        log_probs.detach().into_data().try_to_vec::<f32>().unwrap().into_iter().map(f64::from).collect()
    }

    /// One REINFORCE step moves probability towards the episodes that beat their baseline.
    /// With the shared baseline, the step's own sampled episodes change log-probability so
    /// that their advantage-weighted sum rises and the episodes above their instance's mean
    /// gain more than those below it. And one episode alone, given a positive advantage,
    /// becomes more likely, given a negative one less. A flipped sign, or a loss whose
    /// gradient does not reach the policy, fails this.
    #[test]
    fn a_reinforce_step_makes_above_baseline_episodes_more_likely() {
        let views_per = 4;
        let device = Device::flex();
        let (training, inference) = (device.clone().autodiff(), device.clone().without_autodiff());
        // A network whose sampled episodes differ in reward: an untrained one may send
        // every UAV home at once. Seeds are tried in order, so the test is the same every run.
        let (config, state, instances, views, sampled, advantages) = (0..32)
            .find_map(|seed| {
                let text = LEARNABLE
                    .replace("seed = 21", &format!("seed = {seed}"))
                    .replace("BASELINE", "shared")
                    .replace("RATE", "1e-3")
                    .replace("BATCH", "4")
                    .replace("EPOCHS", "1")
                    .replace("validation_instances = 64", "validation_instances = 4");
                let config = TrainConfig::from_toml(&format!("shared_views = {views_per}\n{text}")).unwrap();
                let state = initial(&config, &device);
                let instances = training_batch(&config, 1, 0).unwrap();
                let views: Vec<Instance> =
                    instances.iter().flat_map(|i| (0..views_per).map(move |k| transformed(i, k))).collect();
                let refs: Vec<&Instance> = views.iter().collect();
                let policy_config = config.policy_config().unwrap();
                let sampling = Selection::SampleSeeded(derive_seed(11, 0));
                let sampled =
                    decode(&state.policy, &policy_config, &refs, EnvOptions::default(), sampling, false, &training)
                        .unwrap();
                let rates = completion_rates(&views, sampled.rollouts.iter().map(|r| r.reward));
                let advantages = shared_advantages(&rates, views_per);
                let mixed = advantages.iter().any(|&a| a > 1e-9) && advantages.iter().any(|&a| a < -1e-9);
                mixed.then_some((config, state, instances, views, sampled, advantages))
            })
            .expect("one of 32 seeds gives episodes of different rewards");
        let policy_config = config.policy_config().unwrap();
        let step = BatchStep {
            config: &config,
            policy_config: &policy_config,
            baseline: &state.baseline,
            imitation: false,
            batch_seed: 11,
            training: &training,
            inference: &inference,
        };
        let before = episode_log_probs(&state.policy, &policy_config, &views, &sampled.rollouts, &training);
        let (_, grads, _, means) = step.run(&state.policy, &instances).unwrap();
        let rates = completion_rates(&views, sampled.rollouts.iter().map(|r| r.reward));
        let expected_means: Vec<f64> =
            rates.chunks(views_per).map(|g| g.iter().sum::<f64>() / g.len() as f64).collect();
        assert_eq!(means, expected_means, "the step sampled other episodes than the test replays");
        let TrainState { policy, mut optimizer, .. } = state.clone();
        let policy = optimizer.step(config.learning_rate, policy, grads);
        let after = episode_log_probs(&policy, &policy_config, &views, &sampled.rollouts, &training);
        let change: Vec<f64> = after.iter().zip(&before).map(|(a, b)| a - b).collect();
        let weighted: f64 = advantages.iter().zip(&change).map(|(a, c)| a * c).sum();
        assert!(
            weighted > 0.0,
            "the advantage-weighted log-probability fell: {weighted} (advantages {advantages:?}, changes {change:?})"
        );
        let mean_change = |above: bool| {
            let picked: Vec<f64> = advantages
                .iter()
                .zip(&change)
                .filter(|(a, _)| if above { **a > 1e-9 } else { **a < -1e-9 })
                .map(|(_, c)| *c)
                .collect();
            picked.iter().sum::<f64>() / picked.len() as f64
        };
        assert!(
            mean_change(true) > mean_change(false),
            "above-baseline episodes gained {} and below-baseline ones {}",
            mean_change(true),
            mean_change(false)
        );

        for sign in [1.0, -1.0] {
            let one = &views[..1];
            let single = step.decode(&state.policy, &[&one[0]], Selection::SampleSeeded(5), &training).unwrap();
            let before = episode_log_probs(&state.policy, &policy_config, one, &single.rollouts, &training)[0];
            let loss = reinforce_loss(&[sign], single.log_probs, &training);
            let grads = GradientsParams::from_grads(loss.backward(), &state.policy);
            let TrainState { policy, mut optimizer, .. } = state.clone();
            let policy = optimizer.step(config.learning_rate, policy, grads);
            let after = episode_log_probs(&policy, &policy_config, one, &single.rollouts, &training)[0];
            assert!(
                (after - before) * sign > 0.0,
                "advantage {sign}: the episode's log-probability went from {before} to {after}"
            );
        }
    }

    /// A spec of single values draws exactly the instances it always drew (no draws are
    /// spent on its fields); a spec of ranges and lists gives each batch its own size,
    /// team, layout and base, shared by the batch's instances and within the ranges; bad
    /// ranges and lists are refused with the entry named.
    #[test]
    fn data_specs_draw_a_configuration_per_batch() {
        let fixed = TrainConfig::from_toml(CONFIG).unwrap();
        let batch = training_batch(&fixed, 2, 1).unwrap();
        let stream = derive_seed(fixed.seed, 2 << 32 | 1);
        let expected: Vec<Instance> = (0..batch.len() as u64)
            .map(|i| generate(&GeneratorConfig::new(Structure::Mixed, 10, 2, 1.8), stream, i).unwrap())
            .collect();
        assert_eq!(batch, expected);

        let wide = CONFIG.replace(
            "structure = \"mixed\"\ntasks = 10\nuavs = 2\nrange = 1.8",
            "structure = [\"mixed\", \"long-chain\"]\ntasks = [8, 30]\nuavs = [1, 4]\nrange = [1.0, 2.5]\nlayout = [\"disk\", \"square\", \"clusters\", \"ring\"]\nbase = [\"annulus\", \"anywhere\"]\ndeps = [0.0, 1.0]\ndepth = [2, 6]",
        );
        let config = TrainConfig::from_toml(&wide).unwrap();
        assert_eq!(TrainConfig::from_toml(&config.to_toml()).unwrap(), config, "a wide spec round-trips through TOML");
        let mut sizes = Vec::new();
        let mut names = Vec::new();
        for b in 0..24 {
            let batch = training_batch(&config, 1, b).unwrap();
            let (tasks, uavs) = (batch[0].num_tasks(), batch[0].num_uavs());
            assert!(batch.iter().all(|i| i.num_tasks() == tasks && i.num_uavs() == uavs), "batch {b} mixes sizes");
            assert!((8..=30).contains(&tasks) && (1..=4).contains(&uavs), "batch {b}: T{tasks}U{uavs}");
            let range = batch[0].uavs()[0].range;
            assert!((1.0..=2.5).contains(&range), "batch {b}: range {range}");
            sizes.push((tasks, uavs));
            names.push(batch[0].name().to_string());
        }
        sizes.sort_unstable();
        sizes.dedup();
        assert!(sizes.len() > 10, "24 batches drew only {sizes:?}");
        for word in ["-square", "-clusters", "-ring", "-base-anywhere", "long-chain"] {
            assert!(names.iter().any(|n| n.contains(word)), "no batch drew {word}: {names:?}");
        }
        let validation = validation_set(&config).unwrap();
        let mut validation_sizes: Vec<usize> = validation.iter().map(|i| i.num_tasks()).collect();
        validation_sizes.dedup();
        assert!(validation_sizes.len() > 1, "the validation set draws its instances from the spec too");

        for (bad, says) in [
            ("tasks = [30, 8]", "data[0]: tasks: [30, 8] is not a range"),
            ("layout = []", "data[0]: layout: the list is empty"),
            ("deps = 1.5", "data[0]: deps must lie from 0 to 1"),
            ("depth = 0", "data[0]: depth must be at least 1"),
            ("base = \"moon\"", "unknown base placement"),
        ] {
            let text = if bad.starts_with("tasks") {
                CONFIG.replace("tasks = 10", bad)
            } else {
                CONFIG.replace("range = 1.8", &format!("range = 1.8\n{bad}"))
            };
            let err = TrainConfig::from_toml(&text).unwrap_err().to_string();
            assert!(err.contains(says), "{bad}: {err}");
        }
    }

    /// Records each epoch's validation ATCR; keeps no files.
    struct Recorder(Vec<f64>);

    impl TrainObserver for Recorder {
        fn now(&self) -> f64 {
            0.0
        }
        fn batch_done(&mut self, _: BatchProgress) {}
        fn epoch_done(&mut self, _: &TrainConfig, _: &TrainState, record: &EpochRecord) -> Result<(), TrainError> {
            self.0.push(record.validation_atcr);
            Ok(())
        }
    }

    /// REINFORCE learns: on a small family where the order of the tasks decides how many
    /// get done within the range, a few seeded epochs of either baseline raise the greedy
    /// validation ATCR by a clear margin over the untrained network's on the same set.
    /// (Measured: from 37.3 to 45.9 with the greedy rollout, to 51.7 with the shared
    /// baseline; the greedy heuristic scores about 56 on this family and the search 70.)
    #[test]
    fn reinforce_learns_a_learnable_family_with_either_baseline() {
        for (baseline, rate, batch, epochs) in [("greedy-rollout", "2e-3", "128", "24"), ("shared", "3e-3", "32", "12")]
        {
            let text = LEARNABLE
                .replace("BASELINE", baseline)
                .replace("RATE", rate)
                .replace("BATCH", batch)
                .replace("EPOCHS", epochs);
            let config = TrainConfig::from_toml(&text).unwrap();
            let device = Device::flex();
            let state = initial(&config, &device);
            // The initial state's baseline is the untrained network, validated greedily.
            let untrained =
                100.0 * state.baseline_validation.iter().sum::<f64>() / state.baseline_validation.len() as f64;
            let mut recorder = Recorder(Vec::new());
            train(&config, state, &device, &mut recorder).unwrap();
            let best = recorder.0.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            assert!(
                best >= untrained + LEARNING_MARGIN,
                "{baseline}: validation ATCR {:?} against {untrained:.2} untrained",
                recorder.0
            );
        }
    }

    /// `teacher_scoring = "side-by-side"` gives the imitation loss of scoring round by
    /// round (up to the order of the sums), and is refused without frozen statistics.
    #[test]
    fn imitation_scored_side_by_side_is_imitation_scored_by_rounds() {
        let frozen = CONFIG.replace("[model]", "[model]\nfrozen_decoder_statistics = true");
        let rounds = TrainConfig::from_toml(&frozen).unwrap();
        let side =
            TrainConfig::from_toml(&frozen.replace("workers = 2", "teacher_scoring = \"side-by-side\"")).unwrap();
        assert_eq!(side.teacher_scoring, TeacherScoring::SideBySide);
        let device = Device::flex();
        let state = initial(&rounds, &device);
        let policy_config = rounds.policy_config().unwrap();
        let instances = training_batch(&rounds, 1, 0).unwrap();
        let autodiff = device.clone().autodiff();
        let loss = |config: &TrainConfig| -> f32 {
            imitation_loss(config, &state.policy, &policy_config, &instances, 0, 9, &autodiff).unwrap().0.into_scalar()
        };
        let (a, b) = (loss(&rounds), loss(&side));
        assert!((a - b).abs() <= 1e-5 * a.abs().max(1.0), "{a} against {b}");
        let err = TrainConfig::from_toml(&CONFIG.replace("workers = 2", "teacher_scoring = \"side-by-side\""))
            .unwrap_err()
            .to_string();
        assert!(err.contains("needs [model] frozen_decoder_statistics = true"), "{err}");
    }

    /// The largest distance of any layer's channel weights from equal weights.
    fn channel_spread(policy: &PolicyNetwork) -> f64 {
        let weights = policy.encoder.channel_weights();
        let channels = weights[0].dims()[0] as f64;
        weights
            .into_iter()
            .flat_map(|w| w.into_data().try_to_vec::<f32>().unwrap())
            .map(|w| (f64::from(w) - 1.0 / channels).abs())
            .fold(0.0, f64::max)
    }

    /// The CGA channel weights move when their logits are scaled. On deep chains (every
    /// task an anchor, chains of up to 7 hops), where the successor and predecessor
    /// channels carry what the precedence masks depend on, a small network imitates the
    /// search for a few epochs. With the paper's parametrization the channel weights stay
    /// within a few thousandths of equal weights, because Adam moves a parameter by about
    /// the learning rate per step; with the logits scaled by 100 they leave them. (Measured
    /// with 16 epochs: spreads 0.002 and 0.086; the teacher's imitation loss on unseen
    /// batches was 104.07 with the learned weights and 104.14 with equal ones, see
    /// docs/TRAINING.md.)
    #[test]
    fn the_channel_weights_move_on_deep_chains_when_their_logits_are_scaled() {
        let text = |scale: f64| {
            format!(
                r#"
seed = 3
epochs = 8
imitation_epochs = 8
instances_per_epoch = 256
batch_size = 32
validation_instances = 8
learning_rate = 1e-3
teacher_iterations = 20

[model]
d_model = 32
n_heads = 2
d_ff = 64
n_layers = 1
logit_scale = {scale}

[[data]]
structure = "long-chain"
tasks = 20
uavs = 2
range = 2.0
deps = 1.0
depth = 7
"#
            )
        };
        let device = Device::flex();
        let mut spreads = Vec::new();
        for scale in [1.0, 100.0] {
            let config = TrainConfig::from_toml(&text(scale)).unwrap();
            let state = initial(&config, &device);
            assert!(channel_spread(&state.policy) < 1e-6);
            let state = train(&config, state, &device, &mut Recorder(Vec::new())).unwrap();
            spreads.push(channel_spread(&state.policy));
        }
        assert!(spreads[0] < 0.01, "the paper's logits moved {:.4}", spreads[0]);
        assert!(spreads[1] > 0.05, "the scaled logits moved only {:.4}", spreads[1]);
    }

    /// Started from the policy's own greedy plans, whole or after some of their rounds,
    /// the teacher is never worse than them.
    #[test]
    fn a_teacher_started_from_the_policy_never_trails_the_policy() {
        for (name, start) in [("policy", TeacherStart::Policy), ("policy-prefix", TeacherStart::PolicyPrefix)] {
            let config =
                TrainConfig::from_toml(&CONFIG.replace("workers = 2", &format!("teacher_start = \"{name}\""))).unwrap();
            assert_eq!(config.teacher_start, start);
            let device = Device::flex();
            let state = initial(&config, &device);
            let policy_config = config.policy_config().unwrap();
            let instances = training_batch(&config, 1, 0).unwrap();
            // The policy's greedy plans with batch statistics, as in training.
            let autodiff = device.clone().autodiff();
            let refs: Vec<&Instance> = instances.iter().collect();
            let policy = state.policy.valid().train();
            let decoded =
                decode(&policy, &policy_config, &refs, EnvOptions::default(), Selection::Greedy, false, &autodiff)
                    .unwrap();
            let own = completion_rates(&instances, decoded.rollouts.iter().map(|r| r.reward));
            let (loss, teacher, start) =
                imitation_loss(&config, &policy, &policy_config, &instances, 0, 9, &autodiff).unwrap();
            assert_eq!(start, own, "{name}");
            assert!(teacher.iter().zip(&start).all(|(t, s)| t >= s), "{name}: {teacher:?} against {start:?}");
            let loss: f32 = loss.into_scalar();
            assert!(loss.is_finite() && loss > 0.0, "{name}: loss {loss}");
        }
        let bad = TrainConfig::from_toml(&CONFIG.replace("workers = 2", "teacher_start = \"oracle\""))
            .unwrap_err()
            .to_string();
        assert!(bad.contains("unknown variant `oracle`"), "{bad}");
    }

    /// The two teacher orders score the same teacher plans (the same search, seeded the
    /// same way) and differ only in the loss: the set's probability is above one order's.
    #[test]
    fn imitation_scores_the_teacher_in_the_configured_order() {
        let trace = TrainConfig::from_toml(CONFIG).unwrap();
        assert_eq!(trace.teacher_order, TeacherOrder::Trace);
        let set = TrainConfig::from_toml(&CONFIG.replace("workers = 2", "teacher_order = \"policy\"")).unwrap();
        assert_eq!(set.teacher_order, TeacherOrder::Policy);
        let device = Device::flex();
        let state = initial(&trace, &device);
        let policy_config = trace.policy_config().unwrap();
        let instances = training_batch(&trace, 1, 0).unwrap();
        let autodiff = device.clone().autodiff();
        let (loss_trace, teacher_trace, _) =
            imitation_loss(&trace, &state.policy, &policy_config, &instances, 0, 9, &autodiff).unwrap();
        let (loss_set, teacher_set, _) =
            imitation_loss(&set, &state.policy, &policy_config, &instances, 0, 9, &autodiff).unwrap();
        assert_eq!(teacher_trace, teacher_set);
        let (loss_trace, loss_set): (f32, f32) = (loss_trace.into_scalar(), loss_set.into_scalar());
        assert!(loss_set < loss_trace, "set {loss_set}, trace order {loss_trace}");
        let bad = TrainConfig::from_toml(&CONFIG.replace("workers = 2", "teacher_order = \"random\""))
            .unwrap_err()
            .to_string();
        assert!(bad.contains("unknown variant `random`"), "{bad}");
    }

    /// Weight averaging is off unless asked for, and a decay outside [0, 1) is refused.
    #[test]
    fn weight_averaging_is_configured_with_a_decay_below_one() {
        let plain = TrainConfig::from_toml(CONFIG).unwrap();
        assert!(initial(&plain, &Device::flex()).average.is_none());
        let averaged = TrainConfig::from_toml(&CONFIG.replace("workers = 2", "average_decay = 0.99")).unwrap();
        assert!(initial(&averaged, &Device::flex()).average.is_some());
        for bad in ["1.0", "-0.5"] {
            let error = TrainConfig::from_toml(&CONFIG.replace("workers = 2", &format!("average_decay = {bad}")))
                .unwrap_err()
                .to_string();
            assert!(error.contains("average_decay") && error.contains("below 1"), "{error}");
        }
    }

    /// Shared-baseline advantages are each reward minus its group's mean, so they sum to
    /// zero within every group.
    #[test]
    fn shared_advantages_sum_to_zero_within_each_instance() {
        let rewards = [0.5, 0.7, 0.9, 0.2, 0.2, 0.2, 1.0, 0.0, 0.5];
        let advantages = shared_advantages(&rewards, 3);
        assert_eq!(advantages.len(), rewards.len());
        for group in advantages.chunks(3) {
            assert!(group.iter().sum::<f64>().abs() < 1e-12, "{group:?}");
        }
        assert!((advantages[0] + 0.2).abs() < 1e-12 && (advantages[2] - 0.2).abs() < 1e-12);
        assert!(advantages[3..6].iter().all(|a| a.abs() < 1e-12), "equal rewards have no advantage");
    }
}
