//! Policies that build joint actions pair by pair, and the rollout that runs them
//! through the MDP.

use crate::instance::{Instance, BASE};
use crate::mdp::{Env, EnvOptions, JointAction, MdpError};
use crate::plan::{Plan, Trace};
use crate::rng::Rng;

/// A policy chooses the next (UAV, node) pair of the joint action being built. It is
/// only asked while some UAV is pending, and must return a pair that is feasible in
/// `action` (a pending UAV always has the base open).
pub trait Policy {
    fn choose(&mut self, env: &Env<'_>, action: &JointAction) -> (usize, usize);
}

/// The greedy heuristic: among all open (UAV, task) pairs of the round, take the one with
/// the shortest leg; on equal legs prefer the task that unlocks more known dependents,
/// then the lower UAV, then the lower task. A pending UAV with no open task goes home.
/// Nearest-first keeps range for later rounds, and the tie-break favours tasks that open
/// up more of the graph.
#[derive(Debug, Clone, Copy, Default)]
pub struct GreedyPolicy;

impl Policy for GreedyPolicy {
    fn choose(&mut self, env: &Env<'_>, action: &JointAction) -> (usize, usize) {
        let instance = env.instance();
        let mut best: Option<(f64, std::cmp::Reverse<usize>, usize, usize)> = None;
        for u in action.pending() {
            let here = env.state().uavs[u].pos;
            for (j, &open) in action.mask().row(u).iter().enumerate().skip(1) {
                if !open {
                    continue;
                }
                let leg = here.distance(instance.pos(j));
                let unlocks = instance.successors(j).iter().filter(|&&s| env.is_known(s)).count();
                let key = (leg, std::cmp::Reverse(unlocks), u, j);
                if best.as_ref().is_none_or(|b| key.partial_cmp(b) == Some(std::cmp::Ordering::Less)) {
                    best = Some(key);
                }
            }
        }
        match best {
            Some((_, _, u, j)) => (u, j),
            None => (action.pending().next().expect("asked only while a UAV is pending"), BASE),
        }
    }
}

/// A random feasible policy: a pending UAV chosen uniformly goes home with probability
/// `return_probability` (and always when it has no open task), otherwise to one of its
/// open tasks chosen uniformly.
#[derive(Debug, Clone)]
pub struct RandomPolicy {
    rng: Rng,
    return_probability: f64,
}

impl RandomPolicy {
    /// Default probability that a UAV goes home while it still has open tasks.
    pub const DEFAULT_RETURN_PROBABILITY: f64 = 0.05;

    pub fn new(seed: u64) -> Self {
        Self { rng: Rng::seed_from(seed), return_probability: Self::DEFAULT_RETURN_PROBABILITY }
    }

    pub fn with_return_probability(mut self, p: f64) -> Self {
        self.return_probability = p;
        self
    }
}

impl Policy for RandomPolicy {
    fn choose(&mut self, _env: &Env<'_>, action: &JointAction) -> (usize, usize) {
        let pending: Vec<usize> = action.pending().collect();
        let u = *self.rng.choose(&pending).expect("asked only while a UAV is pending");
        let open: Vec<usize> = (1..action.mask().nodes()).filter(|&j| action.is_feasible(u, j)).collect();
        if open.is_empty() || self.rng.chance(self.return_probability) {
            (u, BASE)
        } else {
            (u, *self.rng.choose(&open).expect("not empty"))
        }
    }
}

/// The outcome of an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Rollout {
    pub plan: Plan,
    pub trace: Trace,
    pub reward: f64,
}

impl Rollout {
    /// The episode an environment has played so far.
    pub fn of(env: &Env<'_>) -> Self {
        Rollout { plan: env.plan(), trace: env.trace(), reward: env.reward() }
    }
}

/// Runs `policy` from the initial state until every UAV is home.
pub fn rollout(instance: &Instance, options: EnvOptions, policy: &mut dyn Policy) -> Result<Rollout, MdpError> {
    let mut env = Env::new(instance, options);
    // Every round completes a task or sends a UAV home, so this bound is never reached by
    // a policy that keeps to the mask.
    let limit = instance.num_tasks() + 2;
    while !env.is_done() {
        if env.state().round > limit {
            return Err(MdpError::Runaway(env.state().round));
        }
        let mut action = env.begin_joint_action();
        while !action.is_complete() {
            let (u, j) = policy.choose(&env, &action);
            action.assign(u, j)?;
        }
        env.step(&action)?;
    }
    Ok(Rollout::of(&env))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::{generate, Preset};
    use crate::validate::validate;

    #[test]
    fn greedy_is_deterministic_and_valid() {
        let instance = generate(&Preset::find("T80U4").unwrap().config(), 126, 0).unwrap();
        let a = rollout(&instance, EnvOptions::default(), &mut GreedyPolicy).unwrap();
        let b = rollout(&instance, EnvOptions::default(), &mut GreedyPolicy).unwrap();
        assert_eq!(a, b);
        let report = validate(&instance, &a.plan);
        assert!(report.is_valid(), "{:?}", report.violations);
        assert_eq!(report.metrics.reward, a.reward);
        assert!(a.reward > 0.0);
    }

    #[test]
    fn greedy_beats_random_on_average() {
        let config = Preset::find("T50U3").unwrap().config();
        let (mut greedy, mut random) = (0.0, 0.0);
        for i in 0..10 {
            let instance = generate(&config, 1, i).unwrap();
            greedy += rollout(&instance, EnvOptions::default(), &mut GreedyPolicy).unwrap().reward;
            random += rollout(&instance, EnvOptions::default(), &mut RandomPolicy::new(i)).unwrap().reward;
        }
        assert!(greedy > random, "greedy {greedy} random {random}");
    }
}
