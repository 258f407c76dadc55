//! Scoring a teacher's plan for imitation: its picks forced round by round, or its rounds
//! side by side in chunks when the decoder's rounds are independent.

use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::instance::Instance;
use crate::mdp::{Env, EnvOptions, Infeasible, MdpError};
use crate::model::features::{node_inputs, round_data, RoundData};
use crate::model::{PolicyConfig, PolicyNetwork};
use crate::plan::Trace;

use super::{
    allocate, apply_picks, batch_shape, block_on, decode_with, Choice, DecodeError, Decoding, Forced, Picker, Selection,
};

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

/// How teachers' plans are scored ([`Decoding::score_teachers`]): which rounds, in which
/// order, in which pass. The default scores every round, in the trace's order, one round
/// after the other.
#[derive(Debug, Clone, Copy, Default)]
pub struct Teaching<'a> {
    /// The first `unscored[b]` rounds of teacher `b` are only replayed, not scored: the
    /// rounds someone else played before the teacher took over the episode. The network
    /// still sees them, as the history it decodes the teacher's rounds in. Missing entries
    /// are 0.
    pub unscored: &'a [usize],
    pub order: TeacherOrder,
    pub scoring: TeacherScoring,
}

impl Decoding<'_> {
    /// The log-probability the network gives to each teacher's picks (a trace's rounds,
    /// each round's pairs in the given order), for imitation: `[batch]`, tracked by
    /// autodiff on an autodiff device. A plan becomes a teacher through
    /// [`replay`](crate::mdp::replay), which lists each round's pairs in UAV order. A
    /// teacher that breaks a rule of the MDP is an error, and so is side-by-side scoring
    /// with a decoder whose rounds are not independent. The decoding's selection and
    /// inspection do not apply; teachers are scored under full information.
    pub fn score_teachers(
        &self,
        instances: &[&Instance],
        teachers: &[Trace],
        teaching: Teaching<'_>,
    ) -> Result<Tensor<1>, DecodeError> {
        let Teaching { unscored, order, scoring } = teaching;
        let rounds = teacher_rounds(teachers);
        let (network, config, device) = (self.network, self.config, self.device);
        match scoring {
            TeacherScoring::Rounds => {
                let picker = Picker::Teacher(&rounds, unscored, order);
                let env = EnvOptions::default();
                Ok(block_on(decode_with(network, config, instances, env, picker, false, device, None))?.log_probs)
            }
            TeacherScoring::SideBySide => {
                if !network.decoder.rounds_are_independent(device) {
                    return Err(DecodeError::RoundsDependent);
                }
                let elements = ROUNDS_AT_ONCE_ELEMENTS;
                teacher_scores_at_once(network, config, instances, &rounds, unscored, order, elements, device)
            }
        }
    }
}

/// Each teacher's rounds as their `(uav, node)` pairs, in the order the trace lists them.
pub(super) fn teacher_rounds(teachers: &[Trace]) -> Vec<Vec<Vec<(usize, usize)>>> {
    teachers.iter().map(|trace| trace.rounds.iter().map(|r| r.assignments.clone()).collect()).collect()
}

/// How imitation scores a teacher's rounds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TeacherScoring {
    /// One round after the other, as decoding runs. The default.
    #[default]
    Rounds,
    /// Chunks of rounds in one pass of the decoder ([`teacher_scores_at_once`]); needs the
    /// decoder's statistics frozen. On this project's CPU backend it is no faster than
    /// scoring round by round and takes more memory (docs/BENCHMARKS.md); it is for devices
    /// where fewer, larger operations pay.
    SideBySide,
}

