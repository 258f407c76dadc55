//! The joint-action MDP of section IV.A, in f64.
//!
//! A round is one joint step: every UAV still flying is assigned one node, a task or the
//! base, and all of them move at once. The feasibility mask `M_t` is the AND of
//!
//! - the availability mask: rows of UAVs that have returned are all false;
//! - the dependency mask: a task is feasible when it is not done and all its
//!   prerequisites were completed in an earlier round (tasks completed in the current
//!   round only count from the next one, since the state changes only when a step is
//!   applied);
//! - the energy and return-to-base mask of equation (1): the UAV can fly to the task and
//!   from there back to the base within its remaining range;
//! - with partial observability, the knowledge mask: the task is known to the team.
//!
//! The base is always feasible for a UAV still flying, which the energy mask guarantees
//! by induction: every leg was only allowed if the way home from its end fitted.
//!
//! Range arithmetic is the validator's, term for term: the distance flown so far plus the
//! next leg plus the way home, summed in route order and compared with the range plus
//! [`RANGE_TOLERANCE`]. So a plan the MDP allowed never fails the validator by rounding.
//!
//! The joint action is built pair by pair ([`JointAction`]): after a task is assigned,
//! that UAV and that task are masked for the rest of the round; after the base is
//! assigned, only that UAV. The episode ends when every UAV is back at the base; the
//! reward is the sum of the rewards of the completed tasks.

use glam::DVec2;
use serde::{Deserialize, Serialize};

use crate::instance::{Instance, BASE, RANGE_TOLERANCE};
use crate::plan::{Plan, RoundTrace, Trace, UavSnapshot};

/// Options of the environment that are not part of the instance.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EnvOptions {
    /// Partial observability (section V.C): a task becomes known to the team once it lies
    /// within this distance of the base at the start, or of any UAV's position after a
    /// round. Unknown tasks cannot be assigned. `None` means full information.
    pub perception_radius: Option<f64>,
}

impl EnvOptions {
    /// Full information.
    pub fn full_information() -> Self {
        Self { perception_radius: None }
    }

    /// Partial observability with the given perception radius, which must be finite and
    /// positive.
    pub fn with_perception_radius(radius: f64) -> Result<Self, MdpError> {
        if radius.is_finite() && radius > 0.0 {
            Ok(Self { perception_radius: Some(radius) })
        } else {
            Err(MdpError::BadPerceptionRadius(radius))
        }
    }

    /// Full information without a radius, partial observability with one (checked as
    /// [`EnvOptions::with_perception_radius`] checks it).
    pub fn with_optional_radius(radius: Option<f64>) -> Result<Self, MdpError> {
        radius.map_or(Ok(Self::full_information()), Self::with_perception_radius)
    }
}

/// One UAV's part of the state.
#[derive(Debug, Clone, PartialEq)]
pub struct UavState {
    /// The node the UAV is at (0 is the base).
    pub node: usize,
    /// Its position.
    pub pos: DVec2,
    /// Distance flown so far, summed leg by leg.
    pub flown: f64,
    /// Its maximum range.
    pub range: f64,
    /// The tasks it has completed, in order (the base is implicit at the start).
    pub history: Vec<usize>,
    /// Whether it has returned to the base for good.
    pub returned: bool,
}

impl UavState {
    /// Remaining flight distance `d_{u,t}`.
    pub fn remaining(&self) -> f64 {
        self.range - self.flown
    }
}

/// The MDP state `s_t`: UAVs, completed tasks, knowledge and the round number.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Rounds applied so far.
    pub round: usize,
    /// The UAVs, in instance order.
    pub uavs: Vec<UavState>,
    /// `completed_in[j]` is the round in which node `j` was completed (never the base).
    pub completed_in: Vec<Option<usize>>,
    /// `known[j]`: whether node `j` is known to the team (the base always is).
    pub known: Vec<bool>,
}

