//! Decoding with the environment on the device ([`TensorEnv`]): one read of the done
//! flags per round, the picks replayed through the core's MDP at the end.

use burn::prelude::*;

use crate::instance::Instance;
use crate::mdp::{Env, EnvOptions, MdpError};
use crate::model::decoder::RoundInputs;
use crate::model::features::node_inputs;
use crate::model::tensor_env::TensorEnv;
use crate::model::{PolicyConfig, PolicyNetwork};
use crate::policy::Rollout;

use super::{allocate, apply_picks, assignment, batch_shape, block_on, Choice, DecodeError, Decoded, Reads, Selection};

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
/// log-probabilities are tracked by autodiff on an autodiff device, as [`super::Decoding::run`]'s are.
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
        let choice = Choice { selection, forced: None, scored: true, return_when_stuck: config.returns_when_stuck() };
        let picked = allocate(outputs.logits, feasible, choice, &mut noise, false);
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
