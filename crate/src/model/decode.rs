//! Joint allocation with the network (section IV.B.c), round by round.
//!
//! The environment is the core's f64 MDP, one [`Env`] per instance of the batch: its masks
//! go to the device once per round, the network scores every (UAV, node) pair, the whole
//! joint action is picked on the device pair by pair (masking the chosen UAV, and the
//! chosen task unless it is the base), and the chosen pairs come back once per round to be
//! applied by the MDP. So the tensors never decide feasibility in f32: every plan is the
//! core's and passes the validator by construction, and a batch leaves the device once
//! per round.
//!
//! [`decode_on_device`] keeps the environment on the device instead
//! ([`super::tensor_env::TensorEnv`]): a round reads back only whether every episode is
//! over, and the picks of all rounds come back once at the end to be replayed through the
//! core's MDP, which checks every pair, so its plans are the core's as well.
//!
//! Decoding is `async` because WebGPU in the browser can read a tensor back only
//! asynchronously; each round's reads (the chosen pairs, and what is inspected) are
//! gathered into one tensor and read once. Native callers use the blocking wrappers
//! ([`decode`], [`plan`]), which drive the same future to completion.

use burn::prelude::*;
use burn::tensor::activation::{log_softmax, softmax};
use burn::tensor::Distribution;
use glam::DVec2;
use serde::{Deserialize, Serialize};

use super::attention::MASKED;
use super::decoder::{EncodedNodes, RoundInputs};
use super::encoder::LayerInspection;
use super::features::{node_inputs, round_data, RoundData};
use super::tensor_env::TensorEnv;
use super::{PolicyConfig, PolicyNetwork};
use crate::instance::{Instance, Task};
use crate::mdp::{Env, EnvOptions, Infeasible, MdpError};
use crate::plan::Trace;
use crate::policy::Rollout;
use crate::rng::Rng;
use crate::validate::validate;

/// How each pair of the joint action is picked from the masked distribution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Selection {
    /// The most probable pair.
    Greedy,
    /// A pair drawn from the distribution (Gumbel-max on the device, seeded through the
    /// device's generator).
    Sample,
    /// A pair drawn from the distribution with Gumbel noise from the core's portable
    /// generator seeded here: the same draws on every backend and platform, and no
    /// device-wide generator shared between threads (data-parallel training samples on
    /// several threads at once).
    SampleSeeded(u64),
}

/// Why decoding failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error(transparent)]
    Mdp(#[from] MdpError),
    #[error("nothing to decode: the batch is empty")]
    EmptyBatch,
    #[error("reading the chosen pairs back from the device failed: {0}")]
    Read(String),
    #[error("the device's environment and the core's MDP disagree on when episode {0} ends")]
    Disagreement(usize),
    #[error(
        "rounds cannot be scored side by side: the decoder normalizes each round with that round's batch \
         statistics (freeze them with [model] frozen_decoder_statistics = true)"
    )]
    RoundsDependent,
}

/// The outcome of decoding a batch.
#[derive(Debug, Clone)]
pub struct Decoded {
    /// One episode per instance, in batch order.
    pub rollouts: Vec<Rollout>,
    /// The log-probability of each episode's whole sequence of picks, `[batch]` (tracked by
    /// autodiff on an autodiff device).
    pub log_probs: Tensor<1>,
    /// What the network did on the batch's first instance, when asked for.
    pub inspection: Option<Inspection>,
}

/// The inspection of one decoded instance: what a user looks at to see why the model did
/// what it did.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Inspection {
    /// Names of the CGA channels, in order (`succ-1`, `pred-1`, ...).
    pub channels: Vec<String>,
    /// One entry per encoder layer (of the last encoding, under partial observability).
    pub layers: Vec<LayerView>,
    /// One entry per round.
    pub rounds: Vec<RoundView>,
}

/// One encoder layer's inspection.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LayerView {
    /// `softmax(alpha)`, one weight per channel (empty without CGA).
    pub channel_weights: Vec<f32>,
    /// `softmax(beta)` as `[mha, cga]` (empty without CGA).
    pub mix: Vec<f32>,
    /// `message_norms[c][j]`: the norm of channel `c`'s message at node `j`.
    pub message_norms: Vec<Vec<f32>>,
    /// `attention[h][i][j]`: how much node `i` attends to node `j` in head `h`.
    pub attention: Vec<Vec<Vec<f32>>>,
}

/// One round's inspection.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RoundView {
    /// `history_attention[u][j]`: UAV `u`'s PHA weight on node `j` of its history (empty
    /// without PHA).
    pub history_attention: Vec<Vec<f32>>,
    /// The pairs of the joint action, in the order they were picked.
    pub picks: Vec<PickView>,
}

/// One pick of a joint action.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PickView {
    pub uav: usize,
    pub node: usize,
    /// `probabilities[u][j]`: the probability the policy gave the pair `(u, j)`.
    pub probabilities: Vec<Vec<f32>>,
}

/// Decodes a batch of instances with the network, blocking until done. Not for a
/// browser's WebGPU device, whose reads complete only when the page's event loop runs:
/// use [`decode_async`] there.
pub fn decode(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instances: &[&Instance],
    env_options: EnvOptions,
    selection: Selection,
    inspect: bool,
    device: &Device,
) -> Result<Decoded, DecodeError> {
    block_on(decode_async(network, config, instances, env_options, selection, inspect, device))
}

/// Decodes a batch of instances with the network.
pub async fn decode_async(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instances: &[&Instance],
    env_options: EnvOptions,
    selection: Selection,
    inspect: bool,
    device: &Device,
) -> Result<Decoded, DecodeError> {
    decode_with(network, config, instances, env_options, Picker::Policy(selection), inspect, device, &mut || ()).await
}