/// Why a UAV may not go to a node now.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Infeasible {
    #[error("UAV {uav} does not exist")]
    NoSuchUav { uav: usize },
    #[error("node {node} does not exist")]
    NoSuchNode { node: usize },
    #[error("UAV {uav} has already returned to the base")]
    Returned { uav: usize },
    #[error("task {task} is already done")]
    Done { task: usize },
    #[error("task {task} waits for prerequisites {missing:?}")]
    Locked { task: usize, missing: Vec<usize> },
    #[error(
        "task {task} is out of reach of UAV {uav}: the leg and the way home need {needed:.6}, {remaining:.6} remains"
    )]
    OutOfRange { uav: usize, task: usize, needed: f64, remaining: f64 },
    #[error("task {task} is not known to the team yet")]
    Unknown { task: usize },
    #[error("UAV {uav} already has a node this round")]
    AlreadyAssigned { uav: usize },
    #[error("task {task} is already assigned this round")]
    Taken { task: usize },
    #[error("node {node} is masked for UAV {uav} in this round")]
    Masked { uav: usize, node: usize },
}

/// Errors of the MDP's interface.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MdpError {
    #[error("perception radius {0} must be finite and positive")]
    BadPerceptionRadius(f64),
    #[error("round {round}: {reason}")]
    Infeasible { round: usize, reason: Infeasible },
    #[error("round {round}: UAV {uav} is still flying but has no node in the joint action")]
    Incomplete { round: usize, uav: usize },
    #[error("the episode is over: every UAV is back at the base")]
    Finished,
    #[error("the plan has {routes} routes but the instance has {uavs} UAVs")]
    RouteCount { routes: usize, uavs: usize },
    #[error("the episode did not end after {0} rounds; a policy that never sends UAVs home is a bug")]
    Runaway(usize),
}

/// A boolean mask over (UAV, node) pairs, row-major.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    uavs: usize,
    nodes: usize,
    bits: Vec<bool>,
}

impl Mask {
    fn empty(uavs: usize, nodes: usize) -> Self {
        Self { uavs, nodes, bits: vec![false; uavs * nodes] }
    }

    /// Number of rows (UAVs).
    pub fn uavs(&self) -> usize {
        self.uavs
    }

    /// Number of columns (nodes, the base included).
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// Whether UAV `u` may go to node `j`.
    pub fn get(&self, u: usize, j: usize) -> bool {
        self.bits[u * self.nodes + j]
    }

    fn set(&mut self, u: usize, j: usize, value: bool) {
        self.bits[u * self.nodes + j] = value;
    }

    /// The row of UAV `u`.
    pub fn row(&self, u: usize) -> &[bool] {
        &self.bits[u * self.nodes..(u + 1) * self.nodes]
    }

    /// All entries, row-major.
    pub fn as_slice(&self) -> &[bool] {
        &self.bits
    }

    /// Number of feasible pairs.
    pub fn count(&self) -> usize {
        self.bits.iter().filter(|&&b| b).count()
    }
}

/// A joint action under construction, pair by pair (section IV.B.c).
#[derive(Debug, Clone, PartialEq)]
pub struct JointAction {
    round: usize,
    mask: Mask,
    assignment: Vec<Option<usize>>,
    flying: Vec<bool>,
    pairs: Vec<(usize, usize)>,
}

impl JointAction {
    /// The mask of pairs still open in this round.
    pub fn mask(&self) -> &Mask {
        &self.mask
    }

    /// Whether UAV `u` may still be given node `j` in this round.
    pub fn is_feasible(&self, u: usize, j: usize) -> bool {
        u < self.mask.uavs && j < self.mask.nodes && self.mask.get(u, j)
    }

