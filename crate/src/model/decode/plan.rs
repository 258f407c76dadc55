//! Planning one instance: greedy decoding, best-of-N sampling and the 8 symmetries of the
//! square, keeping the best valid plan.

use crate::rng::derive_seed;
use crate::symmetry::transformed;
use burn::prelude::*;
use serde::Serialize;

use crate::instance::Instance;
use crate::mdp::{EnvOptions, MdpError};
use crate::model::{PolicyConfig, PolicyNetwork};
use crate::policy::Rollout;
use crate::validate::validate;

use super::{beam_search_async, block_on, Beam, DecodeError, Decoding, Inspection, Selection, Temperature};

/// Inference-time options beyond plain greedy decoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InferenceOptions {
    /// Also decode this many sampled episodes per view and keep the best (best-of-N).
    pub samples: usize,
    /// The temperature the samples are drawn at (1: the network's own distribution).
    pub temperature: Temperature,
    /// Decode all 8 symmetries of the square and keep the best.
    pub symmetries: bool,
    /// Seed of the samples' noise: the same seed gives the same samples, and so the same
    /// plan.
    pub seed: u64,
    /// Also plan each view by beam search ([`super::beam_search_async`]) and keep the best.
    pub beam: Option<Beam>,
}

/// Sampled episodes decoded together at most. The largest tensor of a decode, the encoder's
/// attention, takes `chunk * heads * nodes^2 * 4` bytes: about 30 MiB at 201 nodes with the
/// paper's 8 heads, within WebGPU's default 128 MiB buffer limit.
pub(super) const SAMPLE_CHUNK: usize = 24;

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
    /// The beam search of symmetry `k` (`k = 0`: the instance as given).
    Beam { k: usize },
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

/// Plans one instance with the network: greedy decoding, plus sampling, beam search and
/// symmetries if asked, keeping the best plan that passes the validator on the original instance (ties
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
    let views: Vec<Instance> = if options.symmetries {
        (0..crate::symmetry::SYMMETRIES).map(|k| transformed(instance, k)).collect()
    } else {
        vec![instance.clone()]
    };
    let view_refs: Vec<&Instance> = views.iter().collect();
    let greedy = Decoding::new(network, config, device)
        .env(env_options)
        .inspect(inspect)
        .scored(false)
        .run_async(&view_refs)
        .await?;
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
            let selection =
                Selection::Sample { seed: derive_seed(options.seed, c as u64), temperature: options.temperature };
            let sampled = Decoding::new(network, config, device)
                .env(env_options)
                .selection(selection)
                .scored(false)
                .run_async(chunk)
                .await?;
            candidates.extend(sampled.rollouts.into_iter().enumerate().map(|(i, r)| {
                let i = c * SAMPLE_CHUNK + i;
                (PlanSource::Sample { k: i / options.samples, index: i % options.samples }, r)
            }));
        }
    }
    if let Some(beam) = options.beam {
        for (k, view) in views.iter().enumerate() {
            let rollout = beam_search_async(network, config, view, env_options, beam, device).await?;
            candidates.push((PlanSource::Beam { k }, rollout));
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