/// Decodes a batch like [`decode`] without inspection, calling `after_round` once after
/// each round's forward pass: BatchNorm calibration reads the decoder's per-round batch
/// statistics there.
pub(crate) fn decode_observed(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instances: &[&Instance],
    selection: Selection,
    device: &Device,
    after_round: &mut dyn FnMut(),
) -> Result<Decoded, DecodeError> {
    block_on(decode_with(
        network,
        config,
        instances,
        EnvOptions::default(),
        Picker::Policy(selection),
        false,
        device,
        after_round,
    ))
}

/// Decodes a batch with the environment on the device ([`TensorEnv`]) instead of the
/// core's MDP, blocking until done; see [`decode_on_device_async`].
pub fn decode_on_device(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instances: &[&Instance],
    selection: Selection,
    device: &Device,
) -> Result<Decoded, DecodeError> {
    block_on(decode_on_device_async(network, config, instances, selection, device))
}

/// Decodes a batch with the environment on the device: every round's masks, histories
/// and UAV states come from [`TensorEnv`], so the only read of a round is whether every
/// episode is over (one flag per instance). The picks of all rounds come back in one read
/// at the end and are replayed through the core's MDP, which checks every pair, so every
/// plan is the core's and passes the validator. Full information, no inspection; the
/// log-probabilities are tracked by autodiff on an autodiff device, as [`decode`]'s are.
pub async fn decode_on_device_async(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instances: &[&Instance],
    selection: Selection,
    device: &Device,
) -> Result<Decoded, DecodeError> {
    let (batch, nodes, uavs) = batch_shape(instances)?;
    let (encoded, _) = network.encode(&node_inputs(instances, None, config.channel_hops(), nodes, device));
    let mut env = TensorEnv::new(instances, nodes, uavs, device);
    let mut log_probs = Tensor::<1>::zeros([batch], device);
    let mut picks = Vec::new();
    let limit = instances.iter().map(|i| i.num_tasks()).max().unwrap_or(0) + 2;
    let mut noise = None;
    loop {
        if picks.len() >= limit {
            return Err(MdpError::Runaway(limit).into());
        }
        let feasible = env.mask();
        let round = picks.len() + 1;
        let inputs = RoundInputs {
            uav_state: env.uav_state(),
            feasible: feasible.clone(),
            history: env.history(),
            uav_padding: env.uav_padding(),
            round,
        };
        let outputs = network.round(&encoded, inputs);
        let picked = allocate(outputs.logits, feasible, selection, None, &mut noise, false);
        log_probs = log_probs.add(picked.log_prob);
        env.step(assignment(picked.choices.clone(), uavs, nodes));
        picks.push(picked.choices);
        let mut reads = Reads::default();
        reads.push(env.done().float());
        if reads.read().await?[0].iter().all(|&done| done > 0.5) {
            break;
        }
    }
    let rounds = picks.len();
    let mut reads = Reads::default();
    reads.push(Tensor::cat(picks, 1).float());
    let values = reads.read().await?.remove(0);
    let mut envs: Vec<Env<'_>> = instances.iter().map(|i| Env::new(i, EnvOptions::default())).collect();
    for round in 0..rounds {
        for (b, env) in envs.iter_mut().enumerate() {
            let at = b * rounds * uavs + round * uavs;
            let choices: Vec<i64> = values[at..at + uavs].iter().map(|&choice| choice as i64).collect();
            if env.is_done() {
                if choices.iter().any(|&choice| choice >= 0) {
                    return Err(DecodeError::Disagreement(b));
                }
                continue;
            }
            apply_picks(env, &choices, nodes)?;
        }
    }
    if let Some(b) = envs.iter().position(|env| !env.is_done()) {
        return Err(DecodeError::Disagreement(b));
    }
    let rollouts = envs.iter().map(Rollout::of).collect();
    Ok(Decoded { rollouts, log_probs, inspection: None })
}

/// Applies one round's picks (flat `u * nodes + j` indices in pick order, `-1` for none)
/// to an episode as its joint action; the MDP checks every pair.
fn apply_picks(env: &mut Env<'_>, choices: &[i64], nodes: usize) -> Result<(), DecodeError> {
    let mut action = env.begin_joint_action();
    for &choice in choices {
        if choice >= 0 {
            let choice = choice as usize;
            action.assign(choice / nodes, choice % nodes)?;
        }
    }
    env.step(&action)?;
    Ok(())
}

/// The batch size and the node and UAV counts a batch is padded to; an empty batch is an
/// error.
pub(super) fn batch_shape(instances: &[&Instance]) -> Result<(usize, usize, usize), DecodeError> {
    if instances.is_empty() {
        return Err(DecodeError::EmptyBatch);
    }
    let nodes = instances.iter().map(|i| i.num_nodes()).max().unwrap_or(1);
    let uavs = instances.iter().map(|i| i.num_uavs()).max().unwrap_or(1);
    Ok((instances.len(), nodes, uavs))
}

/// A joint action's picks (`[batch, uavs]` flat `u * nodes + j` indices in pick order,
/// `-1` for none) as each UAV's node, `[batch, uavs]`, `-1` for a UAV given nothing.
fn assignment(choices: Tensor<2, Int>, uavs: usize, nodes: usize) -> Tensor<2, Int> {
    let [batch, picks] = choices.dims();
    let device = choices.device();
    let mut assignment = Tensor::<2, Int>::full([batch, uavs], -1, &device);
    for k in 0..picks {
        let choice = choices.clone().slice([0..batch, k..k + 1]).reshape([batch]);
        let picked = choice.clone().greater_equal_elem(0).reshape([batch, 1]).repeat_dim(1, uavs);
        let at = choice.clamp_min(0);
        let uav = one_hot(at.clone().div_scalar(nodes as i64), uavs).bool_and(picked);
        let node = at.remainder_scalar(nodes as i64).reshape([batch, 1]).repeat_dim(1, uavs);
        assignment = assignment.mask_where(uav, node);
    }
    assignment
}