    /// Gives node `j` to UAV `u`, and masks that UAV (and that task, unless it is the base).
    pub fn assign(&mut self, u: usize, j: usize) -> Result<(), MdpError> {
        let round = self.round + 1;
        let fail = |reason| Err(MdpError::Infeasible { round, reason });
        if u >= self.mask.uavs {
            return fail(Infeasible::NoSuchUav { uav: u });
        }
        if j >= self.mask.nodes {
            return fail(Infeasible::NoSuchNode { node: j });
        }
        if self.assignment[u].is_some() {
            return fail(Infeasible::AlreadyAssigned { uav: u });
        }
        if !self.flying[u] {
            return fail(Infeasible::Returned { uav: u });
        }
        if !self.mask.get(u, j) {
            if j != BASE && self.pairs.iter().any(|&(_, k)| k == j) {
                return fail(Infeasible::Taken { task: j });
            }
            return fail(Infeasible::Masked { uav: u, node: j });
        }
        self.assignment[u] = Some(j);
        self.pairs.push((u, j));
        for k in 0..self.mask.nodes {
            self.mask.set(u, k, false);
        }
        if j != BASE {
            for v in 0..self.mask.uavs {
                self.mask.set(v, j, false);
            }
        }
        Ok(())
    }

    /// UAVs still flying that have no node yet in this round.
    pub fn pending(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.assignment.len()).filter(|&u| self.flying[u] && self.assignment[u].is_none())
    }

    /// Whether every UAV still flying has its node.
    pub fn is_complete(&self) -> bool {
        self.pending().next().is_none()
    }

    /// The pairs chosen so far, in the order they were chosen.
    pub fn pairs(&self) -> &[(usize, usize)] {
        &self.pairs
    }

    /// The node given to UAV `u`, if any.
    pub fn assignment(&self, u: usize) -> Option<usize> {
        self.assignment[u]
    }
}

/// The environment: an instance, its options and the current state.
#[derive(Debug, Clone)]
pub struct Env<'a> {
    instance: &'a Instance,
    options: EnvOptions,
    state: State,
    initially_known: Vec<usize>,
    rounds: Vec<RoundTrace>,
}

impl<'a> Env<'a> {
    /// The initial state `s_0`: every UAV at the base with its full range.
    pub fn new(instance: &'a Instance, options: EnvOptions) -> Self {
        let uavs = instance
            .uavs()
            .iter()
            .map(|u| UavState {
                node: BASE,
                pos: instance.base(),
                flown: 0.0,
                range: u.range,
                history: Vec::new(),
                returned: false,
            })
            .collect();
        let nodes = instance.num_nodes();
        let mut known = vec![options.perception_radius.is_none(); nodes];
        known[BASE] = true;
        let mut env = Self {
            instance,
            options,
            state: State { round: 0, uavs, completed_in: vec![None; nodes], known },
            initially_known: Vec::new(),
            rounds: Vec::new(),
        };
        env.perceive();
        env.initially_known = (1..nodes).filter(|&j| env.state.known[j]).collect();
        env
    }

