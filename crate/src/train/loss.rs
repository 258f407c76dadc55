//! The losses: REINFORCE with either baseline, and imitation of the search.

use burn::prelude::*;

use crate::instance::Instance;
use crate::mdp::EnvOptions;
use crate::model::decode::{beam_search, DecodeError, Decoding, Teaching};
use crate::model::{PolicyConfig, PolicyNetwork};
use crate::plan::{shared_rounds, Plan, Trace};
use crate::rng::{derive_seed, Rng};
use crate::search::{improve_after, SearchOptions};
use crate::symmetry::{transformed, SYMMETRIES};

use super::{completion_rates, Label, TeacherStart, TrainConfig, TrainError};

/// The REINFORCE loss: minus the mean of each episode's advantage times its
/// log-probability (the advantages are constants, so no gradient flows through them).
pub(super) fn reinforce_loss(advantages: &[f64], log_probs: Tensor<1>, device: &Device) -> Tensor<1> {
    let advantages: Vec<f32> = advantages.iter().map(|&a| a as f32).collect();
    let n = advantages.len();
    Tensor::<1>::from_data(TensorData::new(advantages, [n]), device).mul(log_probs).neg().mean()
}

/// Each reward minus the mean of its group of `group` consecutive rewards: the advantages
/// under a shared baseline, which sum to zero within every group. With `leader` above 1 the
/// advantage of each episode that ties for its group's best reward is multiplied by it (the
/// leader reward of POMO-based training), so that the step favours the best episode of
/// each instance over the group's average; `leader = 1` is the plain shared baseline.
pub fn shared_advantages(rewards: &[f64], group: usize, leader: f64) -> Vec<f64> {
    rewards
        .chunks(group.max(1))
        .flat_map(|g| {
            let mean = g.iter().sum::<f64>() / g.len() as f64;
            let best = g.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            g.iter().map(move |&r| if r == best { leader * (r - mean) } else { r - mean })
        })
        .collect()
}

/// The networks and devices the imitation loss works with: the policy on the training
/// device, and the baseline (the last accepted policy) on the inference device.
pub(super) struct Networks<'a> {
    pub(super) policy: &'a PolicyNetwork,
    pub(super) baseline: &'a PolicyNetwork,
    pub(super) config: &'a PolicyConfig,
    pub(super) training: &'a Device,
    pub(super) inference: &'a Device,
}

/// The imitation loss of a batch: the mean negative log-probability of the teacher's
/// plans (the search from the greedy heuristic's or the policy's greedy plan, seeded per
/// batch; under `policy-prefix` only the rounds after the policy's kept ones; or the
/// baseline's beam search under `teacher_beam`; or the labelled set's plans when the
/// instances come with `labels`). Also returns the teacher's and the starting plans'
/// completion rates (the baseline's greedy plans under `teacher_beam`).
pub(super) fn imitation_loss(
    config: &TrainConfig,
    networks: &Networks<'_>,
    instances: &[Instance],
    labels: Option<&[Label]>,
    offset: usize,
    batch_seed: u64,
) -> Result<(Tensor<1>, Vec<f64>, Vec<f64>), TrainError> {
    let Networks { policy, config: policy_config, training, .. } = *networks;
    if let Some(beam) = config.teacher_beam {
        return beam_imitation_loss(config, networks, instances, beam);
    }
    if config.teacher_views {
        return views_imitation_loss(config, networks, instances);
    }
    let options = EnvOptions::default();
    let Teachers { plans: teachers, kept_rounds, start_rates } = match labels {
        Some(labels) => Teachers {
            plans: instances.iter().zip(labels).map(|(instance, label)| label.plan(instance)).collect(),
            kept_rounds: vec![0; instances.len()],
            start_rates: labels.iter().map(|l| l.heuristic).collect(),
        },
        None => search_teachers(config, networks, instances, offset, batch_seed)?,
    };
    // The plans are instance-major: instance i's k-th plan is at i * per_instance + k.
    let per_instance = teachers.len() / instances.len().max(1);
    let refs: Vec<&Instance> = instances.iter().flat_map(|i| std::iter::repeat_n(i, per_instance)).collect();
    let mut traces = Vec::with_capacity(teachers.len());
    for (instance, plan) in refs.iter().zip(&teachers) {
        traces.push(crate::mdp::replay(instance, plan, options).map_err(DecodeError::from)?.trace());
    }
    let teacher_rewards: Vec<f64> = traces.iter().map(|t| t.reward).collect();
    let teaching = Teaching { unscored: &kept_rounds, order: config.teacher_order, scoring: config.teacher_scoring };
    let log_probs = Decoding::new(policy, policy_config, training).score_teachers(&refs, &traces, teaching)?;
    if per_instance == 1 {
        return Ok((log_probs.neg().mean(), completion_rates(instances, teacher_rewards.into_iter()), start_rates));
    }
    let (loss, best) = best_plans_loss(log_probs, &teacher_rewards, per_instance, config.teacher_plan_slack, training);
    Ok((loss, completion_rates(instances, best.into_iter()), start_rates))
}