/// How the pairs of a teacher's round are put in order when its plan is scored.
///
/// A joint action is a set of pairs, but the decoder picks it pair by pair, so scoring a
/// teacher's round means choosing an order for its pairs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TeacherOrder {
    /// The order of the trace's rounds: UAV order for a plan replayed by
    /// [`replay`](crate::mdp::replay). The network must then also learn which UAV picks
    /// first, which nothing in its inputs says, so part of the loss can never be learnt
    /// and its gradient spreads the first pick's probability over the UAVs.
    #[default]
    Trace,
    /// The network's own order: each pick scores the probability of picking any of the
    /// round's teacher pairs not yet picked, and the most probable of them is the pick.
    /// The score is then that of the set, and greedy decoding of a network that puts its
    /// mass on the teacher's pairs reproduces the teacher's joint action.
    Policy,
}

/// The log-probability the network gives to each teacher's picks (a trace's rounds, each
/// round's pairs in the given order), for imitation: `[batch]`, tracked by autodiff on an
/// autodiff device. A plan becomes a teacher through [`replay`](crate::mdp::replay),
/// which lists each round's pairs in UAV order. A teacher that breaks a rule of the MDP is
/// an error.
pub fn teacher_log_probs(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instances: &[&Instance],
    teachers: &[Trace],
    order: TeacherOrder,
    device: &Device,
) -> Result<Tensor<1>, DecodeError> {
    teacher_log_probs_after(network, config, instances, teachers, &vec![0; teachers.len()], order, device)
}

/// As [`teacher_log_probs`], but the first `unscored[b]` rounds of teacher `b` are only
/// replayed, not scored: the rounds someone else played before the teacher took over the
/// episode. The network still sees them, as the history it decodes the teacher's rounds in.
pub fn teacher_log_probs_after(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instances: &[&Instance],
    teachers: &[Trace],
    unscored: &[usize],
    order: TeacherOrder,
    device: &Device,
) -> Result<Tensor<1>, DecodeError> {
    let rounds = teacher_rounds(teachers);
    let picker = Picker::Teacher(&rounds, unscored, order);
    let decoded =
        block_on(decode_with(network, config, instances, EnvOptions::default(), picker, false, device, &mut || ()))?;
    Ok(decoded.log_probs)
}

/// Each teacher's rounds as their `(uav, node)` pairs, in the order the trace lists them.
fn teacher_rounds(teachers: &[Trace]) -> Vec<Vec<Vec<(usize, usize)>>> {
    teachers.iter().map(|trace| trace.rounds.iter().map(|r| r.assignments.clone()).collect()).collect()
}

/// As [`teacher_log_probs_after`], with the rounds scored side by side (see
/// [`teacher_scores_at_once`]) rather than one after the other. Only for a decoder whose
/// rounds are independent ([`super::decoder::Decoder::rounds_are_independent`]); otherwise
/// an error. On this project's CPU backend it is no faster than scoring round by round and
/// takes more memory (docs/BENCHMARKS.md); it is for devices where fewer, larger operations
/// pay.
pub fn teacher_log_probs_side_by_side(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instances: &[&Instance],
    teachers: &[Trace],
    unscored: &[usize],
    order: TeacherOrder,
    device: &Device,
) -> Result<Tensor<1>, DecodeError> {
    if !network.decoder.rounds_are_independent(device) {
        return Err(DecodeError::RoundsDependent);
    }
    let rounds = teacher_rounds(teachers);
    teacher_scores_at_once(network, config, instances, &rounds, unscored, order, ROUNDS_AT_ONCE_ELEMENTS, device)
}

/// How imitation scores a teacher's rounds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TeacherScoring {
    /// One round after the other, as decoding runs ([`teacher_log_probs_after`]).
    #[default]
    Rounds,
    /// Chunks of rounds in one pass of the decoder ([`teacher_log_probs_side_by_side`]);
    /// needs the decoder's statistics frozen.
    SideBySide,
}

/// Elements (batch × UAVs × nodes × width) of the largest tensor one side-by-side pass of
/// [`teacher_scores_at_once`] makes, the max-pool's candidates: rounds are taken in chunks
/// that stay below it, about 128 MB of `f32`.
const ROUNDS_AT_ONCE_ELEMENTS: usize = 1 << 25;