    /// The instance.
    pub fn instance(&self) -> &'a Instance {
        self.instance
    }

    /// The options.
    pub fn options(&self) -> EnvOptions {
        self.options
    }

    /// The current state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Whether every UAV is back at the base.
    pub fn is_done(&self) -> bool {
        self.state.uavs.iter().all(|u| u.returned)
    }

    /// Whether a node is known to the team.
    pub fn is_known(&self, node: usize) -> bool {
        self.state.known[node]
    }

    /// Whether a task is done.
    pub fn is_completed(&self, node: usize) -> bool {
        self.state.completed_in[node].is_some()
    }

    /// The reward collected so far.
    pub fn reward(&self) -> f64 {
        (1..self.instance.num_nodes())
            .filter(|&j| self.is_completed(j))
            .fold(0.0, |total, j| total + self.instance.reward(j))
    }

    /// Why UAV `u` may not go to node `j` now, or `None` if it may.
    pub fn infeasibility(&self, u: usize, j: usize) -> Option<Infeasible> {
        let Some(uav) = self.state.uavs.get(u) else { return Some(Infeasible::NoSuchUav { uav: u }) };
        if j >= self.instance.num_nodes() {
            return Some(Infeasible::NoSuchNode { node: j });
        }
        if uav.returned {
            return Some(Infeasible::Returned { uav: u });
        }
        if j == BASE {
            return None;
        }
        if self.is_completed(j) {
            return Some(Infeasible::Done { task: j });
        }
        if !self.is_known(j) {
            return Some(Infeasible::Unknown { task: j });
        }
        let missing: Vec<usize> =
            self.instance.prerequisites(j).iter().copied().filter(|&p| !self.is_completed(p)).collect();
        if !missing.is_empty() {
            return Some(Infeasible::Locked { task: j, missing });
        }
        let leg = uav.pos.distance(self.instance.pos(j));
        let home = self.instance.pos(j).distance(self.instance.base());
        if uav.flown + leg + home > uav.range + RANGE_TOLERANCE {
            return Some(Infeasible::OutOfRange { uav: u, task: j, needed: leg + home, remaining: uav.remaining() });
        }
        None
    }

    /// Whether UAV `u` may go to node `j` now.
    pub fn is_feasible(&self, u: usize, j: usize) -> bool {
        self.infeasibility(u, j).is_none()
    }

    /// The availability mask `M_u`: whether each UAV is still flying.
    pub fn availability_mask(&self) -> Vec<bool> {
        self.state.uavs.iter().map(|u| !u.returned).collect()
    }

    /// The dependency mask `M_dep` over nodes: tasks not done whose prerequisites are all
    /// done. It applies to task nodes only; the base entry is true.
    pub fn dependency_mask(&self) -> Vec<bool> {
        (0..self.instance.num_nodes())
            .map(|j| {
                j == BASE
                    || (!self.is_completed(j) && self.instance.prerequisites(j).iter().all(|&p| self.is_completed(p)))
            })
            .collect()
    }

    /// The feasibility mask `M_t` over (UAV, node) pairs.
    pub fn mask(&self) -> Mask {
        let mut mask = Mask::empty(self.instance.num_uavs(), self.instance.num_nodes());
        let dependency = self.dependency_mask();
        let base = self.instance.base();
        for (u, uav) in self.state.uavs.iter().enumerate() {
            if uav.returned {
                continue;
            }
            mask.set(u, BASE, true);
            for (j, &unlocked) in dependency.iter().enumerate().skip(1) {
                if unlocked && self.state.known[j] {
                    let target = self.instance.pos(j);
                    let total = uav.flown + uav.pos.distance(target) + target.distance(base);
                    mask.set(u, j, total <= uav.range + RANGE_TOLERANCE);
                }
            }
        }
        mask
    }

    /// Starts the joint action of the next round.
    pub fn begin_joint_action(&self) -> JointAction {
        let n = self.instance.num_uavs();
        JointAction {
            round: self.state.round,
            mask: self.mask(),
            assignment: vec![None; n],
            flying: self.availability_mask(),
            pairs: Vec::with_capacity(n),
        }
    }

    /// Applies a complete joint action: every UAV still flying moves to its node.
    pub fn step(&mut self, action: &JointAction) -> Result<&RoundTrace, MdpError> {
        if self.is_done() {
            return Err(MdpError::Finished);
        }
        let round = self.state.round + 1;
        // The action must belong to this state: recheck every pair, so that an action
        // built for another state, or a stale one, cannot corrupt the episode.
        let mut taken = vec![false; self.instance.num_nodes()];
        for &(u, j) in action.pairs() {
            if let Some(reason) = self.infeasibility(u, j) {
                return Err(MdpError::Infeasible { round, reason });
            }
            if j != BASE {
                if taken[j] {
                    return Err(MdpError::Infeasible { round, reason: Infeasible::Taken { task: j } });
                }
                taken[j] = true;
            }
        }
        for (u, uav) in self.state.uavs.iter().enumerate() {
            if !uav.returned && action.assignment.get(u).copied().flatten().is_none() {
                return Err(MdpError::Incomplete { round, uav: u });
            }
        }
        let mut completed = Vec::new();
        for &(u, j) in action.pairs() {
            let target = self.instance.pos(j);
            let uav = &mut self.state.uavs[u];
            uav.flown += uav.pos.distance(target);
            uav.pos = target;
            uav.node = j;
            if j == BASE {
                uav.returned = true;
            } else {
                uav.history.push(j);
                self.state.completed_in[j] = Some(round);
                completed.push(j);
            }
        }
        self.state.round = round;
        let newly_known = self.perceive();
        self.rounds.push(RoundTrace {
            round,
            assignments: action.pairs().to_vec(),
            completed,
            newly_known,
            uavs: self
                .state
                .uavs
                .iter()
                .map(|u| UavSnapshot {
                    node: u.node,
                    pos: u.pos.to_array(),
                    remaining: u.remaining(),
                    returned: u.returned,
                })
                .collect(),
        });
        Ok(self.rounds.last().expect("just pushed"))
    }

    /// Builds a joint action from pairs, in order, and applies it.
    pub fn step_pairs(&mut self, pairs: &[(usize, usize)]) -> Result<&RoundTrace, MdpError> {
        let mut action = self.begin_joint_action();
        for &(u, j) in pairs {
            if let Some(reason) = self.infeasibility(u, j) {
                return Err(MdpError::Infeasible { round: self.state.round + 1, reason });
            }
            action.assign(u, j)?;
        }
        self.step(&action)
    }

    /// Marks the tasks within the perception radius of the base and of every UAV as known;
    /// returns those newly known.
    fn perceive(&mut self) -> Vec<usize> {
        let Some(radius) = self.options.perception_radius else { return Vec::new() };
        let mut newly = Vec::new();
        let mut eyes: Vec<DVec2> = self.state.uavs.iter().map(|u| u.pos).collect();
        eyes.push(self.instance.base());
        for j in 1..self.instance.num_nodes() {
            if !self.state.known[j] {
                let p = self.instance.pos(j);
                if eyes.iter().any(|e| e.distance(p) <= radius) {
                    self.state.known[j] = true;
                    newly.push(j);
                }
            }
        }
        newly
    }

    /// The routes flown so far, as a plan.
    pub fn plan(&self) -> Plan {
        Plan {
            instance: self.instance.name().to_string(),
            routes: self.state.uavs.iter().map(|u| u.history.clone()).collect(),
        }
    }

    /// The rounds so far, with the plan, as a trace.
    pub fn trace(&self) -> Trace {
        Trace {
            instance: self.instance.name().to_string(),
            perception_radius: self.options.perception_radius,
            initially_known: self.initially_known.clone(),
            plan: self.plan(),
            rounds: self.rounds.clone(),
            reward: self.reward(),
        }
    }
}

