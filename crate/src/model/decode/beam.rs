//! Policy-guided beam search with greedy rollouts, in the manner of simulation-guided beam
//! search (SGBS): a beam of part-played episodes moves one round at a time. Each episode of
//! the beam is expanded into its `expansion` most promising joint actions by the network
//! (pruning); each child is finished by a greedy rollout of the network (simulation); the
//! `width` children whose rollouts completed the most tasks form the next beam (selection).
//! The best rollout seen is the plan. It needs forward passes only, so it runs wherever
//! decoding runs, the browser included.
//!
//! A round's joint action is picked pair by pair. A child differs from its siblings in the
//! round's first pair, the `expansion` most probable feasible pairs in turn; the rest of its
//! round is the network's greedy completion, picked on the host from the logits read back
//! once per round. With a width and an expansion of 1 the search is greedy decoding.

use burn::prelude::*;

use super::plan::SAMPLE_CHUNK;
use super::read::Reads;
use super::{decode_from, encode_episodes, DecodeError, Decoded, Picker, Selection};
pub use crate::beam::{Beam, BeamError};
use crate::instance::{Instance, BASE};
use crate::mdp::{Env, EnvOptions};
use crate::model::decoder::EncodedNodes;
use crate::model::encoder::LayerInspection;
use crate::model::features::round_data;
use crate::model::{PolicyConfig, PolicyNetwork};
use crate::policy::Rollout;

/// Plans one instance by beam search, blocking until done (see [`beam_search_async`]).
pub fn beam_search(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instance: &Instance,
    env_options: EnvOptions,
    beam: Beam,
    device: &Device,
) -> Result<Rollout, DecodeError> {
    super::block_on(beam_search_async(network, config, instance, env_options, beam, device))
}

/// Plans one instance by beam search: the best of the greedy rollouts of every child the
/// search made. The first round's greedy child is plain greedy decoding, so the plan is
/// never worse than greedy decoding's.
pub async fn beam_search_async(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    instance: &Instance,
    env_options: EnvOptions,
    beam: Beam,
    device: &Device,
) -> Result<Rollout, DecodeError> {
    if beam.width == 0 || beam.expansion == 0 {
        return Err(DecodeError::EmptyBeam);
    }
    let encoding = Encoding::new(network, config, instance, env_options, device);
    // The episodes of the beam, each with the greedy rollout that put it there.
    let mut kept = vec![Env::new(instance, env_options)];
    let mut rollouts: Vec<Option<Rollout>> = vec![None];
    let mut best: Option<Rollout> = None;
    while !kept.is_empty() {
        let rule = config.returns_when_stuck();
        let children = expand(network, &kept, rollouts, beam.expansion, rule, &encoding, device).await?;
        let finished = simulate(network, config, children, &encoding, beam.width * beam.expansion, device).await?;
        for (_, rollout) in &finished {
            if best.as_ref().is_none_or(|b| rollout.reward > b.reward) {
                best = Some(rollout.clone());
            }
        }
        // The children in order of their rollouts' rewards, ties kept in the network's
        // order (the kept episode's rank, then the child's); a finished child has nothing
        // left to search.
        let mut finished: Vec<(Env<'_>, Rollout)> = finished.into_iter().filter(|(env, _)| !env.is_done()).collect();
        finished.sort_by(|a, b| b.1.reward.total_cmp(&a.1.reward));
        (kept, rollouts) = finished.into_iter().take(beam.width).map(|(env, rollout)| (env, Some(rollout))).unzip();
    }
    best.ok_or(DecodeError::EmptyBatch)
}

/// The encoding of an instance's episodes. Under full information every episode has the
/// same one: it is made once and repeated. Under partial observability each episode is
/// encoded under what it knows.
struct Encoding<'n> {
    network: &'n PolicyNetwork,
    config: &'n PolicyConfig,
    device: &'n Device,
    once: Option<EncodedNodes>,
}

impl<'n> Encoding<'n> {
    fn new(
        network: &'n PolicyNetwork,
        config: &'n PolicyConfig,
        instance: &Instance,
        env_options: EnvOptions,
        device: &'n Device,
    ) -> Self {
        let once = env_options
            .perception_radius
            .is_none()
            .then(|| encode_episodes(network, config, &[Env::new(instance, env_options)], device).0);
        Self { network, config, device, once }
    }