/// Scores teachers' rounds side by side instead of one after the other. A teacher's picks
/// are known, so every round's inputs (UAV states, masks, histories) are read off the core's
/// MDP replaying them before the network runs; the encoder runs once, and the decoder and
/// the pair-by-pair picking run on chunks of rounds at once, each instance repeated once
/// per round of the chunk. Only for a decoder whose rounds are independent
/// ([`super::decoder::Decoder::rounds_are_independent`]): otherwise each round's batch
/// statistics would be those of the chunk. The scores are those of [`decode_with`] with
/// the teacher's picks, up to the order of the sums. `chunk_elements` bounds a chunk as
/// [`ROUNDS_AT_ONCE_ELEMENTS`] does (a chunk holds at least one round).
#[allow(clippy::too_many_arguments)]
fn teacher_scores_at_once(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instances: &[&Instance],
    teacher: &[Vec<Vec<(usize, usize)>>],
    unscored: &[usize],
    order: TeacherOrder,
    chunk_elements: usize,
    device: &Device,
) -> Result<Tensor<1>, DecodeError> {
    let (batch, nodes, uavs) = batch_shape(instances)?;
    let (encoded, _) = network.encode(&node_inputs(instances, None, config.channel_hops(), nodes, device));
    // Replay every teacher through the core's MDP, keeping each round's inputs and picks.
    let mut envs: Vec<Env<'_>> = instances.iter().map(|i| Env::new(i, EnvOptions::default())).collect();
    let limit = instances.iter().map(|i| i.num_tasks()).max().unwrap_or(0) + 2;
    let mut played = Vec::new();
    while !envs.iter().all(Env::is_done) {
        let round = played.len() + 1;
        if round > limit {
            return Err(MdpError::Runaway(limit).into());
        }
        let data = round_data(&envs, uavs, nodes);
        let choices = teacher_choices(teacher, &envs, round, uavs, nodes)?;
        let scored: Vec<bool> = (0..batch).map(|b| round > unscored.get(b).copied().unwrap_or(0)).collect();
        for (b, env) in envs.iter_mut().enumerate() {
            if !env.is_done() {
                apply_picks(env, &choices[b * uavs..(b + 1) * uavs], nodes)?;
            }
        }
        played.push((data, choices, scored));
    }
    let width = network.decoder.d_model();
    let chunk = (chunk_elements / (batch * uavs * nodes * width)).clamp(1, played.len().max(1));
    let mut log_probs = Tensor::<1>::zeros([batch], device);
    for rounds in played.chunks(chunk) {
        let k = rounds.len();
        // Element b * k + r of the side-by-side batch is instance b at the chunk's round r.
        let mut uav_state = Vec::with_capacity(batch * k * uavs * 3);
        let mut feasible = Vec::with_capacity(batch * k * uavs * nodes);
        let mut history = Vec::with_capacity(batch * k * uavs * nodes);
        let mut uav_padding = Vec::with_capacity(batch * k * uavs);
        let mut choices = Vec::with_capacity(batch * k * uavs);
        let mut replayed = Vec::with_capacity(batch * k);
        for b in 0..batch {
            for (data, picks, scored) in rounds {
                uav_state.extend_from_slice(&data.uav_state[b * uavs * 3..(b + 1) * uavs * 3]);
                feasible.extend_from_slice(&data.feasible[b * uavs * nodes..(b + 1) * uavs * nodes]);
                history.extend_from_slice(&data.history[b * uavs * nodes..(b + 1) * uavs * nodes]);
                uav_padding.extend_from_slice(&data.uav_padding[b * uavs..(b + 1) * uavs]);
                choices.extend_from_slice(&picks[b * uavs..(b + 1) * uavs]);
                replayed.push(!scored[b]);
            }
        }
        let side_by_side = RoundData { uav_state, feasible, history, uav_padding };
        let inputs = side_by_side.to_tensors(1, batch * k, uavs, nodes, device);
        let feasible = inputs.feasible.clone();
        let outputs = network.round(&encoded.repeat_each(k), inputs);
        let forced = Forced::new(&choices, order, [batch * k, uavs, nodes], device);
        let picked = allocate(outputs.logits, feasible, Selection::Greedy, Some(forced), &mut None, false);
        // Filled rather than multiplied by zero, as in decode_with.
        let replayed = Tensor::<1, Bool>::from_data(TensorData::new(replayed, [batch * k]), device);
        log_probs =
            log_probs.add(picked.log_prob.mask_fill(replayed, 0.0).reshape([batch, k]).sum_dim(1).reshape([batch]));
    }
    Ok(log_probs)
}

/// How the pairs of each round are chosen.
#[derive(Clone, Copy)]
enum Picker<'a> {
    /// By the network, greedily or by sampling.
    Policy(Selection),
    /// As the teacher did: `teacher[b][r]` holds round `r + 1`'s `(uav, node)` pairs of
    /// instance `b`, scored in the given order from round `unscored[b] + 1` on.
    Teacher(&'a [Vec<Vec<(usize, usize)>>], &'a [usize], TeacherOrder),
}