/// The loss of several teacher plans per instance (`rewards` and `log_probs` instance-major,
/// `per_instance` each): per instance, minus the log of the summed probabilities of the
/// plans whose reward is at least its best less `slack`, averaged over the instances; also
/// returns each instance's best reward. The log of the sum is taken from its largest term,
/// so that plans hundreds of nats apart neither overflow nor vanish.
pub(super) fn best_plans_loss(
    log_probs: Tensor<1>,
    rewards: &[f64],
    per_instance: usize,
    slack: f64,
    device: &Device,
) -> (Tensor<1>, Vec<f64>) {
    let n = rewards.len() / per_instance;
    let best: Vec<f64> =
        rewards.chunks(per_instance).map(|r| r.iter().copied().fold(f64::NEG_INFINITY, f64::max)).collect();
    // A plan further below its instance's best is left out of the sum by a large negative
    // offset.
    let offsets: Vec<f32> = rewards
        .chunks(per_instance)
        .zip(&best)
        .flat_map(|(r, &b)| r.iter().map(move |&x| if x >= b - slack { 0.0 } else { -1e9 }))
        .collect();
    let offsets = Tensor::<2>::from_data(TensorData::new(offsets, [n, per_instance]), device);
    let scores = log_probs.reshape([n, per_instance]).add(offsets);
    let top = scores.clone().detach().max_dim(1);
    let log_sum = scores.sub(top.clone()).exp().sum_dim(1).log().add(top);
    (log_sum.reshape([n]).neg().mean(), best)
}

/// A batch's teacher plans: `teacher_plans` per instance, instance-major (one per instance
/// from a labelled set).
struct Teachers {
    plans: Vec<Plan>,
    /// The rounds of each plan's start that it keeps as they are, only replayed.
    kept_rounds: Vec<usize>,
    /// The completion rate of each plan's start.
    start_rates: Vec<f64>,
}

/// The search solver's teacher plans for a batch, seeded per instance, from the greedy
/// heuristic's or the policy's plans (under `policy-prefix`, after some of its rounds).
fn search_teachers(
    config: &TrainConfig,
    networks: &Networks<'_>,
    instances: &[Instance],
    offset: usize,
    batch_seed: u64,
) -> Result<Teachers, TrainError> {
    let Networks { policy, config: policy_config, training, .. } = *networks;
    let options = EnvOptions::default();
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
            let refs: Vec<&Instance> = instances.iter().collect();
            Decoding::new(policy, policy_config, training).env(options).scored(false).run(&refs)?.rollouts
        }
    };
    let mut teachers = Vec::with_capacity(instances.len());
    let mut kept_rounds = Vec::with_capacity(instances.len());
    for (i, (instance, start)) in instances.iter().zip(&starts).enumerate() {
        let seed = derive_seed(batch_seed, (offset + i) as u64);
        // Its own stream, so that the plain teacher's searches stay seeded as before.
        let kept = match config.teacher_start {
            TeacherStart::PolicyPrefix => Rng::seed_from(derive_seed(seed, 1)).below(start.trace.rounds.len().max(1)),
            TeacherStart::Greedy | TeacherStart::Policy => 0,
        };
        // The first plan's search has the instance's seed, so that it is the one-plan
        // teacher's; further plans have seed streams of their own (stream 1 draws the kept
        // rounds).
        for k in 0..config.teacher_plans {
            let seed = if k == 0 { seed } else { derive_seed(seed, 1 + k as u64) };
            let search = SearchOptions { iterations: config.teacher_iterations, seed, ..Default::default() };
            teachers.push(improve_after(instance, &start.plan, kept, &search, &mut |_| true));
            kept_rounds.push(kept);
        }
    }
    let start_rates = completion_rates(instances, starts.iter().map(|s| s.reward));
    Ok(Teachers { plans: teachers, kept_rounds, start_rates })
}

