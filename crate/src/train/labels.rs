//! A labelled set: instances of a data mix, each solved once by the search, for imitation
//! from a large fixed set (as LEHD and BQ-NCO train) instead of a teacher searched anew in
//! every batch.
//!
//! The set stores seeds and plans, not instances. Its header holds the data mix, the seed
//! and the batch size it was drawn with; label batch `b` holds the instances of
//! [`LabelHeader::batch`], each with the search's plan from the greedy heuristic's
//! (`iterations` iterations, seeded per instance). As text it is JSON lines: the header,
//! then one [`Label`] per instance, batch by batch, so that a labelling run can append
//! batch after batch and resume after the last complete one.

use serde::{Deserialize, Serialize};

use crate::instance::Instance;
use crate::mdp::EnvOptions;
use crate::model::decode::DecodeError;
use crate::plan::Plan;
use crate::policy::{rollout, GreedyPolicy};
use crate::rng::derive_seed;
use crate::search::{improve, SearchOptions};

use super::{training_batch, DataSpec, TrainConfig, TrainError};

/// The epoch number whose batch streams are the labelled set's: no run reaches it, and the
/// calibration batches use the one after it.
const LABEL_EPOCH: usize = u32::MAX as usize - 1;

/// What a labelled set was drawn and solved with: its first line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelHeader {
    /// The seed the instances are drawn with.
    pub seed: u64,
    /// Instances per label batch; every instance of a batch shares the batch's draw of the
    /// data mix, as in training.
    pub batch_size: usize,
    /// Search iterations per plan.
    pub iterations: usize,
    /// The data mix the instances are drawn from.
    pub data: Vec<DataSpec>,
}

/// One labelled instance: where it lies in the set, the search's plan and the two
/// completion rates that say how good a teacher it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Label {
    pub batch: usize,
    pub index: usize,
    /// The search's plan: one route of task ids per UAV.
    pub routes: Vec<Vec<usize>>,
    /// The plan's completion rate, from 0 to 1.
    pub teacher: f64,
    /// The greedy heuristic's completion rate on the instance, from 0 to 1.
    pub heuristic: f64,
}

/// What is wrong with a labelled set's text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LabelError {
    #[error("the labelled set is empty: its first line must be the header")]
    Empty,
    #[error("line {line}: {message}")]
    Line { line: usize, message: String },
}

/// A labelled set: the header and its complete batches.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelSet {
    pub header: LabelHeader,
    /// The labels of each complete batch, in batch order.
    pub batches: Vec<Vec<Label>>,
}

/// The result of reading a labelled set's text: the set, and the length in bytes of the
/// text its complete batches take (what a labelling run keeps when it resumes; anything
/// after is an interrupted batch).
#[derive(Debug, Clone, PartialEq)]
pub struct ReadLabels {
    pub set: LabelSet,
    pub complete_len: usize,
}

impl LabelHeader {
    /// The header of a set drawn from a training config's data mix, batch size and seed.
    pub fn for_config(config: &TrainConfig, iterations: usize) -> Self {
        LabelHeader { seed: config.seed, batch_size: config.batch_size, iterations, data: config.data.clone() }
    }

    /// The config the set's instances are drawn as training batches of.
    fn draw_config(&self) -> TrainConfig {
        TrainConfig {
            seed: self.seed,
            batch_size: self.batch_size,
            instances_per_epoch: usize::MAX,
            data: self.data.clone(),
            ..TrainConfig::default()
        }
    }

    /// Checks the header as a training config checks its data mix.
    pub fn check(&self) -> Result<(), TrainError> {
        if self.batch_size == 0 {
            return Err(TrainError::Config("labels: batch_size must be at least 1".into()));
        }
        self.draw_config().generators().map(|_| ())
    }

    /// The instances of label batch `batch`.
    pub fn batch(&self, batch: usize) -> Result<Vec<Instance>, TrainError> {
        training_batch(&self.draw_config(), LABEL_EPOCH, batch)
    }

