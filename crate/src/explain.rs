//! Why each task is where it is at a round of a plan: done in an earlier round, taken in
//! this one, open to some UAV and left, or held back from every UAV, with the MDP's own
//! reasons (prerequisites not done, out of range, not known yet, the UAV back at the base).
//! This is what a student asks of a task the map leaves alone.

use serde::Serialize;

use crate::instance::Instance;
use crate::mdp::{replay, Env, EnvOptions, Infeasible, MdpError};
use crate::plan::Plan;

/// Where one task stands before a round's joint action.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum TaskStatus {
    /// Completed by `uav` in an earlier round.
    Done { uav: usize, round: usize },
    /// Taken by `uav` in this round.
    Taken { uav: usize },
    /// Feasible for these UAVs in this round, and taken by none of them.
    Open { uavs: Vec<usize> },
    /// Feasible for no UAV: why not, UAV by UAV, each reason once (a reason that holds for
    /// every UAV, such as missing prerequisites, appears once).
    Held { reasons: Vec<Infeasible> },
}

/// Why an explanation could not be given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExplainError {
    #[error("the plan does not replay: {0}")]
    Replay(#[from] MdpError),
    #[error(
        "round {round} is not one of the plan's: rounds run from 1 to {last} (the last is the state after the plan)"
    )]
    NoSuchRound { round: usize, last: usize },
}

/// Every task's status before round `round` (from 1) of `plan`, replayed under `options`;
/// round `rounds + 1` is the state after the plan. Task `j`'s status is entry `j - 1`.
pub fn task_statuses(
    instance: &Instance,
    plan: &Plan,
    options: EnvOptions,
    round: usize,
) -> Result<Vec<TaskStatus>, ExplainError> {
    let trace = replay(instance, plan, options)?.trace();
    let last = trace.rounds.len() + 1;
    if round == 0 || round > last {
        return Err(ExplainError::NoSuchRound { round, last });
    }
    let mut env = Env::new(instance, options);
    for played in &trace.rounds[..round - 1] {
        env.step_pairs(&played.assignments)?;
    }
    let done_by = |task: usize| {
        trace.rounds.iter().find_map(|r| {
            r.assignments.iter().find(|&&(_, j)| j == task).map(|&(uav, _)| TaskStatus::Done { uav, round: r.round })
        })
    };
    let taken = trace.rounds.get(round - 1).map(|r| r.assignments.as_slice()).unwrap_or_default();
    let statuses = (1..instance.num_nodes())
        .map(|task| {
            if env.is_completed(task) {
                return done_by(task).expect("a completed task is in the trace");
            }
            if let Some(&(uav, _)) = taken.iter().find(|&&(_, j)| j == task) {
                return TaskStatus::Taken { uav };
            }
            let mut open = Vec::new();
            let mut reasons: Vec<Infeasible> = Vec::new();
            for uav in 0..instance.num_uavs() {
                match env.infeasibility(uav, task) {
                    None => open.push(uav),
                    Some(reason) if !reasons.contains(&reason) => reasons.push(reason),
                    Some(_) => {}
                }
            }
            if open.is_empty() {
                TaskStatus::Held { reasons }
            } else {
                TaskStatus::Open { uavs: open }
            }
        })
        .collect();
    Ok(statuses)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instance::{Task, Uav};
    use glam::DVec2;

    /// Base at the origin corner; task 1 near it, task 2 needs task 1, task 3 far away.
    fn instance() -> Instance {
        let task = |x: f64, y: f64| Task { pos: DVec2::new(x, y), reward: 1.0 };
        Instance::new(
            "why",
            DVec2::new(0.1, 0.1),
            vec![task(0.2, 0.1), task(0.3, 0.1), task(0.9, 0.9)],
            vec![(1, 2)],
            vec![Uav { range: 0.6 }, Uav { range: 0.6 }],
        )
        .unwrap()
    }

    #[test]
    fn each_task_says_why_at_each_round() {
        let instance = instance();
        // UAV 0 takes task 1 in round 1 and task 2 in round 2; UAV 1 stays home.
        let plan = Plan { instance: "why".into(), routes: vec![vec![1, 2], vec![]] };
        let at = |round| task_statuses(&instance, &plan, EnvOptions::default(), round).unwrap();

        let first = at(1);
        assert_eq!(first[0], TaskStatus::Taken { uav: 0 });
        assert_eq!(first[1], TaskStatus::Held { reasons: vec![Infeasible::Locked { task: 2, missing: vec![1] }] });
        let far = match &first[2] {
            TaskStatus::Held { reasons } => reasons.clone(),
            other => panic!("task 3 is out of range, not {other:?}"),
        };
        // Each UAV's own shortfall: both at the base with a range of 0.6, against the
        // 2.26 the flight there and back needs.
        assert_eq!(far.len(), 2, "{far:?}");
        for (uav, reason) in far.iter().enumerate() {
            match reason {
                Infeasible::OutOfRange { uav: u, task: 3, needed, remaining } => {
                    assert_eq!(*u, uav);
                    assert!((needed - 2.0 * 0.8f64.hypot(0.8)).abs() < 1e-9 && *remaining == 0.6, "{reason:?}");
                }
                other => panic!("task 3 is out of range for UAV {uav}, not {other:?}"),
            }
        }

        let second = at(2);
        assert_eq!(second[0], TaskStatus::Done { uav: 0, round: 1 });
        assert_eq!(second[1], TaskStatus::Taken { uav: 0 });

        // After the plan: UAV 1 went home in round 1, UAV 0 after task 2.
        let end = at(4);
        assert_eq!(end[1], TaskStatus::Done { uav: 0, round: 2 });
        assert_eq!(
            end[2],
            TaskStatus::Held { reasons: vec![Infeasible::Returned { uav: 0 }, Infeasible::Returned { uav: 1 }] }
        );
        assert_eq!(
            task_statuses(&instance, &plan, EnvOptions::default(), 5),
            Err(ExplainError::NoSuchRound { round: 5, last: 4 })
        );
    }

    /// A task feasible for a UAV that takes no task is open and names that UAV; a plan
    /// that breaks a rule is refused with the MDP's reason.
    #[test]
    fn a_task_left_open_names_the_uavs_that_could_take_it() {
        let instance = instance();
        // UAV 1 takes task 1 and goes home in round 2, when task 2 is open to it.
        let plan = Plan { instance: "why".into(), routes: vec![vec![], vec![1]] };
        let second = task_statuses(&instance, &plan, EnvOptions::default(), 2).unwrap();
        assert_eq!(second[0], TaskStatus::Done { uav: 1, round: 1 });
        assert_eq!(second[1], TaskStatus::Open { uavs: vec![1] });
        let invalid = Plan { instance: "why".into(), routes: vec![vec![2], vec![]] };
        assert!(matches!(
            task_statuses(&instance, &invalid, EnvOptions::default(), 1),
            Err(ExplainError::Replay(MdpError::Infeasible { .. }))
        ));
    }
}
