//! Plans (`c2t-plan/1`, the contract of `docs/FORMAT.md`) and traces (`c2t-trace/1`,
//! this project's own format for animating a plan round by round).

use serde::{Deserialize, Serialize};

use crate::instance::{check_format, FormatCheck};
use crate::json::{parse_with_path, JsonError};

/// The value of the `format` field of a plan file.
pub const PLAN_FORMAT: &str = "c2t-plan/1";

/// The value of the `format` field of a trace file.
pub const TRACE_FORMAT: &str = "c2t-trace/1";

/// One route per UAV, in instance order: the task ids it visits in order. Every route
/// starts and ends at the base implicitly.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Plan {
    /// Name of the instance the plan is for.
    #[serde(default)]
    pub instance: String,
    pub routes: Vec<Vec<usize>>,
}

/// A round of a trace: the joint action and the state after it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoundTrace {
    /// 1-based round number.
    pub round: usize,
    /// The `(uav, node)` pairs of the joint action, in the order they were chosen.
    pub assignments: Vec<(usize, usize)>,
    /// Tasks completed in this round.
    pub completed: Vec<usize>,
    /// Tasks that became known after this round (partial observability only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub newly_known: Vec<usize>,
    /// Every UAV after the round.
    pub uavs: Vec<UavSnapshot>,
}

/// A joint action as a set: its `(uav, node)` pairs sorted, so that the same action chosen
/// in two orders compares equal.
pub fn action_set(pairs: &[(usize, usize)]) -> Vec<(usize, usize)> {
    let mut set = pairs.to_vec();
    set.sort_unstable();
    set
}

/// How many rounds two traces of one instance share at their start: the rounds whose joint
/// actions are the same sets, before the first where they part.
pub fn shared_rounds(a: &Trace, b: &Trace) -> usize {
    a.rounds.iter().zip(&b.rounds).take_while(|(x, y)| action_set(&x.assignments) == action_set(&y.assignments)).count()
}

/// A UAV as it stands after a round.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UavSnapshot {
    pub node: usize,
    pub pos: [f64; 2],
    pub remaining: f64,
    pub returned: bool,
}

/// A plan with the rounds that produced it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    pub instance: String,
    /// The perception radius the episode ran under, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub perception_radius: Option<f64>,
    /// Tasks known before the first round.
    pub initially_known: Vec<usize>,
    pub plan: Plan,
    pub rounds: Vec<RoundTrace>,
    /// The episode's reward: the sum of the rewards of completed tasks.
    pub reward: f64,
}

/// Why a plan or trace file was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Json(#[from] JsonError),
    #[error("missing `format` field: expected \"{PLAN_FORMAT}\" (or \"{TRACE_FORMAT}\")")]
    MissingFormat,
    #[error("unknown format {found:?}: expected \"{PLAN_FORMAT}\" (or \"{TRACE_FORMAT}\")")]
    UnknownFormat { found: String },
}

#[derive(Serialize)]
struct PlanFileOut<'a> {
    format: &'static str,
    instance: &'a str,
    routes: &'a [Vec<usize>],
}

#[derive(Serialize)]
struct TraceFileOut<'a> {
    format: &'static str,
    #[serde(flatten)]
    trace: &'a Trace,
}

#[derive(Deserialize)]
struct TraceFileIn {
    #[serde(flatten)]
    trace: Trace,
}

fn to_pretty<T: Serialize>(value: &T) -> String {
    let mut text = serde_json::to_string_pretty(value).expect("plans and traces always serialize");
    text.push('\n');
    text
}

impl Plan {
    /// Parses a `c2t-plan/1` document. It is not checked against an instance here; that is
    /// the validator's work.
    pub fn from_json(text: &str) -> Result<Self, PlanError> {
        expect_format(text, PLAN_FORMAT)?;
        Ok(parse_with_path(text)?)
    }

    /// Parses a plan, or the plan inside a trace, whichever the document is.
    pub fn from_plan_or_trace_json(text: &str) -> Result<Self, PlanError> {
        match expect_format(text, PLAN_FORMAT) {
            Ok(()) => Ok(parse_with_path(text)?),
            Err(PlanError::UnknownFormat { found }) if found == TRACE_FORMAT => Ok(Trace::from_json(text)?.plan),
            Err(e) => Err(e),
        }
    }

    /// Writes the plan as a `c2t-plan/1` document.
    pub fn to_json(&self) -> String {
        to_pretty(&PlanFileOut { format: PLAN_FORMAT, instance: &self.instance, routes: &self.routes })
    }

    /// Number of tasks visited.
    pub fn tasks_visited(&self) -> usize {
        self.routes.iter().map(Vec::len).sum()
    }
}

impl Trace {
    /// Parses a `c2t-trace/1` document.
    pub fn from_json(text: &str) -> Result<Self, PlanError> {
        expect_format(text, TRACE_FORMAT)?;
        let file: TraceFileIn = parse_with_path(text)?;
        Ok(file.trace)
    }

    /// Writes the trace as a `c2t-trace/1` document.
    pub fn to_json(&self) -> String {
        to_pretty(&TraceFileOut { format: TRACE_FORMAT, trace: self })
    }
}

fn expect_format(text: &str, expected: &str) -> Result<(), PlanError> {
    match check_format(text, expected) {
        Ok(()) => Ok(()),
        Err(FormatCheck::Json(e)) => Err(e.into()),
        Err(FormatCheck::Missing) => Err(PlanError::MissingFormat),
        Err(FormatCheck::Unknown(found)) => Err(PlanError::UnknownFormat { found }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_example_in_the_format_contract_loads() {
        let text = r#"{"format": "c2t-plan/1", "instance": "T80U4-mixed-0", "routes": [[3, 7, 12], [5, 9], []]}"#;
        let plan = Plan::from_json(text).unwrap();
        assert_eq!(plan.routes, vec![vec![3, 7, 12], vec![5, 9], vec![]]);
        assert_eq!(Plan::from_json(&plan.to_json()).unwrap(), plan);
        assert_eq!(plan.tasks_visited(), 5);
    }

    #[test]
    fn bad_plans_say_what_is_wrong() {
        let err = Plan::from_json(r#"{"format": "c2t-plan/1", "routes": [[1, -2]]}"#).unwrap_err();
        assert!(err.to_string().starts_with("routes[0][1]: line 1"), "{err}");
        let err = Plan::from_json(r#"{"routes": []}"#).unwrap_err();
        assert_eq!(err, PlanError::MissingFormat);
        let err = Plan::from_json(r#"{"format": "c2t-instance/1"}"#).unwrap_err();
        assert!(matches!(err, PlanError::UnknownFormat { .. }));
    }

    #[test]
    fn a_trace_round_trips_and_yields_its_plan() {
        let trace = Trace {
            instance: "x".into(),
            perception_radius: Some(0.3),
            initially_known: vec![1],
            plan: Plan { instance: "x".into(), routes: vec![vec![1]] },
            rounds: vec![RoundTrace {
                round: 1,
                assignments: vec![(0, 1)],
                completed: vec![1],
                newly_known: vec![],
                uavs: vec![UavSnapshot { node: 1, pos: [0.5, 0.5], remaining: 1.0, returned: false }],
            }],
            reward: 1.0,
        };
        let text = trace.to_json();
        assert!(text.contains("\"format\": \"c2t-trace/1\""));
        assert_eq!(Trace::from_json(&text).unwrap(), trace);
        assert_eq!(Plan::from_plan_or_trace_json(&text).unwrap(), trace.plan);
    }
}