/// The teacher's flat picks of a round, `[batch * uavs]`, `-1` where nothing is picked.
/// A pair naming a UAV or node the instance lacks is an error here, before its flat
/// index could be mistaken for another UAV's pair.
fn teacher_choices(
    teacher: &[Vec<Vec<(usize, usize)>>],
    envs: &[Env<'_>],
    round: usize,
    uavs: usize,
    nodes: usize,
) -> Result<Vec<i64>, MdpError> {
    let mut choices = vec![-1i64; envs.len() * uavs];
    for (b, env) in envs.iter().enumerate() {
        if env.is_done() {
            continue;
        }
        let pairs = teacher[b].get(round - 1).map(Vec::as_slice).unwrap_or_default();
        for (k, &(u, j)) in pairs.iter().enumerate().take(uavs) {
            let reason = if u >= env.instance().num_uavs() {
                Some(Infeasible::NoSuchUav { uav: u })
            } else if j >= env.instance().num_nodes() {
                Some(Infeasible::NoSuchNode { node: j })
            } else {
                None
            };
            if let Some(reason) = reason {
                return Err(MdpError::Infeasible { round, reason });
            }
            choices[b * uavs + k] = (u * nodes + j) as i64;
        }
    }
    Ok(choices)
}

// Eight arguments: the decoder value the codebase issue asks for would carry most of them.
#[allow(clippy::too_many_arguments)]
async fn decode_with(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instances: &[&Instance],
    env_options: EnvOptions,
    picker: Picker<'_>,
    inspect: bool,
    device: &Device,
    after_round: &mut dyn FnMut(),
) -> Result<Decoded, DecodeError> {
    let (batch, nodes, uavs) = batch_shape(instances)?;
    let mut envs: Vec<Env<'_>> = instances.iter().map(|i| Env::new(i, env_options)).collect();
    let partial = env_options.perception_radius.is_some();
    let hops = config.channel_hops();

    let encode = |envs: &[Env<'_>]| {
        let visible: Option<Vec<Vec<bool>>> = partial.then(|| envs.iter().map(|e| e.state().known.clone()).collect());
        network.encode(&node_inputs(instances, visible.as_deref(), hops, nodes, device))
    };
    let (mut encoded, mut layers) = encode(&envs);
    let mut known_count: usize = envs.iter().map(known_tasks).sum();
    let mut log_probs = Tensor::<1>::zeros([batch], device);
    let mut rounds = Vec::new();
    // Every round completes a task or sends a UAV home, so no episode outlasts this.
    let limit = instances.iter().map(|i| i.num_tasks()).max().unwrap_or(0) + 2;
    let mut round = 0;
    // The generator of `Selection::SampleSeeded`, created at its first draw and carried
    // from round to round.
    let mut noise = None;

    while !envs.iter().all(Env::is_done) {
        round += 1;
        if round > limit {
            return Err(MdpError::Runaway(limit).into());
        }
        // Under partial observability the policy sees only known tasks: encode again
        // whenever the team has learnt of new ones.
        let known_now: usize = envs.iter().map(known_tasks).sum();
        if partial && known_now != known_count {
            (encoded, layers) = encode(&envs);
            known_count = known_now;
        }
        let data = round_data(&envs, uavs, nodes);
        let inputs = data.to_tensors(round, batch, uavs, nodes, device);
        let feasible = inputs.feasible.clone();
        let outputs = network.round(&encoded, inputs);
        after_round();
        let (selection, forced, replayed) = match picker {
            Picker::Policy(selection) => (selection, None, None),
            Picker::Teacher(teacher, unscored, order) => {
                let replayed: Vec<bool> = (0..batch).map(|b| round <= unscored.get(b).copied().unwrap_or(0)).collect();
                (
                    Selection::Greedy,
                    Some((teacher_choices(teacher, &envs, round, uavs, nodes)?, order)),
                    replayed.contains(&true).then_some(replayed),
                )
            }
        };
        let forced_tensor =
            forced.as_ref().map(|(choices, order)| Forced::new(choices, *order, [batch, uavs, nodes], device));
        let forced = forced.map(|(choices, _)| choices);
        let picked = allocate(outputs.logits, feasible, selection, forced_tensor, &mut noise, inspect);
        // Filled rather than multiplied by zero, so that a replayed pick the network finds
        // impossible (-inf) cannot turn the sum into NaN.
        log_probs = log_probs.add(match replayed {
            Some(replayed) => {
                picked.log_prob.mask_fill(Tensor::<1, Bool>::from_data(TensorData::new(replayed, [batch]), device), 0.0)
            }
            None => picked.log_prob,
        });
        // One read per round: the chosen pairs (exact as floats, being below 2^24), and
        // what is inspected of the first instance. A teacher's pairs are known already.
        let mut reads = Reads::default();
        let choices_at = if forced.is_none() { Some(reads.push(picked.choices.float())) } else { None };
        let history_at = match (inspect, outputs.history_attention) {
            (true, Some(weights)) => Some(reads.push(weights.slice([0..1]))),
            _ => None,
        };
        let probabilities_at: Vec<usize> = picked.first_probabilities.into_iter().map(|p| reads.push(p)).collect();
        let values = reads.read().await?;
        let choices: Vec<i64> = match (choices_at, forced) {
            (Some(at), _) => values[at].iter().map(|&c| c as i64).collect(),
            (None, Some(forced)) => forced,
            (None, None) => unreachable!("the choices are read unless a teacher gave them"),
        };
        if inspect {
            let history = history_at.map(|at| values[at].as_slice());
            let probabilities: Vec<&[f32]> = probabilities_at.iter().map(|&at| values[at].as_slice()).collect();
            rounds.push(round_view(&envs[0], &choices[..uavs], history, &probabilities, nodes));
        }
        for (b, env) in envs.iter_mut().enumerate() {
            if env.is_done() {
                continue;
            }
            apply_picks(env, &choices[b * uavs..(b + 1) * uavs], nodes)?;
        }
    }
    let inspection = if inspect {
        Some(inspection(config, &encoded, &layers, rounds, instances[0].num_nodes()).await?)
    } else {
        None
    };
    let rollouts = envs.iter().map(Rollout::of).collect();
    Ok(Decoded { rollouts, log_probs, inspection })
}

fn known_tasks(env: &Env<'_>) -> usize {
    env.state().known.iter().filter(|&&k| k).count()
}

/// The pairs of one round's joint action, picked on the device.
struct Picked {
    /// `[batch, uavs]`: flat `u * nodes + j` indices in pick order, `-1` where the batch
    /// element had nothing left to pick.
    choices: Tensor<2, Int>,
    /// `[batch]`: the summed log-probabilities of the picks.
    log_prob: Tensor<1>,
    /// The first instance's probabilities before each pick, `[uavs][uavs * nodes]`.
    first_probabilities: Vec<Tensor<1>>,
}

/// Picks the joint action pair by pair from the masked, flattened logits.
///
/// # Shapes
/// - logits, feasible: `[batch, uavs, nodes]`
/// - forced: a teacher's picks, see [`Forced`]
/// - noise: the generator of [`Selection::SampleSeeded`], seeded from it on first use
fn allocate(
    logits: Tensor<3>,
    feasible: Tensor<3, Bool>,
    selection: Selection,
    forced: Option<Forced>,
    noise: &mut Option<Rng>,
    inspect: bool,
) -> Picked {
    let [batch, uavs, nodes] = logits.dims();
    let device = logits.device();
    let flat_logits = logits.reshape([batch, uavs * nodes]);
    let mut open = feasible;
    let mut choices = Vec::with_capacity(uavs);
    let mut log_prob = Tensor::<2>::zeros([batch, 1], &device);
    let mut first_probabilities = Vec::new();
    let not_base = Tensor::<1, Int>::arange(0..nodes as i64, &device)
        .not_equal_elem(0)
        .reshape([1, 1, nodes])
        .repeat_dim(0, batch)
        .repeat_dim(1, uavs);
    for k in 0..uavs {
        let open_flat = open.clone().reshape([batch, uavs * nodes]);
        let any = open_flat.clone().any_dim(1);
        let masked = flat_logits.clone().mask_fill(open_flat.clone().bool_not(), MASKED);
        let log_p = log_softmax(masked.clone(), 1);
        if inspect {
            first_probabilities.push(softmax(masked.clone().detach(), 1).slice([0..1]).reshape([uavs * nodes]));
        }
        let (index, log_p, any) = match &forced {
            Some(Forced::Sequence(forced)) => {
                let index = forced.clone().slice([0..batch, k..k + 1]).clamp_min(0);
                (index.clone(), log_p.gather(1, index), any)
            }
            Some(Forced::Set(teacher)) => {
                // The pairs of the teacher's round still open: the pick is the network's
                // favourite among them, and it scores the probability of all of them.
                let remaining = open_flat.bool_and(teacher.clone());
                let closed = remaining.clone().bool_not();
                let index = masked.detach().mask_fill(closed.clone(), MASKED).argmax(1);
                let candidates = log_p.mask_fill(closed, MASKED);
                let top = candidates.clone().max_dim(1).detach();
                let log_p_set = candidates.sub(top.clone()).exp().sum_dim(1).log().add(top);
                (index, log_p_set, remaining.any_dim(1))
            }
            None => {
                let index = match selection {
                    Selection::Greedy => masked.detach().argmax(1),
                    Selection::Sample => {
                        let uniform =
                            Tensor::<2>::random([batch, uavs * nodes], Distribution::Uniform(1e-10, 1.0), &device);
                        masked.detach().add(uniform.log().neg().log().neg()).argmax(1)
                    }
                    Selection::SampleSeeded(seed) => {
                        let rng = noise.get_or_insert_with(|| Rng::seed_from(seed));
                        let gumbel: Vec<f32> = (0..batch * uavs * nodes)
                            .map(|_| -(-(rng.next_f64().max(1e-10)).ln()).ln() as f32)
                            .collect();
                        let gumbel = Tensor::<2>::from_data(TensorData::new(gumbel, [batch, uavs * nodes]), &device);
                        masked.detach().add(gumbel).argmax(1)
                    }
                };
                (index.clone(), log_p.gather(1, index), any)
            }
        };
        log_prob = log_prob.add(log_p.mul(any.clone().float()));
        let uav = index.clone().div_scalar(nodes as i64).reshape([batch]);
        let node = index.clone().remainder_scalar(nodes as i64).reshape([batch]);
        let row = one_hot(uav, uavs).reshape([batch, uavs, 1]).repeat_dim(2, nodes);
        let column = one_hot(node, nodes).reshape([batch, 1, nodes]).repeat_dim(1, uavs).bool_and(not_base.clone());
        open = open.bool_and(row.bool_not()).bool_and(column.bool_not());
        choices.push(index.mask_fill(any.bool_not(), -1));
    }
    Picked { choices: Tensor::cat(choices, 1), log_prob: log_prob.reshape([batch]), first_probabilities }
}

/// A teacher's picks for one round, as [`allocate`] follows them.
enum Forced {
    /// `[batch, uavs]`: flat `u * nodes + j` indices, picked in this order, `-1` where
    /// nothing is picked ([`TeacherOrder::Trace`]).
    Sequence(Tensor<2, Int>),
    /// `[batch, uavs * nodes]`: the teacher's pairs, picked in the order the network
    /// prefers ([`TeacherOrder::Policy`]).
    Set(Tensor<2, Bool>),
}

impl Forced {
    /// From the round's flat picks, `[batch * uavs]` with `-1` for none.
    fn new(choices: &[i64], order: TeacherOrder, [batch, uavs, nodes]: [usize; 3], device: &Device) -> Self {
        match order {
            TeacherOrder::Trace => {
                Forced::Sequence(Tensor::from_data(TensorData::new(choices.to_vec(), [batch, uavs]), device))
            }
            TeacherOrder::Policy => {
                let mut set = vec![false; batch * uavs * nodes];
                for (k, &choice) in choices.iter().enumerate() {
                    if choice >= 0 {
                        set[(k / uavs) * uavs * nodes + choice as usize] = true;
                    }
                }
                Forced::Set(Tensor::from_data(TensorData::new(set, [batch, uavs * nodes]), device))
            }
        }
    }
}

/// `[batch]` indices below `classes` as `[batch, classes]` booleans. Not burn's
/// `one_hot`, which reads the largest index back to check it: a synchronous read, which
/// WebGPU in the browser cannot do.
fn one_hot(indices: Tensor<1, Int>, classes: usize) -> Tensor<2, Bool> {
    let [batch] = indices.dims();
    let device = indices.device();
    let all = Tensor::<1, Int>::arange(0..classes as i64, &device).reshape([1, classes]).repeat_dim(0, batch);
    all.equal(indices.reshape([batch, 1]).repeat_dim(1, classes))
}

/// Tensors to bring back from the device in one read: each is flattened, all are
/// concatenated, and the values come back split again in the order they were pushed.
#[derive(Default)]
struct Reads {
    tensors: Vec<Tensor<1>>,
    lengths: Vec<usize>,
}

impl Reads {
    /// Adds a tensor; returns its index in the values [`Reads::read`] returns.
    fn push<const D: usize>(&mut self, tensor: Tensor<D>) -> usize {
        let length = tensor.shape().num_elements();
        self.tensors.push(tensor.reshape([length]));
        self.lengths.push(length);
        self.tensors.len() - 1
    }

    async fn read(self) -> Result<Vec<Vec<f32>>, DecodeError> {
        if self.tensors.is_empty() {
            return Ok(Vec::new());
        }
        let data =
            Tensor::cat(self.tensors, 0).into_data_async().await.map_err(|e| DecodeError::Read(format!("{e:?}")))?;
        let values = data.convert::<f32>().try_into_vec::<f32>().map_err(|e| DecodeError::Read(format!("{e:?}")))?;
        let mut rest = values.as_slice();
        Ok(self
            .lengths
            .iter()
            .map(|&length| {
                let (head, tail) = rest.split_at(length);
                rest = tail;
                head.to_vec()
            })
            .collect())
    }
}

fn rows(values: &[f32], width: usize, take_rows: usize, take_columns: usize) -> Vec<Vec<f32>> {
    values.chunks(width).take(take_rows).map(|r| r[..take_columns].to_vec()).collect()
}

fn round_view(
    env: &Env<'_>,
    choices: &[i64],
    history_attention: Option<&[f32]>,
    probabilities: &[&[f32]],
    nodes: usize,
) -> RoundView {
    let instance = env.instance();
    let (n, m1) = (instance.num_uavs(), instance.num_nodes());
    let history_attention = history_attention.map(|weights| rows(weights, nodes, n, m1)).unwrap_or_default();
    let mut picks = Vec::new();
    for (&choice, p) in choices.iter().zip(probabilities) {
        if choice >= 0 && !env.is_done() {
            let choice = choice as usize;
            picks.push(PickView { uav: choice / nodes, node: choice % nodes, probabilities: rows(p, nodes, n, m1) });
        }
    }
    RoundView { history_attention, picks }
}

async fn inspection(
    config: &PolicyConfig,
    encoded: &EncodedNodes,
    layers: &[LayerInspection],
    rounds: Vec<RoundView>,
    m1: usize,
) -> Result<Inspection, DecodeError> {
    let [_, nodes, _] = encoded.nodes.dims();
    let hops = config.channel_hops().unwrap_or(0);
    let channels = (1..=hops).flat_map(|r| [format!("succ-{r}"), format!("pred-{r}")]).collect();
    // Everything inspected of the encoder comes back in one read.
    let mut reads = Reads::default();
    let mut at = Vec::with_capacity(layers.len());
    for layer in layers {
        let attention = reads.push(layer.attention.clone().slice([0..1]));
        let norms =
            layer.message_norms.as_ref().map(|norms| (norms.dims()[1], reads.push(norms.clone().slice([0..1]))));
        let weights = layer.channel_weights.clone().map(|w| reads.push(w));
        let mix = layer.mix.clone().map(|m| reads.push(m));
        at.push((attention, norms, weights, mix));
    }
    let values = reads.read().await?;
    let views = at
        .into_iter()
        .map(|(attention, norms, weights, mix)| LayerView {
            channel_weights: weights.map(|i| values[i].clone()).unwrap_or_default(),
            mix: mix.map(|i| values[i].clone()).unwrap_or_default(),
            message_norms: norms.map(|(c, i)| rows(&values[i], nodes, c, m1)).unwrap_or_default(),
            attention: values[attention].chunks(nodes * nodes).map(|head| rows(head, nodes, m1, m1)).collect(),
        })
        .collect();
    Ok(Inspection { channels, layers: views, rounds })
}

/// Drives a future to completion on this thread. The futures of decoding wait only on
/// the device's reads, which a CPU backend completes at once, so a busy poll with a
/// waker that does nothing is all that is needed.
pub fn block_on<F: std::future::Future>(future: F) -> F::Output {
    use std::task::{Context, Poll, Waker};
    let mut future = std::pin::pin!(future);
    let mut context = Context::from_waker(Waker::noop());
    loop {
        if let Poll::Ready(output) = future.as_mut().poll(&mut context) {
            return output;
        }
        std::thread::yield_now();
    }
}

/// The 8 symmetries of the unit square (rotations and reflections about its centre); each
/// preserves every distance, so a plan for a transformed instance is a plan for the
/// original.
pub fn symmetry(point: DVec2, k: usize) -> DVec2 {
    let (x, y) = (point.x, point.y);
    let p = match k % 8 {
        0 => (x, y),
        1 => (1.0 - y, x),
        2 => (1.0 - x, 1.0 - y),
        3 => (y, 1.0 - x),
        4 => (1.0 - x, y),
        5 => (y, x),
        6 => (x, 1.0 - y),
        _ => (1.0 - y, 1.0 - x),
    };
    DVec2::new(p.0, p.1)
}

/// The instance under symmetry `k` of [`symmetry`].
pub fn transformed(instance: &Instance, k: usize) -> Instance {
    let tasks = instance.tasks().iter().map(|t| Task { pos: symmetry(t.pos, k), reward: t.reward }).collect();
    Instance::new(
        instance.name(),
        symmetry(instance.base(), k),
        tasks,
        instance.dependencies().to_vec(),
        instance.uavs().to_vec(),
    )
    .expect("a symmetry of a valid instance is valid")
}

/// Inference-time options beyond plain greedy decoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InferenceOptions {
    /// Also decode this many sampled episodes per view and keep the best (best-of-N).
    pub samples: usize,
    /// Decode all 8 symmetries of the square and keep the best.
    pub symmetries: bool,
}

