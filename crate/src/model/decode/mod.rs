//! Joint allocation with the network (section IV.B.c), round by round.
//!
//! The environment is the core's f64 MDP, one [`Env`] per instance of the batch: its masks
//! go to the device once per round, the network scores every (UAV, node) pair, the whole
//! joint action is picked pair by pair (masking the chosen UAV, and the chosen task unless
//! it is the base), and the chosen pairs are applied by the MDP. Scored or inspected
//! decoding picks on the device and reads the chosen pairs back; decoding for the plans
//! alone picks on the host, the same pairs by the same arithmetic, from logits computed on
//! the host (`host`: the decoder's weights and the encoding read back once) or, on an
//! autodiff device, read back from burn's round. So the tensors never decide feasibility
//! in f32: every plan is the core's and passes the validator by construction, and a batch
//! leaves the device once per round at most.
//!
//! [`decode_on_device`] keeps the environment on the device instead
//! ([`super::tensor_env::TensorEnv`]): a round reads back only whether every episode is
//! over, and the picks of all rounds come back once at the end to be replayed through the
//! core's MDP, which checks every pair, so its plans are the core's as well.
//!
//! Decoding is `async` because WebGPU in the browser can read a tensor back only
//! asynchronously; each round's reads (the chosen pairs, and what is inspected) are
//! gathered into one tensor and read once. Native callers use the blocking wrappers
//! ([`Decoding::run`], [`plan`]), which drive the same future to completion.
//!
//! This module holds the loop and the picking; beside it:
//! - `device`: [`decode_on_device`], the environment on the device;
//! - `host`: the decoder's inference round on the host, for decoding the plans alone;
//! - `teacher`: scoring a teacher's plan for imitation, round by round or side by side;
//! - `inspect`: what the inspection shows ([`Inspection`]);
//! - `read`: one read-back per round;
//! - `plan`: planning one instance with best-of-N and the symmetries ([`plan_async`]);
//! - `beam`: policy-guided beam search with greedy rollouts ([`beam_search_async`]).
//!
//! The error type is [`super::error::DecodeError`], shared with [`super::tensor_env`].

mod beam;
mod device;
mod host;
mod inspect;
mod plan;
mod read;
mod teacher;

pub use super::error::DecodeError;
pub use beam::*;
pub use device::*;
use host::{HostDecoder, HostEncoding};
pub use inspect::*;
pub use plan::*;
use read::*;
pub use teacher::*;

use burn::prelude::*;
use burn::tensor::activation::{log_softmax, softmax};

use super::attention::MASKED;
use super::decoder::EncodedNodes;
use super::encoder::LayerInspection;
use super::features::{node_inputs, round_data};
use super::{PolicyConfig, PolicyNetwork};
use crate::instance::Instance;
use crate::mdp::{Env, EnvOptions, MdpError};
use crate::policy::Rollout;
use crate::rng::Rng;
use crate::temperature::Temperature;

/// How each pair of the joint action is picked from the masked distribution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Selection {
    /// The most probable pair.
    Greedy,
    /// A pair drawn by Gumbel-max from the distribution at a temperature, the noise from
    /// the core's portable generator seeded with `seed`: the same draws on every backend
    /// and platform, for a run repeated with the same seed, and no device-wide generator
    /// shared between threads (data-parallel training samples on several threads at once).
    /// A scored decoding's log-probabilities are those of the distribution the pairs are
    /// drawn from, the softmax of the logits over the temperature: at temperature 1 the
    /// network's own, as the paper's training samples.
    Sample { seed: u64, temperature: Temperature },
}

impl Selection {
    /// Sampling from the network's own distribution (temperature 1), as training does.
    pub fn sample(seed: u64) -> Self {
        Self::Sample { seed, temperature: Temperature::ONE }
    }
}

/// The outcome of decoding a batch.
#[derive(Debug, Clone)]
pub struct Decoded {
    /// One episode per instance, in batch order.
    pub rollouts: Vec<Rollout>,
    /// The log-probability of each episode's whole sequence of picks, `[batch]` (tracked by
    /// autodiff on an autodiff device); zeros when the decoding was not scored
    /// ([`Decoding::scored`]).
    pub log_probs: Tensor<1>,
    /// What the network did on the batch's first instance, when asked for.
    pub inspection: Option<Inspection>,
}

