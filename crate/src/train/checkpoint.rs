//! Checkpoints: the config, the state and the optimizer in one file, restored exactly.

use std::collections::BTreeMap;

use burn::prelude::*;
use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};

use crate::model::store::{self};

use super::{frozen_copy, optimizer, EpochRecord, TrainConfig, TrainError, TrainState};

/// The JSON part of a checkpoint.
#[derive(Debug, Serialize, Deserialize)]
pub(super) struct CheckpointHeader {
    pub(super) format: String,
    pub(super) config: TrainConfig,
    pub(super) epoch: usize,
    pub(super) learning_rate: f64,
    pub(super) baseline_validation: Vec<f64>,
    pub(super) history: Vec<EpochRecord>,
    /// Byte lengths of the policy, baseline and optimizer blobs that follow.
    pub(super) lengths: [usize; 3],
    /// The byte length of the weight average's blob, after those, when there is one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) average_length: Option<usize>,
}

pub(super) const CHECKPOINT_FORMAT: &str = "c2t-checkpoint/1";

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

/// The blobs of a checkpoint, in the order [`checkpoint_bytes`] writes them.
struct Blobs<'a> {
    policy: &'a [u8],
    baseline: &'a [u8],
    optimizer: &'a [u8],
    average: Option<&'a [u8]>,
}

/// A checkpoint's header and its blobs, checked against the lengths it records.
fn split(bytes: &[u8]) -> Result<(CheckpointHeader, Blobs<'_>), TrainError> {
    let bad = |what: &str| TrainError::Checkpoint(what.to_string());
    let (length, rest) = bytes.split_at_checked(4).ok_or_else(|| bad("truncated"))?;
    let length = u32::from_le_bytes(length.try_into().expect("four bytes")) as usize;
    let (header, rest) = rest.split_at_checked(length).ok_or_else(|| bad("truncated header"))?;
    let header: CheckpointHeader = serde_json::from_slice(header).map_err(|e| TrainError::Checkpoint(e.to_string()))?;
    if header.format != CHECKPOINT_FORMAT {
        return Err(bad("not a c2t checkpoint"));
    }
    let [a, b, c] = header.lengths;
    if rest.len() != a + b + c + header.average_length.unwrap_or(0) {
        return Err(bad("the blobs do not match their recorded lengths"));
    }
    if header.average_length.is_some() != (header.config.average_decay > 0.0) {
        return Err(bad("the weight average does not match the config's average_decay"));
    }
    let blobs = Blobs {
        policy: &rest[..a],
        baseline: &rest[a..a + b],
        optimizer: &rest[a + b..a + b + c],
        average: header.average_length.map(|_| &rest[a + b + c..]),
    };
    Ok((header, blobs))
}

named! {
    /// A network that a training checkpoint holds, which `c2t train --export` writes out as
    /// a model file.
    pub enum CheckpointNetwork as "checkpoint network" {
        /// The policy as training left it after the checkpoint's epoch, whether or not the
        /// t-test accepted it, with the BatchNorm statistics of training.
        Policy = "policy",
        /// The baseline: the last policy the t-test accepted, calibrated (what the run's
        /// `model.c2t` holds, without its metadata).
        Baseline = "baseline",
        /// The running average of the policy's weights and BatchNorm statistics
        /// (`average_decay`), before the epoch's calibration.
        Average = "average",
    }
}

/// One network of a checkpoint ([`checkpoint_bytes`]) as a model file, and the epoch after
/// which it was saved. A run without `average_decay` holds no average, which is an error.
pub fn checkpoint_model(bytes: &[u8], network: CheckpointNetwork) -> Result<(usize, Vec<u8>), TrainError> {
    let (header, blobs) = split(bytes)?;
    let blob = match (network, blobs.average) {
        (CheckpointNetwork::Policy, _) => blobs.policy,
        (CheckpointNetwork::Baseline, _) => blobs.baseline,
        (CheckpointNetwork::Average, Some(average)) => average,
        (CheckpointNetwork::Average, None) => {
            return Err(TrainError::Checkpoint(
                "the run keeps no weight average (its config's average_decay is 0)".to_string(),
            ))
        }
    };
    Ok((header.epoch, blob.to_vec()))
}

/// Restores a training state (and its config) from [`checkpoint_bytes`].
pub fn restore(bytes: &[u8], device: &Device) -> Result<(TrainConfig, TrainState), TrainError> {
    let (header, blobs) = split(bytes)?;
    let training = device.clone().autodiff();
    let (_, policy) = store::from_bytes(blobs.policy, &training)?;
    let (_, baseline) = store::from_bytes(blobs.baseline, &device.clone().without_autodiff())?;
    let optimizer = optimizer(&header.config)
        .from_bytes(Bytes::from_bytes_vec(blobs.optimizer.to_vec()))
        .map_err(|e| TrainError::Checkpoint(e.to_string()))?;
    let inference = device.clone().without_autodiff();
    let average =
        blobs.average.map(|average| store::from_bytes(average, &inference)).transpose()?.map(|(_, network)| network);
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