/// Sampled episodes decoded together at most. The largest tensor of a decode, the encoder's
/// attention, takes `chunk * heads * nodes^2 * 4` bytes: about 30 MiB at 201 nodes with the
/// paper's 8 heads, within WebGPU's default 128 MiB buffer limit.
const SAMPLE_CHUNK: usize = 24;

/// Where the plan [`plan_async`] kept came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum PlanSource {
    /// Plain greedy decoding of the instance as given.
    Greedy,
    /// Greedy decoding of symmetry `k` of the square (`1..8`).
    Symmetry { k: usize },
    /// Sample `index` of symmetry `k` (`k = 0`: the instance as given).
    Sample { k: usize, index: usize },
}

/// What [`plan_async`] returns: the best plan, where it came from, and on request the
/// inspection of the plain greedy decoding.
#[derive(Debug, Clone)]
pub struct ModelPlan {
    pub rollout: Rollout,
    pub source: PlanSource,
    /// The inspection of the plain greedy decoding of the instance as given (which is the
    /// kept plan when `source` is [`PlanSource::Greedy`]).
    pub inspection: Option<Inspection>,
}

/// Plans one instance with the network, blocking until done (see [`plan_async`]).
pub fn plan(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instance: &Instance,
    env_options: EnvOptions,
    options: InferenceOptions,
    device: &Device,
) -> Result<Rollout, DecodeError> {
    block_on(plan_async(network, config, instance, env_options, options, false, device)).map(|p| p.rollout)
}