/// A decoding of batches with a network: the network, its configuration and its device,
/// and the options that vary from call to call, each with its default: full information,
/// greedy picks, no inspection.
///
/// ```ignore
/// let decoded = Decoding::new(&network, &config, &device).selection(Selection::sample(7)).run(&batch)?;
/// ```
#[derive(Clone, Copy)]
pub struct Decoding<'a> {
    network: &'a PolicyNetwork,
    config: &'a PolicyConfig,
    device: &'a Device,
    env: EnvOptions,
    selection: Selection,
    inspect: bool,
    scored: bool,
    host_rounds: bool,
}

impl<'a> Decoding<'a> {
    pub fn new(network: &'a PolicyNetwork, config: &'a PolicyConfig, device: &'a Device) -> Self {
        let env = EnvOptions::default();
        Self {
            network,
            config,
            device,
            env,
            selection: Selection::Greedy,
            inspect: false,
            scored: true,
            host_rounds: true,
        }
    }

    /// What the UAVs know: full information (the default) or a perception radius.
    pub fn env(self, env: EnvOptions) -> Self {
        Self { env, ..self }
    }

    /// How the pairs are picked: greedily (the default) or sampled.
    pub fn selection(self, selection: Selection) -> Self {
        Self { selection, ..self }
    }

    /// Whether the first instance's decoding is inspected (see [`Inspection`]).
    pub fn inspect(self, inspect: bool) -> Self {
        Self { inspect, ..self }
    }

    /// Whether the episodes' log-probabilities are computed (the default). Decoding for the
    /// plans alone skips them: the picks are the same, and each pick saves a log-softmax
    /// over every pair of the team.
    pub fn scored(self, scored: bool) -> Self {
        Self { scored, ..self }
    }

    /// Whether decoding for the plans alone (unscored and uninspected, on a device without
    /// autodiff) computes the decoder's rounds on the host (the default), or in burn on the
    /// device. Both give the same logits up to rounding; the host is faster at small
    /// batches and reads nothing back per round.
    pub fn host_rounds(self, host_rounds: bool) -> Self {
        Self { host_rounds, ..self }
    }

    /// Decodes a batch, blocking until done. Not for a browser's WebGPU device, whose reads
    /// complete only when the page's event loop runs: use [`Decoding::run_async`] there.
    pub fn run(&self, instances: &[&Instance]) -> Result<Decoded, DecodeError> {
        block_on(self.run_async(instances))
    }

    /// Decodes a batch.
    pub async fn run_async(&self, instances: &[&Instance]) -> Result<Decoded, DecodeError> {
        let picker = Picker::Policy(self.selection, self.scored, self.host_rounds);
        decode_with(self.network, self.config, instances, self.env, picker, self.inspect, self.device, None).await
    }

    /// Finishes episodes that are part-way through, blocking until done: each of `envs`
    /// goes on from where it stands (under its own options, not [`Decoding::env`]'s), and
    /// the rollouts are the whole episodes, the rounds already played included. All must be
    /// after the same number of rounds ([`DecodeError::MixedRounds`] otherwise), as the
    /// round is one input of the batch.
    pub fn run_from(&self, envs: Vec<Env<'_>>) -> Result<Decoded, DecodeError> {
        let picker = Picker::Policy(self.selection, self.scored, self.host_rounds);
        block_on(decode_from(self.network, self.config, envs, None, picker, self.inspect, self.device, None))
    }
}

/// Decodes a batch like [`Decoding::run`] without inspection, calling `after_round` once after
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
        Picker::Policy(selection, false, false),
        false,
        device,
        Some(after_round),
    ))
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

