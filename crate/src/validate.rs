//! The plan validator and plan metrics.
//!
//! This module checks a plan against an instance straight from the semantics of
//! `docs/FORMAT.md`, without using the MDP, so that the two implementations check each
//! other: every plan any policy or solver returns must pass here. It reports every
//! violation it finds, not only the first.

use serde::Serialize;

use crate::instance::{Instance, BASE, RANGE_TOLERANCE};
use crate::plan::Plan;

/// One way in which a plan breaks the rules.
#[derive(Debug, Clone, PartialEq, Serialize, thiserror::Error)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Violation {
    #[error("the plan has {found} routes but the instance has {expected} UAVs")]
    RouteCount { expected: usize, found: usize },
    #[error("routes[{uav}][{position}]: {id} is not a task id (task ids are 1..={tasks})")]
    NotATask { uav: usize, position: usize, id: usize, tasks: usize },
    #[error("task {task} is visited twice: routes[{first_uav}][{first_position}] and routes[{uav}][{position}]")]
    Repeated { task: usize, first_uav: usize, first_position: usize, uav: usize, position: usize },
    #[error("routes[{uav}]: the route is {length:.9} long, the UAV's range is {range}")]
    OutOfRange { uav: usize, length: f64, range: f64 },
    #[error("task {dependent} (round {dependent_round}) needs task {prerequisite} first, {}", match prerequisite_round { Some(r) => format!("which is done in round {r}"), None => "which is never done".to_string() })]
    Precedence { prerequisite: usize, dependent: usize, prerequisite_round: Option<usize>, dependent_round: usize },
}

/// Measures of a plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Average task completion rate: completed reward over total reward, in percent
    /// (0 when the instance has no reward at all).
    pub atcr: f64,
    /// Sum of the rewards of the completed tasks.
    pub reward: f64,
    /// Number of distinct tasks completed.
    pub tasks_done: usize,
    /// Number of tasks of the instance.
    pub tasks: usize,
    /// Joint steps until every UAV is home, the final return included: the longest
    /// route's length plus one.
    pub rounds: usize,
    /// Length of each UAV's closed route (base to base).
    pub distance: Vec<f64>,
    /// Range left to each UAV at the end.
    pub remaining: Vec<f64>,
}

/// The validator's verdict: every violation, and the metrics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub violations: Vec<Violation>,
    pub metrics: Metrics,
}

impl Report {
    /// Whether the plan obeys every rule.
    pub fn is_valid(&self) -> bool {
        self.violations.is_empty()
    }
}