/// Plans one instance with the network: greedy decoding, plus sampling and symmetries if
/// asked, keeping the best plan that passes the validator on the original instance (ties
/// go to the plain greedy plan).
pub async fn plan_async(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instance: &Instance,
    env_options: EnvOptions,
    options: InferenceOptions,
    inspect: bool,
    device: &Device,
) -> Result<ModelPlan, DecodeError> {
    let views: Vec<Instance> =
        if options.symmetries { (0..8).map(|k| transformed(instance, k)).collect() } else { vec![instance.clone()] };
    let view_refs: Vec<&Instance> = views.iter().collect();
    let greedy = decode_async(network, config, &view_refs, env_options, Selection::Greedy, inspect, device).await?;
    let inspection = greedy.inspection;
    let mut candidates: Vec<(PlanSource, Rollout)> = greedy
        .rollouts
        .into_iter()
        .enumerate()
        .map(|(k, r)| (if k == 0 { PlanSource::Greedy } else { PlanSource::Symmetry { k } }, r))
        .collect();
    if options.samples > 0 {
        let repeated: Vec<&Instance> =
            view_refs.iter().flat_map(|v| std::iter::repeat_n(*v, options.samples)).collect();
        // In chunks, so that the attention tensors stay within a WebGPU buffer's limits.
        for (c, chunk) in repeated.chunks(SAMPLE_CHUNK).enumerate() {
            let sampled = decode_async(network, config, chunk, env_options, Selection::Sample, false, device).await?;
            candidates.extend(sampled.rollouts.into_iter().enumerate().map(|(i, r)| {
                let i = c * SAMPLE_CHUNK + i;
                (PlanSource::Sample { k: i / options.samples, index: i % options.samples }, r)
            }));
        }
    }
    let mut best: Option<(PlanSource, Rollout)> = None;
    for (source, candidate) in candidates {
        let report = validate(instance, &candidate.plan);
        if report.is_valid() && best.as_ref().is_none_or(|(_, b)| report.metrics.reward > b.reward) {
            // Replay on the original instance, so that the trace's positions are its own.
            let env = crate::mdp::replay(instance, &candidate.plan, env_options)
                .or_else(|_| crate::mdp::replay(instance, &candidate.plan, EnvOptions::default()))?;
            best = Some((source, Rollout::of(&env)));
        }
    }
    // The identity view's greedy plan was made by the MDP on the original instance, so
    // `best` is always set; the fallback keeps this free of panics all the same.
    let (source, rollout) = best.ok_or(DecodeError::Mdp(MdpError::Finished))?;
    Ok(ModelPlan { rollout, source, inspection })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::{generate, GeneratorConfig, Structure};
    use crate::model::gradients;
    use crate::model::Variant;
    use crate::policy::{rollout, GreedyPolicy};
    use burn::optim::GradientsParams;

    fn close(a: &[f32], b: &[f32], tolerance: f32) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tolerance * x.abs().max(y.abs()).max(1.0))
    }

    /// Teachers' rounds scored side by side, all in one chunk or one round per chunk, get
    /// the scores and the gradients of scoring them one after the other, in training with
    /// the decoder's statistics frozen, for both teacher orders and with replayed rounds.
    #[test]
    fn teacher_rounds_scored_side_by_side_match_round_by_round() {
        let device = Device::flex().autodiff();
        let config = PolicyConfig::variant(Variant::C2tJa)
            .with_d_model(16)
            .with_n_heads(2)
            .with_d_ff(32)
            .with_n_layers(1)
            .with_frozen_decoder_statistics(Some(true));
        let network = config.init(&device).unwrap();
        assert!(network.decoder.rounds_are_independent(&device));
        let instances: Vec<Instance> = (0..3)
            .map(|i| {
                let structure = Structure::ALL[i % 4];
                generate(&GeneratorConfig::new(structure, 9 + 2 * i, 2 + i % 2, 1.6), 4, i as u64).unwrap()
            })
            .collect();
        let refs: Vec<&Instance> = instances.iter().collect();
        let traces: Vec<Trace> =
            instances.iter().map(|i| rollout(i, EnvOptions::default(), &mut GreedyPolicy).unwrap().trace).collect();
        let teacher = teacher_rounds(&traces);
        let scores = |log_probs: Tensor<1>| {
            let values = log_probs.clone().into_data().try_to_vec::<f32>().unwrap();
            let grads = GradientsParams::from_grads(log_probs.sum().backward(), &network);
            (values, gradients(&network, &grads).concat())
        };
        for order in [TeacherOrder::Trace, TeacherOrder::Policy] {
            for unscored in [vec![0, 0, 0], vec![1, 0, 2]] {
                let picker = Picker::Teacher(&teacher, &unscored, order);
                let one_by_one = scores(
                    block_on(decode_with(
                        &network,
                        &config,
                        &refs,
                        EnvOptions::default(),
                        picker,
                        false,
                        &device,
                        &mut || (),
                    ))
                    .unwrap()
                    .log_probs,
                );
                assert!(one_by_one.0.iter().all(|&x| x < 0.0) && !one_by_one.1.is_empty());
                for elements in [1, usize::MAX / 2] {
                    let at_once = scores(
                        teacher_scores_at_once(&network, &config, &refs, &teacher, &unscored, order, elements, &device)
                            .unwrap(),
                    );
                    assert!(
                        close(&at_once.0, &one_by_one.0, 1e-5),
                        "{order:?} {elements}: {:?} {:?}",
                        at_once.0,
                        one_by_one.0
                    );
                    assert!(close(&at_once.1, &one_by_one.1, 1e-3), "{order:?} {elements}: the gradients differ");
                }
            }
        }
    }
}