/// Applies one round's picks (`[batch, uavs]`, flattened, as [`apply_picks`] takes each
/// row) to every episode not yet over.
fn apply_round(envs: &mut [Env<'_>], choices: &[i64], uavs: usize, nodes: usize) -> Result<(), DecodeError> {
    for (b, env) in envs.iter_mut().enumerate() {
        if !env.is_done() {
            apply_picks(env, &choices[b * uavs..(b + 1) * uavs], nodes)?;
        }
    }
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

/// How the pairs of each round are chosen.
#[derive(Clone, Copy)]
enum Picker<'a> {
    /// By the network, greedily or by sampling, with the picks' log-probabilities when
    /// scored, and with the rounds computed on the host where that applies (see
    /// [`Decoding::host_rounds`]).
    Policy(Selection, bool, bool),
    /// As the teacher did: `teacher[b][r]` holds round `r + 1`'s `(uav, node)` pairs of
    /// instance `b`, scored in the given order from round `unscored[b] + 1` on.
    Teacher(&'a [Vec<Vec<(usize, usize)>>], &'a [usize], TeacherOrder),
}

// Decodes fresh episodes of a batch with `decode_from`: `Decoding` and the teacher scoring
// call it with their own pickers, and calibration with its per-round hook.
#[allow(clippy::too_many_arguments)]
async fn decode_with(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instances: &[&Instance],
    env_options: EnvOptions,
    picker: Picker<'_>,
    inspect: bool,
    device: &Device,
    after_round: Option<&mut dyn FnMut()>,
) -> Result<Decoded, DecodeError> {
    batch_shape(instances)?;
    let envs = instances.iter().map(|i| Env::new(i, env_options)).collect();
    decode_from(network, config, envs, None, picker, inspect, device, after_round).await
}

// The loop every decoding shares. The episodes may be part-way through, but all after the
// same number of rounds (the round is one input of the batch); `encoded`, when given, is
// the encoding of their instances under what the episodes know now. `after_round`, when
// given, is called after each round's forward pass in burn.
//
// Decoding for the plans alone (the network's unscored picks, uninspected, unobserved, on a
// device without autodiff) computes the rounds on the host instead (`host`): the decoder's
// weights and the encoding are read back once, and each round's logits come from
// `HostDecoder::logits`, picked by `allocate_on_host`.
#[allow(clippy::too_many_arguments)]
async fn decode_from(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    mut envs: Vec<Env<'_>>,
    encoded: Option<(EncodedNodes, Vec<LayerInspection>)>,
    picker: Picker<'_>,
    inspect: bool,
    device: &Device,
    mut after_round: Option<&mut dyn FnMut()>,
) -> Result<Decoded, DecodeError> {
    let instances: Vec<&Instance> = envs.iter().map(|e| e.instance()).collect();
    let instances = instances.as_slice();
    let (batch, nodes, uavs) = batch_shape(instances)?;
    let start = envs[0].state().round;
    if envs.iter().any(|e| e.state().round != start) {
        return Err(DecodeError::MixedRounds);
    }
    let partial = envs[0].options().perception_radius.is_some();
    let (mut encoded, mut layers) = match encoded {
        Some(encoded) => encoded,
        None => encode_episodes(network, config, &envs, device),
    };
    let mut host = match picker {
        Picker::Policy(_, false, true) if !inspect && after_round.is_none() && !device.is_autodiff() => {
            Some(HostDecoder::read(network.decoder.round_weights(), &encoded).await?)
        }
        _ => None,
    };
    let mut known_count: usize = envs.iter().map(known_tasks).sum();
    let mut log_probs = Tensor::<1>::zeros([batch], device);
    let mut rounds = Vec::new();
    // Every round completes a task or sends a UAV home, so no episode outlasts this.
    let limit = instances.iter().map(|i| i.num_tasks()).max().unwrap_or(0) + 2;
    let mut round = start;
    // The generator of `Selection::Sample`, created at its first draw and carried
    // from round to round.
    let mut noise = None;

    while !envs.iter().all(Env::is_done) {
        round += 1;
        if round - start > limit {
            return Err(MdpError::Runaway(limit).into());
        }
        // Under partial observability the policy sees only known tasks: encode again
        // whenever the team has learnt of new ones.
        let known_now: usize = envs.iter().map(known_tasks).sum();
        if partial && known_now != known_count {
            (encoded, layers) = encode_episodes(network, config, &envs, device);
            known_count = known_now;
            if let Some((_, encoding)) = host.as_mut() {
                *encoding = HostEncoding::read(&encoded).await?;
            }
        }
        let data = round_data(&envs, uavs, nodes);
        if let (Some((decoder, encoding)), Picker::Policy(selection, ..)) = (&host, picker) {
            let shape = [batch, uavs, nodes];
            let logits = decoder.logits(encoding, &data, round, shape);
            let choices =
                allocate_on_host(&logits, &data.feasible, shape, selection, &mut noise, config.returns_when_stuck());
            apply_round(&mut envs, &choices, uavs, nodes)?;
            continue;
        }
        let inputs = data.to_tensors(round, batch, uavs, nodes, device);
        let feasible = inputs.feasible.clone();
        let outputs = network.round(&encoded, inputs);
        if let Some(after_round) = after_round.as_mut() {
            after_round();
        }
        let (selection, scored, forced, replayed) = match picker {
            Picker::Policy(selection, scored, _) => (selection, scored, None, None),
            Picker::Teacher(teacher, unscored, order) => {
                let replayed: Vec<bool> = (0..batch).map(|b| round <= unscored.get(b).copied().unwrap_or(0)).collect();
                (
                    Selection::Greedy,
                    true,
                    Some((teacher_choices(teacher, &envs, round, uavs, nodes)?, order)),
                    replayed.contains(&true).then_some(replayed),
                )
            }
        };
        // Unscored and uninspected (on an autodiff device, or observed), the network's own
        // picks are made on the host from the logits, read back once: the same picks as on
        // the device, in far fewer operations.
        if forced.is_none() && !scored && !inspect {
            let logits = Reads::one(outputs.logits).await?;
            let shape = [batch, uavs, nodes];
            let choices =
                allocate_on_host(&logits, &data.feasible, shape, selection, &mut noise, config.returns_when_stuck());
            apply_round(&mut envs, &choices, uavs, nodes)?;
            continue;
        }
        let forced_tensor =
            forced.as_ref().map(|(choices, order)| Forced::new(choices, *order, [batch, uavs, nodes], device));
        let forced = forced.map(|(choices, _)| choices);
        let picked = allocate(
            outputs.logits,
            feasible,
            Choice { selection, forced: forced_tensor, scored, return_when_stuck: config.returns_when_stuck() },
            &mut noise,
            inspect,
        );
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
        apply_round(&mut envs, &choices, uavs, nodes)?;
    }
    let inspection = if inspect {
        Some(inspection(config, network, &encoded, &layers, rounds, instances[0].num_nodes()).await?)
    } else {
        None
    };
    let rollouts = envs.iter().map(Rollout::of).collect();
    Ok(Decoded { rollouts, log_probs, inspection })
}

/// The encoding of episodes' instances under what each episode knows now: the whole
/// instance under full information, the known tasks under partial observability. Padded to
/// the largest instance.
pub(super) fn encode_episodes(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    envs: &[Env<'_>],
    device: &Device,
) -> (EncodedNodes, Vec<LayerInspection>) {
    let instances: Vec<&Instance> = envs.iter().map(|e| e.instance()).collect();
    let nodes = instances.iter().map(|i| i.num_nodes()).max().unwrap_or(1);
    let partial = envs.first().is_some_and(|e| e.options().perception_radius.is_some());
    let visible: Option<Vec<Vec<bool>>> = partial.then(|| envs.iter().map(|e| e.state().known.clone()).collect());
    network.encode(&node_inputs(&instances, visible.as_deref(), config.channel_hops(), nodes, device))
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
/// - choice: how the pairs are picked, see [`Choice`]
/// - noise: the generator of [`Selection::Sample`], seeded from it on first use
fn allocate(
    logits: Tensor<3>,
    feasible: Tensor<3, Bool>,
    choice: Choice,
    noise: &mut Option<Rng>,
    inspect: bool,
) -> Picked {
    let Choice { selection, forced, scored, return_when_stuck } = choice;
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
        // The pairs this pick may take: under `return_when_stuck`, the base only for a UAV
        // with no task open.
        let allowed = if return_when_stuck { base_only_when_stuck(open.clone()) } else { open.clone() };
        let open_flat = allowed.reshape([batch, uavs * nodes]);
        let any = open_flat.clone().any_dim(1);
        let masked = flat_logits.clone().mask_fill(open_flat.clone().bool_not(), MASKED);
        // Unscored, a pick's log-probability is left at zero: its pair is the arg-max of the
        // masked logits (with noise when sampling) either way.
        let log_p = match (scored, selection) {
            (false, _) => Tensor::zeros([batch, 1], &device),
            (true, Selection::Sample { temperature, .. }) if temperature != Temperature::ONE => {
                log_softmax(masked.clone().div_scalar(temperature.get()), 1)
            }
            (true, _) => log_softmax(masked.clone(), 1),
        };
        if inspect {
            first_probabilities.push(softmax(masked.clone().detach(), 1).slice([0..1]).reshape([uavs * nodes]));
        }
        // A teacher's pick the rule does not allow (a UAV sent home while a task is open to
        // it) is followed but not scored: `any` says whether a pick is made, `scored_pick`
        // whether it counts.
        let (index, log_p, any, scored_pick) = match &forced {
            Some(Forced::Sequence(forced)) => {
                let index = forced.clone().slice([0..batch, k..k + 1]).clamp_min(0);
                let scored_pick = open_flat.clone().int().gather(1, index.clone()).equal_elem(1).bool_and(any.clone());
                let any = open.clone().reshape([batch, uavs * nodes]).any_dim(1);
                (index.clone(), log_p.gather(1, index), any, scored_pick)
            }
            Some(Forced::Set(teacher)) => {
                // The pairs of the teacher's round still open: the pick is the network's
                // favourite among those the rule allows, and it scores the probability of
                // all of them; then the others, unscored.
                let remaining = open_flat.bool_and(teacher.clone());
                let closed = remaining.clone().bool_not();
                let scored_pick = remaining.any_dim(1);
                let pending = open.clone().reshape([batch, uavs * nodes]).bool_and(teacher.clone());
                let any = pending.clone().any_dim(1);
                let allowed_index = masked.detach().mask_fill(closed.clone(), MASKED).argmax(1);
                let other_index = flat_logits.clone().detach().mask_fill(pending.bool_not(), MASKED).argmax(1);
                let index = other_index.mask_where(scored_pick.clone(), allowed_index);
                let candidates = log_p.mask_fill(closed, MASKED);
                let top = candidates.clone().max_dim(1).detach();
                let log_p_set = candidates.sub(top.clone()).exp().sum_dim(1).log().add(top);
                (index, log_p_set, any, scored_pick)
            }
            None => {
                let index = match selection {
                    Selection::Greedy => masked.detach().argmax(1),
                    Selection::Sample { seed, temperature } => {
                        let gumbel = gumbel_noise(noise, seed, temperature, batch * uavs * nodes);
                        let gumbel = Tensor::<2>::from_data(TensorData::new(gumbel, [batch, uavs * nodes]), &device);
                        masked.detach().add(gumbel).argmax(1)
                    }
                };
                let log_p = if scored { log_p.gather(1, index.clone()) } else { log_p };
                (index, log_p, any.clone(), any)
            }
        };
        if scored {
            // Filled rather than multiplied by zero: an unscored pick's log-probability may
            // be that of a closed pair.
            log_prob = log_prob.add(log_p.mask_fill(scored_pick.bool_not(), 0.0));
        }
        let uav = index.clone().div_scalar(nodes as i64).reshape([batch]);
        let node = index.clone().remainder_scalar(nodes as i64).reshape([batch]);
        let row = one_hot(uav, uavs).reshape([batch, uavs, 1]).repeat_dim(2, nodes);
        let column = one_hot(node, nodes).reshape([batch, 1, nodes]).repeat_dim(1, uavs).bool_and(not_base.clone());
        open = open.bool_and(row.bool_not()).bool_and(column.bool_not());
        choices.push(index.mask_fill(any.bool_not(), -1));
    }
    Picked { choices: Tensor::cat(choices, 1), log_prob: log_prob.reshape([batch]), first_probabilities }
}

/// Picks the joint action pair by pair on the host, as [`allocate`] does on the device for
/// unscored picks: the same pairs, by the same arithmetic.
///
/// Each pick takes the arg-max (the first of equal maxima) over the batch element's
/// flattened `[uavs * nodes]` logits, those of closed pairs replaced by [`MASKED`], plus,
/// when sampling, one Gumbel draw per entry of the whole batch (drawn in batch order,
/// closed entries included, as the device's noise is). A pick closes its UAV's row and,
/// unless it is the base, its task's column; a batch element with nothing open gets `-1`.
///
/// # Shapes
/// - logits, feasible: `[batch, uavs, nodes]`, flattened
/// - output: `[batch, uavs]` flat `u * nodes + j` indices in pick order, flattened
fn allocate_on_host(
    logits: &[f32],
    feasible: &[bool],
    [batch, uavs, nodes]: [usize; 3],
    selection: Selection,
    noise: &mut Option<Rng>,
    return_when_stuck: bool,
) -> Vec<i64> {
    let pairs = uavs * nodes;
    let mut open = feasible.to_vec();
    let mut choices = vec![-1; batch * uavs];
    for k in 0..uavs {
        let gumbel: Option<Vec<f32>> = match selection {
            Selection::Greedy => None,
            Selection::Sample { seed, temperature } => Some(gumbel_noise(noise, seed, temperature, batch * pairs)),
        };
        for b in 0..batch {
            let open = &mut open[b * pairs..(b + 1) * pairs];
            // Under `return_when_stuck`, the base only for a UAV with no task open.
            let allowed = |at: usize| {
                let (u, j) = (at / nodes, at % nodes);
                open[at] && !(return_when_stuck && j == 0 && open[u * nodes + 1..(u + 1) * nodes].contains(&true))
            };
            let (mut best, mut best_at, mut any) = (f32::NEG_INFINITY, 0, false);
            for at in 0..pairs {
                let is_allowed = allowed(at);
                any |= is_allowed;
                let mut value = if is_allowed { logits[b * pairs + at] } else { MASKED };
                if let Some(gumbel) = &gumbel {
                    value += gumbel[b * pairs + at];
                }
                if value.is_nan() {
                    best_at = at;
                    break;
                }
                if at == 0 || value > best {
                    (best, best_at) = (value, at);
                }
            }
            let (u, j) = (best_at / nodes, best_at % nodes);
            open[u * nodes..(u + 1) * nodes].fill(false);
            if j != 0 {
                (0..uavs).for_each(|v| open[v * nodes + j] = false);
            }
            if any {
                choices[b * uavs + k] = best_at as i64;
            }
        }
    }
    choices
}

/// `count` Gumbel draws from the generator of [`Selection::Sample`], seeded from `seed` on
/// first use, each scaled by the temperature: one for every pair of the batch per pick, so
/// that the device's and the host's pickers draw the same noise. The arg-max of the logits
/// plus noise scaled by `t` is a draw from the softmax of the logits over `t`; at `t = 1`
/// the draws are the standard ones, to the bit.
fn gumbel_noise(noise: &mut Option<Rng>, seed: u64, temperature: Temperature, count: usize) -> Vec<f32> {
    let rng = noise.get_or_insert_with(|| Rng::seed_from(seed));
    let t = temperature.get();
    (0..count).map(|_| t * -(-(rng.next_f64().max(1e-10)).ln()).ln() as f32).collect()
}

/// How [`allocate`] picks a round's pairs.
struct Choice {
    selection: Selection,
    /// A teacher's picks to follow instead; always scored.
    forced: Option<Forced>,
    /// Whether the picks' log-probabilities are computed.
    scored: bool,
    /// Whether the base is closed to a UAV while a task is open to it
    /// ([`PolicyConfig::return_when_stuck`]).
    return_when_stuck: bool,
}

/// `open` with the base closed to every UAV that has a task open: the pairs a pick may
/// take under [`PolicyConfig::return_when_stuck`].
///
/// # Shapes
/// - open: `[batch, uavs, nodes]`, node 0 the base
fn base_only_when_stuck(open: Tensor<3, Bool>) -> Tensor<3, Bool> {
    let [batch, uavs, nodes] = open.dims();
    let tasks = open.clone().slice([0..batch, 0..uavs, 1..nodes]);
    let base = open.slice([0..batch, 0..uavs, 0..1]).bool_and(tasks.clone().any_dim(2).bool_not());
    Tensor::cat(vec![base, tasks], 2)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::{generate, GeneratorConfig, Structure};
    use crate::model::{EncoderNorm, Variant};

    /// Unscored decoding picks on the host ([`allocate_on_host`], here from burn's rounds);
    /// scored or inspected decoding picks on the device ([`allocate`]). Both make the same picks, greedily and
    /// sampled (at temperature 1 and below), with and without `return_when_stuck`, on a batch of mixed sizes (the
    /// smaller padded) of every structure, for three networks (one with LayerNorm and a masked glimpse).
    #[test]
    fn host_picks_are_the_device_picks() {
        let device = Device::flex();
        let instances: Vec<Instance> = (0..4)
            .map(|i| {
                generate(&GeneratorConfig::new(Structure::ALL[i], 8 + 4 * i, 2 + i % 3, 1.5), 11, i as u64).unwrap()
            })
            .collect();
        let refs: Vec<&Instance> = instances.iter().collect();
        for (seed, stuck, norm) in
            [(0u64, false, EncoderNorm::Batch), (1, true, EncoderNorm::Batch), (2, true, EncoderNorm::Layer)]
        {
            // The third network also masks its glimpse.
            let config = PolicyConfig::variant(Variant::C2tJa)
                .with_d_model(16)
                .with_n_heads(2)
                .with_d_ff(32)
                .with_n_layers(1)
                .with_distance_prior(Some(seed >= 1))
                .with_return_when_stuck(Some(stuck))
                .with_encoder_norm(Some(norm))
                .with_masked_glimpse(Some(seed == 2));
            let network = config.init(&device).unwrap();
            let cooled = Selection::Sample { seed: 7, temperature: Temperature::new(0.3).unwrap() };
            for selection in [Selection::Greedy, Selection::sample(7), cooled] {
                let decoding = Decoding::new(&network, &config, &device).selection(selection);
                let plans = |decoded: Decoded| -> Vec<crate::plan::Plan> {
                    decoded.rollouts.into_iter().map(|r| r.plan).collect()
                };
                let host = plans(decoding.scored(false).host_rounds(false).run(&refs).unwrap());
                let scored = plans(decoding.scored(true).run(&refs).unwrap());
                let inspected = plans(decoding.scored(false).inspect(true).run(&refs).unwrap());
                assert_eq!(host, scored, "{selection:?}, return_when_stuck {stuck}: host against scored picks");
                assert_eq!(host, inspected, "{selection:?}, return_when_stuck {stuck}: host against inspected picks");
                // An untrained network sends its UAVs home at once unless the rule keeps them out.
                let tasks: usize = host.iter().map(|p| p.routes.iter().map(Vec::len).sum::<usize>()).sum();
                assert!(!stuck || tasks > 0, "{selection:?}: under return_when_stuck the plans do some tasks");
            }
        }
    }

    /// Greedy decoding is a function of the state: finishing episodes that have played the
    /// first rounds of their greedy plans gives those plans again, whole, after any number
    /// of rounds (all the batch's episodes after the same number, as `run_from` asks);
    /// episodes after different numbers of rounds are refused, and so is an empty batch.
    #[test]
    fn greedy_episodes_finished_from_part_way_are_the_greedy_plans() {
        let device = Device::flex();
        let instances: Vec<Instance> = (0..3)
            .map(|i| generate(&GeneratorConfig::new(Structure::ALL[i], 12, 2 + i % 2, 1.5), 13, i as u64).unwrap())
            .collect();
        let refs: Vec<&Instance> = instances.iter().collect();
        let config = PolicyConfig::variant(Variant::C2tJa)
            .with_d_model(16)
            .with_n_heads(2)
            .with_d_ff(32)
            .with_n_layers(1)
            .with_return_when_stuck(Some(true));
        let network = config.init(&device).unwrap();
        let decoding = Decoding::new(&network, &config, &device).scored(false);
        let greedy = decoding.run(&refs).unwrap().rollouts;
        let shortest = greedy.iter().map(|r| r.trace.rounds.len()).min().unwrap();
        assert!(shortest >= 2, "the plans are too short to be cut part-way");
        for played in 0..shortest {
            let envs: Vec<Env<'_>> = instances
                .iter()
                .zip(&greedy)
                .map(|(instance, rollout)| {
                    let mut env = Env::new(instance, EnvOptions::default());
                    for round in &rollout.trace.rounds[..played] {
                        env.step_pairs(&round.assignments).unwrap();
                    }
                    env
                })
                .collect();
            let finished = decoding.run_from(envs).unwrap().rollouts;
            for (a, b) in finished.iter().zip(&greedy) {
                assert_eq!(a.plan, b.plan, "after {played} rounds");
                assert_eq!(a.reward, b.reward);
            }
        }
        let mut ahead = Env::new(&instances[0], EnvOptions::default());
        ahead.step_pairs(&greedy[0].trace.rounds[0].assignments).unwrap();
        let mixed = vec![ahead, Env::new(&instances[1], EnvOptions::default())];
        assert!(matches!(decoding.run_from(mixed), Err(DecodeError::MixedRounds)));
        assert!(matches!(decoding.run_from(Vec::new()), Err(DecodeError::EmptyBatch)));
    }

    /// A scored pick sampled at temperature `t` reports the log-probability the softmax of
    /// the logits over `t` gives it (the distribution it was drawn from), and a greedy one
    /// the network's own.
    #[test]
    fn scored_picks_report_the_log_probability_of_their_temperature() {
        let device = Device::flex();
        let values = [0.0f32, 1.0, 2.5];
        let logits = Tensor::<3>::from_data(TensorData::new(values.to_vec(), [1, 1, 3]), &device);
        let feasible = Tensor::<3, Bool>::from_data(TensorData::new(vec![true; 3], [1, 1, 3]), &device);
        for (t, seed) in [(None, 0), (Some(1.0), 1), (Some(0.5), 2), (Some(0.2), 3), (Some(3.0), 4)] {
            let selection = match t {
                None => Selection::Greedy,
                Some(t) => Selection::Sample { seed, temperature: Temperature::new(t).unwrap() },
            };
            let choice = Choice { selection, forced: None, scored: true, return_when_stuck: false };
            let picked = allocate(logits.clone(), feasible.clone(), choice, &mut None, false);
            let pick = picked.choices.into_data().convert::<i64>().try_to_vec::<i64>().unwrap()[0] as usize;
            let got = picked.log_prob.into_data().try_to_vec::<f32>().unwrap()[0] as f64;
            let t = t.unwrap_or(1.0) as f64;
            let total: f64 = values.iter().map(|&l| (l as f64 / t).exp()).sum();
            let expected = values[pick] as f64 / t - total.ln();
            assert!((got - expected).abs() < 1e-5, "t = {t}: pick {pick} scored {got}, expected {expected}");
        }
    }

    /// A pick sampled at temperature `t` is a draw from the softmax of the logits over `t`:
    /// of two pairs whose logits differ by 1, the higher is picked with probability
    /// `1 / (1 + e^(-1/t))`, within four standard errors over many draws; and a temperature
    /// whose noise is far below the gap between the logits gives the greedy picks.
    #[test]
    fn sampled_picks_follow_the_softmax_at_their_temperature() {
        let draws = 20_000;
        // One UAV, the base (logit 0) and one task (logit 1), `draws` times over.
        let logits: Vec<f32> = (0..draws).flat_map(|_| [0.0, 1.0]).collect();
        let feasible = vec![true; 2 * draws];
        for (t, seed) in [(2.0, 1), (1.0, 2), (0.5, 3), (0.25, 4)] {
            let selection = Selection::Sample { seed, temperature: Temperature::new(t).unwrap() };
            let picks = allocate_on_host(&logits, &feasible, [draws, 1, 2], selection, &mut None, false);
            let share = picks.iter().filter(|&&p| p == 1).count() as f64 / draws as f64;
            let expected = 1.0 / (1.0 + (-1.0 / t as f64).exp());
            let error = (expected * (1.0 - expected) / draws as f64).sqrt();
            assert!((share - expected).abs() < 4.0 * error, "t = {t}: the task picked {share}, expected {expected}");
        }
        let tiny = Selection::Sample { seed: 5, temperature: Temperature::new(1e-12).unwrap() };
        let greedy = allocate_on_host(&logits, &feasible, [draws, 1, 2], Selection::Greedy, &mut None, false);
        assert_eq!(allocate_on_host(&logits, &feasible, [draws, 1, 2], tiny, &mut None, false), greedy);
    }
}