    /// Solves label batch `batch`: the search from the greedy heuristic's plan, seeded per
    /// instance, on up to `threads` threads (the labels do not depend on how many).
    pub fn label_batch(&self, batch: usize, threads: usize) -> Result<Vec<Label>, TrainError> {
        let instances = self.batch(batch)?;
        let solve = |index: usize, instance: &Instance| -> Result<Label, TrainError> {
            let options = EnvOptions::default();
            let start = rollout(instance, options, &mut GreedyPolicy).map_err(DecodeError::from)?;
            let seed = derive_seed(self.seed, (batch as u64) << 32 | index as u64);
            let search = SearchOptions { iterations: self.iterations, seed, ..Default::default() };
            let plan = improve(instance, &start.plan, &search, &mut |_| true);
            let report = crate::validate::validate(instance, &plan);
            if !report.is_valid() {
                return Err(TrainError::Worker(format!("the search returned an invalid plan for {}", instance.name())));
            }
            let total = instance.total_reward();
            let rate = |reward: f64| if total > 0.0 { reward / total } else { 0.0 };
            Ok(Label {
                batch,
                index,
                routes: plan.routes,
                teacher: rate(report.metrics.reward),
                heuristic: rate(start.reward),
            })
        };
        let share = instances.len().div_ceil(threads.max(1)).max(1);
        let parts: Vec<Result<Vec<Label>, TrainError>> = std::thread::scope(|scope| {
            let handles: Vec<_> = instances
                .chunks(share)
                .enumerate()
                .map(|(c, part)| {
                    let solve = &solve;
                    scope.spawn(move || {
                        part.iter().enumerate().map(|(i, instance)| solve(c * share + i, instance)).collect()
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|_| Err(TrainError::Worker("a labelling thread panicked".into()))))
                .collect()
        });
        let mut labels = Vec::with_capacity(instances.len());
        for part in parts {
            labels.extend(part?);
        }
        Ok(labels)
    }

    /// The header's line of the set's text, with its newline.
    pub fn to_line(&self) -> String {
        serde_json::to_string(self).expect("a label header serializes") + "\n"
    }
}

impl Label {
    /// The label's line of the set's text, with its newline.
    pub fn to_line(&self) -> String {
        serde_json::to_string(self).expect("a label serializes") + "\n"
    }

    /// The plan for `instance`.
    pub fn plan(&self, instance: &Instance) -> Plan {
        Plan { instance: instance.name().to_string(), routes: self.routes.clone() }
    }
}

impl LabelSet {
    /// Reads a labelled set's text. Complete batches are kept; a last batch cut short (or a
    /// last line cut off) by an interrupted labelling run is left out. A label out of
    /// order, or a line that is not a label, is an error that names its line.
    pub fn read(text: &str) -> Result<ReadLabels, LabelError> {
        let mut lines = text.split_inclusive('\n');
        let first = lines.next().ok_or(LabelError::Empty)?;
        let header: LabelHeader = serde_json::from_str(first)
            .map_err(|e| LabelError::Line { line: 1, message: format!("not a labelled set's header ({e})") })?;
        if header.batch_size == 0 {
            return Err(LabelError::Line { line: 1, message: "batch_size must be at least 1".into() });
        }
        let mut batches = Vec::new();
        let mut current: Vec<Label> = Vec::new();
        let mut offset = first.len();
        let mut complete_len = offset;
        for (n, line) in lines.enumerate() {
            let number = n + 2;
            offset += line.len();
            if !line.ends_with('\n') {
                // The last line of an interrupted run: left out with its batch.
                break;
            }
            let label: Label = serde_json::from_str(line)
                .map_err(|e| LabelError::Line { line: number, message: format!("not a label ({e})") })?;
            let expected = (batches.len(), current.len());
            if (label.batch, label.index) != expected {
                return Err(LabelError::Line {
                    line: number,
                    message: format!(
                        "label of batch {} instance {} where batch {} instance {} was due",
                        label.batch, label.index, expected.0, expected.1
                    ),
                });
            }
            current.push(label);
            if current.len() == header.batch_size {
                batches.push(std::mem::take(&mut current));
                complete_len = offset;
            }
        }
        Ok(ReadLabels { set: LabelSet { header, batches }, complete_len })
    }

    /// How many batches its first `instances` instances fill, which must be whole batches it
    /// holds.
    pub fn batches_of(&self, instances: usize) -> Result<usize, String> {
        let size = self.header.batch_size;
        if instances == 0 || !instances.is_multiple_of(size) || instances > self.len() {
            return Err(format!(
                "{instances} instances are not whole batches of {size} that the set holds (it holds {} complete \
                 batches, {} instances)",
                self.batches.len(),
                self.len()
            ));
        }
        Ok(instances / size)
    }

    /// The set of its first `instances` instances, which must be whole batches it holds.
    pub fn first(mut self, instances: usize) -> Result<LabelSet, String> {
        let batches = self.batches_of(instances)?;
        self.batches.truncate(batches);
        Ok(self)
    }

    /// Labelled instances.
    pub fn len(&self) -> usize {
        self.batches.len() * self.header.batch_size
    }

    pub fn is_empty(&self) -> bool {
        self.batches.is_empty()
    }

    /// The mean completion rates of the teacher's plans and of the greedy heuristic's, in
    /// percent.
    pub fn mean_rates(&self) -> (f64, f64) {
        let n = self.len().max(1) as f64;
        let sum = |f: fn(&Label) -> f64| 100.0 * self.batches.iter().flatten().map(f).sum::<f64>() / n;
        (sum(|l| l.teacher), sum(|l| l.heuristic))
    }

    /// The label batch that batch `batch` of epoch `epoch` (from 1) imitates, of the set's
    /// first `count` batches: the epochs' batches walk them pass after pass, each pass in an
    /// order of its own drawn from `seed`, so that every batch is used once per pass.
    pub fn batch_for(count: usize, seed: u64, batches_per_epoch: usize, epoch: usize, batch: usize) -> usize {
        let position = (epoch.saturating_sub(1) * batches_per_epoch + batch) as u64;
        let pass = position / count as u64;
        let mut order: Vec<usize> = (0..count).collect();
        crate::rng::Rng::seed_from(derive_seed(seed, pass | 1 << 62)).shuffle(&mut order);
        order[(position % count as u64) as usize]
    }
}