/// Elements (batch × UAVs × nodes × width) of the largest tensor one side-by-side pass of
/// [`teacher_scores_at_once`] makes, the max-pool's candidates: rounds are taken in chunks
/// that stay below it, about 128 MB of `f32`.
pub(super) const ROUNDS_AT_ONCE_ELEMENTS: usize = 1 << 25;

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
pub(super) fn teacher_scores_at_once(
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
        let picked = allocate(
            outputs.logits,
            feasible,
            Choice {
                selection: Selection::Greedy,
                forced: Some(forced),
                scored: true,
                return_when_stuck: config.returns_when_stuck(),
            },
            &mut None,
            false,
        );
        // Filled rather than multiplied by zero, as in decode_with.
        let replayed = Tensor::<1, Bool>::from_data(TensorData::new(replayed, [batch * k]), device);
        log_probs =
            log_probs.add(picked.log_prob.mask_fill(replayed, 0.0).reshape([batch, k]).sum_dim(1).reshape([batch]));
    }
    Ok(log_probs)
}

/// The teacher's flat picks of a round, `[batch * uavs]`, `-1` where nothing is picked.
/// A pair naming a UAV or node the instance lacks is an error here, before its flat
/// index could be mistaken for another UAV's pair.
pub(super) fn teacher_choices(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::{generate, GeneratorConfig, Structure};
    use crate::model::gradients;
    use crate::model::Variant;
    use crate::policy::{rollout, GreedyPolicy};
    use burn::optim::GradientsParams;

    pub(super) fn close(a: &[f32], b: &[f32], tolerance: f32) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tolerance * x.abs().max(y.abs()).max(1.0))
    }

    /// Teachers' rounds scored side by side, all in one chunk or one round per chunk, get
    /// the scores and the gradients of scoring them one after the other, in training with
    /// the decoder's statistics frozen, for both teacher orders, with replayed rounds, and
    /// with and without `return_when_stuck`.
    #[test]
    pub(super) fn teacher_rounds_scored_side_by_side_match_round_by_round() {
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
        // The greedy heuristic's plans, and the network's own, which send UAVs home early:
        // under `return_when_stuck` those returns are followed but not scored.
        let heuristic: Vec<Trace> =
            instances.iter().map(|i| rollout(i, EnvOptions::default(), &mut GreedyPolicy).unwrap().trace).collect();
        let own: Vec<Trace> = Decoding::new(&network, &config, &device)
            .scored(false)
            .run(&refs)
            .unwrap()
            .rollouts
            .into_iter()
            .map(|r| r.trace)
            .collect();
        let scores = |log_probs: Tensor<1>| {
            let values = log_probs.clone().into_data().try_to_vec::<f32>().unwrap();
            let grads = GradientsParams::from_grads(log_probs.sum().backward(), &network);
            (values, gradients(&network, &grads).concat())
        };
        let plain = config.clone();
        let ruled = config.clone().with_return_when_stuck(Some(true));
        // Whether every teacher of the set does tasks, and so scores below 0.
        let teachers =
            [(&heuristic, &plain, true), (&own, &plain, false), (&heuristic, &ruled, true), (&own, &ruled, false)];
        for (traces, config, does_tasks) in teachers {
            let teacher = teacher_rounds(traces);
            for order in [TeacherOrder::Trace, TeacherOrder::Policy] {
                for unscored in [vec![0, 0, 0], vec![1, 0, 2]] {
                    let picker = Picker::Teacher(&teacher, &unscored, order);
                    let one_by_one = scores(
                        block_on(decode_with(
                            &network,
                            config,
                            &refs,
                            EnvOptions::default(),
                            picker,
                            false,
                            &device,
                            None,
                        ))
                        .unwrap()
                        .log_probs,
                    );
                    // The random network's own plan may send every UAV home at once: all its
                    // picks are then replayed or unscored early returns, and it scores 0.
                    assert!(one_by_one.0.iter().all(|&x| x <= 0.0) && !one_by_one.1.is_empty());
                    assert!(!does_tasks || one_by_one.0.iter().all(|&x| x < 0.0));
                    for elements in [1, usize::MAX / 2] {
                        let at_once = scores(
                            teacher_scores_at_once(
                                &network, config, &refs, &teacher, &unscored, order, elements, &device,
                            )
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
}