/// Drives the MDP with a plan's routes: in round `r` each UAV still flying goes to the
/// `r`-th task of its route, or home when the route is over. Fails on the first pair the
/// MDP forbids, naming the round, the UAV and the reason.
pub fn replay<'a>(instance: &'a Instance, plan: &Plan, options: EnvOptions) -> Result<Env<'a>, MdpError> {
    if plan.routes.len() != instance.num_uavs() {
        return Err(MdpError::RouteCount { routes: plan.routes.len(), uavs: instance.num_uavs() });
    }
    let mut env = Env::new(instance, options);
    while !env.is_done() {
        let r = env.state().round;
        let pairs: Vec<(usize, usize)> = (0..instance.num_uavs())
            .filter(|&u| !env.state().uavs[u].returned)
            .map(|u| (u, plan.routes[u].get(r).copied().unwrap_or(BASE)))
            .collect();
        env.step_pairs(&pairs)?;
    }
    Ok(env)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instance::{Task, Uav};

    /// Base at the origin corner; tasks 1 and 2 near it, task 3 far; 1 -> 2.
    fn small() -> Instance {
        Instance::new(
            "small",
            DVec2::new(0.0, 0.0),
            vec![
                Task { pos: DVec2::new(0.1, 0.0), reward: 1.0 },
                Task { pos: DVec2::new(0.2, 0.0), reward: 1.0 },
                Task { pos: DVec2::new(1.0, 1.0), reward: 1.0 },
            ],
            vec![(1, 2)],
            vec![Uav { range: 0.5 }, Uav { range: 3.0 }],
        )
        .unwrap()
    }

    #[test]
    fn the_mask_is_the_and_of_its_parts() {
        let instance = small();
        let env = Env::new(&instance, EnvOptions::default());
        let mask = env.mask();
        // UAV 0 cannot reach task 3 (needs 2*sqrt(2)); task 2 is locked for both.
        assert_eq!(mask.row(0), &[true, true, false, false]);
        assert_eq!(mask.row(1), &[true, true, false, true]);
        assert!(matches!(env.infeasibility(0, 3), Some(Infeasible::OutOfRange { .. })));
        assert_eq!(env.infeasibility(1, 2), Some(Infeasible::Locked { task: 2, missing: vec![1] }));
    }

    #[test]
    fn a_prerequisite_done_this_round_unlocks_only_next_round() {
        let instance = small();
        let mut env = Env::new(&instance, EnvOptions::default());
        let mut action = env.begin_joint_action();
        action.assign(0, 1).unwrap();
        assert!(!action.is_feasible(1, 2), "task 2 must wait for the next round");
        assert!(!action.is_feasible(1, 1), "task 1 is taken");
        assert!(action.is_feasible(1, 0), "the base stays open to everyone");
        action.assign(1, 3).unwrap();
        assert!(action.is_complete());
        env.step(&action).unwrap();
        assert!(env.is_feasible(0, 2));
        assert_eq!(env.state().completed_in[1], Some(1));
    }

    #[test]
    fn the_base_is_many_to_one_and_ends_the_episode() {
        let instance = small();
        let mut env = Env::new(&instance, EnvOptions::default());
        env.step_pairs(&[(0, 0), (1, 0)]).unwrap();
        assert!(env.is_done());
        assert_eq!(env.reward(), 0.0);
        assert_eq!(env.step_pairs(&[]), Err(MdpError::Finished));
        assert_eq!(env.plan().routes, vec![Vec::<usize>::new(), vec![]]);
    }

    #[test]
    fn incomplete_and_infeasible_actions_are_refused() {
        let instance = small();
        let mut env = Env::new(&instance, EnvOptions::default());
        assert_eq!(env.step_pairs(&[(0, 1)]).unwrap_err(), MdpError::Incomplete { round: 1, uav: 1 });
        let err = env.step_pairs(&[(0, 3), (1, 0)]).unwrap_err();
        assert!(matches!(err, MdpError::Infeasible { round: 1, reason: Infeasible::OutOfRange { .. } }));
        let err = env.step_pairs(&[(0, 1), (1, 1)]).unwrap_err();
        assert!(matches!(err, MdpError::Infeasible { round: 1, .. }), "{err:?}");
        assert_eq!(env.state().round, 0, "refused actions leave the state alone");
    }

    #[test]
    fn replay_follows_the_routes_and_the_rounds() {
        let instance = small();
        let plan = Plan { instance: "small".into(), routes: vec![vec![1, 2], vec![3]] };
        let env = replay(&instance, &plan, EnvOptions::default()).unwrap();
        assert_eq!(env.reward(), 3.0);
        assert_eq!(env.state().round, 3);
        assert_eq!(env.plan(), plan);
        let trace = env.trace();
        assert_eq!(trace.rounds.len(), 3);
        assert_eq!(trace.rounds[0].assignments, vec![(0, 1), (1, 3)]);
        // Task 2 in the same round as task 1 breaks the dependency.
        let bad = Plan { instance: "small".into(), routes: vec![vec![1], vec![2]] };
        let err = replay(&instance, &bad, EnvOptions::default()).unwrap_err();
        assert!(err.to_string().contains("waits for prerequisites [1]"), "{err}");
    }

    #[test]
    fn perception_hides_far_tasks_until_someone_comes_near() {
        let instance = small();
        let options = EnvOptions::with_perception_radius(0.15).unwrap();
        let mut env = Env::new(&instance, options);
        assert!(env.is_known(1) && !env.is_known(2) && !env.is_known(3));
        assert_eq!(env.infeasibility(1, 3), Some(Infeasible::Unknown { task: 3 }));
        env.step_pairs(&[(0, 1), (1, 0)]).unwrap();
        assert!(env.is_known(2), "UAV 0 at task 1 sees task 2");
        assert!(EnvOptions::with_perception_radius(-1.0).is_err());
        assert_eq!(env.trace().initially_known, vec![1]);
    }
}