    /// The encoding of episodes of the instance, `[envs.len(), ..]`.
    fn of(&self, envs: &[Env<'_>]) -> (EncodedNodes, Vec<LayerInspection>) {
        match &self.once {
            Some(encoded) => (encoded.repeat_each(envs.len()), Vec::new()),
            None => encode_episodes(self.network, self.config, envs, self.device),
        }
    }
}

/// One round of every episode of the beam: up to `expansion` children each, with distinct
/// joint actions, in the network's order. The first child of an episode takes the greedy
/// joint action, so the greedy rollout that put the episode in the beam is that child's
/// too, and it is handed down rather than decoded again.
async fn expand<'i>(
    network: &PolicyNetwork,
    envs: &[Env<'i>],
    rollouts: Vec<Option<Rollout>>,
    expansion: usize,
    return_when_stuck: bool,
    encoding: &Encoding<'_>,
    device: &Device,
) -> Result<Vec<(Env<'i>, Option<Rollout>)>, DecodeError> {
    let batch = envs.len();
    let uavs = envs[0].instance().num_uavs();
    let nodes = envs[0].instance().num_nodes();
    let round = envs[0].state().round + 1;
    let data = round_data(envs, uavs, nodes);
    let (encoded, _) = encoding.of(envs);
    let outputs = network.round(&encoded, data.to_tensors(round, batch, uavs, nodes, device));
    let mut reads = Reads::default();
    reads.push(outputs.logits);
    let logits = reads.read().await?.remove(0);

    let mut children = Vec::with_capacity(batch * expansion);
    for (b, (env, rollout)) in envs.iter().zip(rollouts).enumerate() {
        let at = b * uavs * nodes;
        let logits = &logits[at..at + uavs * nodes];
        let feasible = &data.feasible[at..at + uavs * nodes];
        let mut firsts: Vec<usize> =
            (0..uavs * nodes).filter(|&k| allowed(feasible, k, nodes, return_when_stuck)).collect();
        // Most probable first; equal logits in index order, as the device's arg-max picks.
        firsts.sort_by(|&a, &b| logits[b].total_cmp(&logits[a]));
        // Each joint action in pick order, and as a set to tell the distinct ones apart.
        let mut actions: Vec<Vec<(usize, usize)>> = Vec::new();
        let mut sets: Vec<Vec<(usize, usize)>> = Vec::new();
        for first in firsts {
            if actions.len() == expansion {
                break;
            }
            let action = greedy_completion(logits, feasible, first, nodes, return_when_stuck);
            let set = crate::plan::action_set(&action);
            if !sets.contains(&set) {
                sets.push(set);
                actions.push(action);
            }
        }
        for (c, action) in actions.iter().enumerate() {
            let mut child = env.clone();
            child.step_pairs(action)?;
            children.push((child, if c == 0 { rollout.clone() } else { None }));
        }
    }
    Ok(children)
}

/// Whether the decoder may pick pair `k` of the `open` ones: an open pair, and under
/// `return_when_stuck` the base only for a UAV with no task open.
///
/// # Shapes
/// - open: `[uavs * nodes]`, flat `u * nodes + j`
fn allowed(open: &[bool], k: usize, nodes: usize, return_when_stuck: bool) -> bool {
    let (u, j) = (k / nodes, k % nodes);
    open[k] && !(return_when_stuck && j == BASE && open[u * nodes + 1..(u + 1) * nodes].contains(&true))
}

/// The round's joint action with `first` as its first pick and the rest picked greedily,
/// as the decoder picks: each pick closes its UAV, and its task unless it is the base.
///
/// # Shapes
/// - logits, feasible: `[uavs * nodes]`, flat `u * nodes + j`
fn greedy_completion(
    logits: &[f32],
    feasible: &[bool],
    first: usize,
    nodes: usize,
    return_when_stuck: bool,
) -> Vec<(usize, usize)> {
    let mut open = feasible.to_vec();
    let mut action = Vec::new();
    let mut pick = Some(first);
    while let Some(k) = pick {
        let (u, j) = (k / nodes, k % nodes);
        action.push((u, j));
        open[u * nodes..(u + 1) * nodes].fill(false);
        if j != BASE {
            for row in open.chunks_mut(nodes) {
                row[j] = false;
            }
        }
        pick = (0..open.len()).filter(|&k| allowed(&open, k, nodes, return_when_stuck)).fold(
            None,
            |best: Option<usize>, k| match best {
                Some(b) if logits[b] >= logits[k] => Some(b),
                _ => Some(k),
            },
        );
    }
    action
}

/// Each child with its greedy rollout: the one handed down, the child itself if it is
/// finished, or one decoded here, in chunks of at most `chunk` episodes.
async fn simulate<'i>(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    children: Vec<(Env<'i>, Option<Rollout>)>,
    encoding: &Encoding<'_>,
    chunk: usize,
    device: &Device,
) -> Result<Vec<(Env<'i>, Rollout)>, DecodeError> {
    let open: Vec<Env<'_>> =
        children.iter().filter(|(env, known)| known.is_none() && !env.is_done()).map(|(env, _)| env.clone()).collect();
    let mut simulated = Vec::with_capacity(open.len());
    for part in open.chunks(chunk.clamp(1, SAMPLE_CHUNK)) {
        let encoded = encoding.of(part);
        let picker = Picker::Policy(Selection::Greedy, false, true);
        let Decoded { rollouts, .. } =
            decode_from(network, config, part.to_vec(), Some(encoded), picker, false, device, None).await?;
        simulated.extend(rollouts);
    }
    let mut simulated = simulated.into_iter();
    Ok(children
        .into_iter()
        .map(|(env, known)| {
            let rollout = match known {
                Some(rollout) => rollout,
                None if env.is_done() => Rollout::of(&env),
                None => simulated.next().unwrap_or_else(|| Rollout::of(&env)),
            };
            (env, rollout)
        })
        .collect())
}