/// Checks `plan` against `instance`.
pub fn validate(instance: &Instance, plan: &Plan) -> Report {
    let m = instance.num_tasks();
    let mut violations = Vec::new();
    if plan.routes.len() != instance.num_uavs() {
        violations.push(Violation::RouteCount { expected: instance.num_uavs(), found: plan.routes.len() });
    }
    // Where each task is first visited: (uav, position); its round is position + 1.
    let mut visit: Vec<Option<(usize, usize)>> = vec![None; m + 1];
    let mut distance = Vec::with_capacity(plan.routes.len());
    let mut remaining = Vec::with_capacity(plan.routes.len());
    for (u, route) in plan.routes.iter().enumerate() {
        let mut length = 0.0;
        let mut at = instance.base();
        for (position, &id) in route.iter().enumerate() {
            if id == BASE || id > m {
                violations.push(Violation::NotATask { uav: u, position, id, tasks: m });
                continue;
            }
            match visit[id] {
                Some((first_uav, first_position)) => {
                    violations.push(Violation::Repeated { task: id, first_uav, first_position, uav: u, position })
                }
                None => visit[id] = Some((u, position)),
            }
            let next = instance.tasks()[id - 1].pos;
            length += at.distance(next);
            at = next;
        }
        length += at.distance(instance.base());
        distance.push(length);
        if let Some(uav) = instance.uavs().get(u) {
            remaining.push(uav.range - length);
            if length > uav.range + RANGE_TOLERANCE {
                violations.push(Violation::OutOfRange { uav: u, length, range: uav.range });
            }
        }
    }
    let round = |task: usize| visit[task].map(|(_, position)| position + 1);
    for &(prerequisite, dependent) in instance.dependencies() {
        if let Some(dependent_round) = round(dependent) {
            let prerequisite_round = round(prerequisite);
            if prerequisite_round.is_none_or(|r| r >= dependent_round) {
                violations.push(Violation::Precedence { prerequisite, dependent, prerequisite_round, dependent_round });
            }
        }
    }
    let reward = (1..=m).filter(|&t| visit[t].is_some()).fold(0.0, |total, t| total + instance.tasks()[t - 1].reward);
    let total = instance.total_reward();
    let metrics = Metrics {
        atcr: if total > 0.0 { 100.0 * reward / total } else { 0.0 },
        reward,
        tasks_done: visit.iter().filter(|v| v.is_some()).count(),
        tasks: m,
        rounds: plan.routes.iter().map(Vec::len).max().unwrap_or(0) + 1,
        distance,
        remaining,
    };
    Report { violations, metrics }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instance::{Task, Uav};
    use glam::DVec2;

    fn line() -> Instance {
        // Base at (0,0); tasks at x = 0.1, 0.2, 0.3 on the axis; 1 -> 2 -> 3.
        let tasks = (1..=3).map(|k| Task { pos: DVec2::new(0.1 * k as f64, 0.0), reward: 1.0 }).collect();
        Instance::new("line", DVec2::ZERO, tasks, vec![(1, 2), (2, 3)], vec![Uav { range: 0.6 }, Uav { range: 0.6 }])
            .unwrap()
    }

    fn plan(routes: Vec<Vec<usize>>) -> Plan {
        Plan { instance: "line".into(), routes }
    }

    #[test]
    fn a_good_plan_passes_with_its_metrics() {
        let report = validate(&line(), &plan(vec![vec![1, 2, 3], vec![]]));
        assert!(report.is_valid(), "{:?}", report.violations);
        let m = report.metrics;
        assert_eq!((m.tasks_done, m.rounds), (3, 4));
        assert!((m.atcr - 100.0).abs() < 1e-12);
        assert!((m.distance[0] - 0.6).abs() < 1e-12 && m.distance[1] == 0.0);
    }

    #[test]
    fn the_range_limit_includes_the_way_home_and_the_tolerance() {
        let with_range = |range| {
            let tasks = line().tasks().to_vec();
            Instance::new("line", DVec2::ZERO, tasks, vec![], vec![Uav { range }, Uav { range: 0.6 }]).unwrap()
        };
        // Out to x = 0.3 and back is 0.6 (up to rounding): within a range of 0.6.
        let exact = validate(&with_range(0.6), &plan(vec![vec![3], vec![]]));
        assert!(exact.is_valid(), "{:?}", exact.violations);
        let short = validate(&with_range(0.6 - 2e-9), &plan(vec![vec![3], vec![]]));
        assert!(matches!(short.violations[..], [Violation::OutOfRange { uav: 0, .. }]), "{:?}", short.violations);
    }

    #[test]
    fn every_violation_is_reported() {
        let report = validate(&line(), &plan(vec![vec![2, 0, 9, 2], vec![1], vec![]]));
        let kinds: Vec<String> = report.violations.iter().map(|v| v.to_string()).collect();
        assert!(kinds.iter().any(|k| k.contains("3 routes but the instance has 2")), "{kinds:?}");
        assert!(kinds.iter().any(|k| k.contains("routes[0][1]: 0 is not a task")), "{kinds:?}");
        assert!(kinds.iter().any(|k| k.contains("routes[0][2]: 9 is not a task")), "{kinds:?}");
        assert!(kinds.iter().any(|k| k.contains("task 2 is visited twice")), "{kinds:?}");
        // Task 1 is done in round 1, task 2 in round 1 too: not strictly before.
        assert!(
            kinds.iter().any(|k| k.contains("task 2 (round 1) needs task 1 first, which is done in round 1")),
            "{kinds:?}"
        );
    }

    #[test]
    fn a_dependent_without_its_prerequisite_is_a_violation() {
        let report = validate(&line(), &plan(vec![vec![2], vec![]]));
        assert_eq!(report.violations.len(), 1);
        assert!(report.violations[0].to_string().ends_with("which is never done"));
    }
}