/// The imitation loss with the baseline's beam search as the teacher, on the instances
/// where it beat the baseline's greedy plan (see [`improved_rounds_loss`]).
fn beam_imitation_loss(
    config: &TrainConfig,
    networks: &Networks<'_>,
    instances: &[Instance],
    beam: crate::beam::Beam,
) -> Result<(Tensor<1>, Vec<f64>, Vec<f64>), TrainError> {
    let Networks { baseline, config: policy_config, inference, .. } = *networks;
    let options = EnvOptions::default();
    let refs: Vec<&Instance> = instances.iter().collect();
    let greedy = Decoding::new(baseline, policy_config, inference).env(options).scored(false).run(&refs)?.rollouts;
    let mut traces = Vec::with_capacity(instances.len());
    for instance in instances {
        traces.push(beam_search(baseline, policy_config, instance, options, beam, inference)?.trace);
    }
    improved_rounds_loss(config, networks, instances, &greedy, traces)
}

/// The imitation loss with the best of the baseline's greedy plans on the 8 symmetries of
/// each instance as the teacher, replayed on the instance itself, on the instances where it
/// beat the greedy plan of the instance as it is (see [`improved_rounds_loss`]). A view's
/// plan that the instance's own arithmetic refuses (a range met to the last bit) is not a
/// candidate.
fn views_imitation_loss(
    config: &TrainConfig,
    networks: &Networks<'_>,
    instances: &[Instance],
) -> Result<(Tensor<1>, Vec<f64>, Vec<f64>), TrainError> {
    let Networks { baseline, config: policy_config, inference, .. } = *networks;
    let options = EnvOptions::default();
    let views: Vec<Instance> =
        instances.iter().flat_map(|instance| (0..SYMMETRIES).map(move |k| transformed(instance, k))).collect();
    let refs: Vec<&Instance> = views.iter().collect();
    let decoded = Decoding::new(baseline, policy_config, inference).env(options).scored(false).run(&refs)?.rollouts;
    let mut greedy = Vec::with_capacity(instances.len());
    let mut traces = Vec::with_capacity(instances.len());
    for (instance, rollouts) in instances.iter().zip(decoded.chunks_exact(SYMMETRIES)) {
        // The instance's own view is the symmetry 0, the identity. The teacher is the view
        // that completes most among those above it whose plan the instance accepts, the
        // first of equals, so the views are tried best first and replayed until one is.
        let own = &rollouts[0];
        let mut better: Vec<&crate::policy::Rollout> = rollouts[1..].iter().filter(|r| r.reward > own.reward).collect();
        better.sort_by(|a, b| b.reward.total_cmp(&a.reward));
        let best =
            better.iter().find_map(|r| crate::mdp::replay(instance, &r.plan, options).ok()).map(|env| env.trace());
        traces.push(best.unwrap_or_else(|| own.trace.clone()));
        greedy.push(own.clone());
    }
    improved_rounds_loss(config, networks, instances, &greedy, traces)
}

/// The imitation loss of teacher traces scored against the baseline's greedy plans: on the
/// instances where the teacher completed more, from the first round where the two plans
/// part, the teacher's rounds, each in the order it picked its pairs, scored under the
/// policy (the rounds before are replayed as the history). So the loss is about the
/// choices the teacher improved on, not about sharpening the greedy ones; an instance the
/// teacher did not improve adds nothing. The mean is over the whole batch. Also returns
/// the teacher's and the greedy plans' completion rates.
fn improved_rounds_loss(
    config: &TrainConfig,
    networks: &Networks<'_>,
    instances: &[Instance],
    greedy: &[crate::policy::Rollout],
    traces: Vec<Trace>,
) -> Result<(Tensor<1>, Vec<f64>, Vec<f64>), TrainError> {
    let Networks { policy, config: policy_config, training, .. } = *networks;
    let refs: Vec<&Instance> = instances.iter().collect();
    let mut unscored = Vec::with_capacity(instances.len());
    let mut weights = Vec::with_capacity(instances.len());
    for (trace, greedy) in traces.iter().zip(greedy) {
        let shared = shared_rounds(trace, &greedy.trace);
        weights.push(if trace.reward > greedy.reward { 1.0f32 } else { 0.0 });
        unscored.push(shared);
    }
    let teacher_rewards: Vec<f64> = traces.iter().map(|t| t.reward).collect();
    let teaching = Teaching { unscored: &unscored, order: config.teacher_order, scoring: config.teacher_scoring };
    let log_probs = Decoding::new(policy, policy_config, training).score_teachers(&refs, &traces, teaching)?;
    let n = weights.len();
    let weights = Tensor::<1>::from_data(TensorData::new(weights, [n]), training);
    Ok((
        log_probs.mul(weights).neg().mean(),
        completion_rates(instances, teacher_rewards.into_iter()),
        completion_rates(instances, greedy.iter().map(|r| r.reward)),
    ))
}
