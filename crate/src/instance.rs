//! Problem instances and their `c2t-instance/1` JSON form (see `docs/FORMAT.md`).
//!
//! An [`Instance`] can only be built through [`Instance::new`] or [`Instance::from_json`],
//! both of which validate, so every other module may rely on its invariants: node 0 is
//! the base, tasks are nodes `1..=m`, coordinates are finite and inside the unit square,
//! rewards are finite and non-negative, ranges are finite and positive, there is at least
//! one UAV, and the dependencies form a DAG over tasks without duplicates.

use glam::DVec2;
use serde::{Deserialize, Serialize};

use crate::json::{parse_with_path, JsonError};

/// The value of the `format` field of an instance file.
pub const INSTANCE_FORMAT: &str = "c2t-instance/1";

/// The tolerance on range checks shared by the MDP and the validator (`docs/FORMAT.md`).
pub const RANGE_TOLERANCE: f64 = 1e-9;

/// Node index of the base station.
pub const BASE: usize = 0;

/// A task: where it is and what completing it is worth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Task {
    pub pos: DVec2,
    pub reward: f64,
}

/// A UAV of the team, described by its maximum flight distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uav {
    pub range: f64,
}

/// A validated problem instance.
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    name: String,
    base: DVec2,
    tasks: Vec<Task>,
    dependencies: Vec<(usize, usize)>,
    uavs: Vec<Uav>,
    /// `prerequisites[j]` lists the direct prerequisites of node `j` (empty for the base).
    prerequisites: Vec<Vec<usize>>,
    /// `successors[i]` lists the direct dependents of node `i` (empty for the base).
    successors: Vec<Vec<usize>>,
}

/// Why an instance was rejected. Every variant says where the problem is.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InstanceError {
    #[error(transparent)]
    Json(#[from] JsonError),
    #[error("missing `format` field: expected \"{INSTANCE_FORMAT}\"")]
    MissingFormat,
    #[error("unknown format {found:?}: expected \"{INSTANCE_FORMAT}\"")]
    UnknownFormat { found: String },
    #[error("{field}: coordinate {value} is not a finite number")]
    NonFiniteCoordinate { field: String, value: f64 },
    #[error("{field}: point ({x}, {y}) lies outside the unit square [0, 1]^2")]
    OutsideUnitSquare { field: String, x: f64, y: f64 },
    #[error("tasks[{index}].reward: {value} must be finite and not negative (task {})", index + 1)]
    BadReward { index: usize, value: f64 },
    #[error("uavs[{index}].range: {value} must be finite and positive")]
    BadRange { index: usize, value: f64 },
    #[error("uavs: the instance has no UAVs; at least one is needed")]
    NoUavs,
    #[error("dependencies[{index}]: task id {id} is out of range; task ids are 1..={tasks}")]
    TaskIdOutOfRange { index: usize, id: i64, tasks: usize },
    #[error("dependencies[{index}]: [{prerequisite}, {dependent}] involves the base (node 0), which takes no part in dependencies")]
    DependencyOnBase { index: usize, prerequisite: i64, dependent: i64 },
    #[error("dependencies[{index}]: task {task} depends on itself")]
    SelfDependency { index: usize, task: usize },
    #[error("dependencies[{index}]: [{prerequisite}, {dependent}] repeats dependencies[{first}]")]
    DuplicateDependency { index: usize, first: usize, prerequisite: usize, dependent: usize },
    #[error("dependencies: cycle {}", format_cycle(cycle))]
    Cycle { cycle: Vec<usize> },
}

fn format_cycle(cycle: &[usize]) -> String {
    let mut text: Vec<String> = cycle.iter().map(|t| format!("task {t}")).collect();
    if let Some(first) = cycle.first() {
        text.push(format!("task {first}"));
    }
    text.join(" -> ")
}

/// The JSON shape of an instance file; validated into an [`Instance`].
#[derive(Debug, Serialize, Deserialize)]
struct InstanceFile {
    format: String,
    #[serde(default)]
    name: String,
    base: [f64; 2],
    tasks: Vec<TaskFile>,
    #[serde(default)]
    dependencies: Vec<[i64; 2]>,
    uavs: Vec<UavFile>,
}

#[derive(Debug, Serialize, Deserialize)]
struct TaskFile {
    pos: [f64; 2],
    reward: f64,
}

#[derive(Debug, Serialize, Deserialize)]
struct UavFile {
    range: f64,
}

/// Only the `format` field, read first so that a file of the wrong kind gets a message
/// about its kind rather than about the first field it happens to lack.
#[derive(Debug, Deserialize)]
struct FormatProbe {
    format: Option<serde_json::Value>,
}

/// Checks the `format` field of a JSON document against the one expected.
pub(crate) fn check_format(text: &str, expected: &str) -> Result<(), FormatCheck> {
    let probe: FormatProbe = parse_with_path(text).map_err(FormatCheck::Json)?;
    match probe.format {
        None => Err(FormatCheck::Missing),
        Some(serde_json::Value::String(found)) if found == expected => Ok(()),
        Some(serde_json::Value::String(found)) => Err(FormatCheck::Unknown(found)),
        Some(other) => Err(FormatCheck::Unknown(other.to_string())),
    }
}

pub(crate) enum FormatCheck {
    Json(JsonError),
    Missing,
    Unknown(String),
}

impl Instance {
    /// Builds and validates an instance. Task ids in `dependencies` are 1-based, as in
    /// the file format.
    pub fn new(
        name: impl Into<String>,
        base: DVec2,
        tasks: Vec<Task>,
        dependencies: Vec<(usize, usize)>,
        uavs: Vec<Uav>,
    ) -> Result<Self, InstanceError> {
        let raw: Vec<[i64; 2]> = dependencies
            .iter()
            .map(|&(a, b)| [i64::try_from(a).unwrap_or(i64::MAX), i64::try_from(b).unwrap_or(i64::MAX)])
            .collect();
        Self::validated(name.into(), base, tasks, &raw, uavs)
    }

    /// Parses and validates a `c2t-instance/1` document.
    pub fn from_json(text: &str) -> Result<Self, InstanceError> {
        match check_format(text, INSTANCE_FORMAT) {
            Ok(()) => {}
            Err(FormatCheck::Json(e)) => return Err(e.into()),
            Err(FormatCheck::Missing) => return Err(InstanceError::MissingFormat),
            Err(FormatCheck::Unknown(found)) => return Err(InstanceError::UnknownFormat { found }),
        }
        let file: InstanceFile = parse_with_path(text)?;
        let tasks = file.tasks.iter().map(|t| Task { pos: DVec2::from_array(t.pos), reward: t.reward }).collect();
        let uavs = file.uavs.iter().map(|u| Uav { range: u.range }).collect();
        Self::validated(file.name, DVec2::from_array(file.base), tasks, &file.dependencies, uavs)
    }

    /// Writes the instance as a pretty-printed `c2t-instance/1` document.
    pub fn to_json(&self) -> String {
        let file = InstanceFile {
            format: INSTANCE_FORMAT.to_string(),
            name: self.name.clone(),
            base: self.base.to_array(),
            tasks: self.tasks.iter().map(|t| TaskFile { pos: t.pos.to_array(), reward: t.reward }).collect(),
            dependencies: self.dependencies.iter().map(|&(a, b)| [a as i64, b as i64]).collect(),
            uavs: self.uavs.iter().map(|u| UavFile { range: u.range }).collect(),
        };
        let mut text = serde_json::to_string_pretty(&file).expect("an instance always serializes");
        text.push('\n');
        text
    }

    fn validated(
        name: String,
        base: DVec2,
        tasks: Vec<Task>,
        dependencies: &[[i64; 2]],
        uavs: Vec<Uav>,
    ) -> Result<Self, InstanceError> {
        check_point("base", base)?;
        for (index, task) in tasks.iter().enumerate() {
            check_point(&format!("tasks[{index}].pos"), task.pos)?;
            if !task.reward.is_finite() || task.reward < 0.0 {
                return Err(InstanceError::BadReward { index, value: task.reward });
            }
        }
        if uavs.is_empty() {
            return Err(InstanceError::NoUavs);
        }
        for (index, uav) in uavs.iter().enumerate() {
            if !uav.range.is_finite() || uav.range <= 0.0 {
                return Err(InstanceError::BadRange { index, value: uav.range });
            }
        }
        let m = tasks.len();
        let mut edges = Vec::with_capacity(dependencies.len());
        let mut seen = std::collections::HashMap::with_capacity(dependencies.len());
        for (index, &[prerequisite, dependent]) in dependencies.iter().enumerate() {
            if prerequisite == 0 || dependent == 0 {
                return Err(InstanceError::DependencyOnBase { index, prerequisite, dependent });
            }
            for id in [prerequisite, dependent] {
                if id < 0 || id as u64 > m as u64 {
                    return Err(InstanceError::TaskIdOutOfRange { index, id, tasks: m });
                }
            }
            let (a, b) = (prerequisite as usize, dependent as usize);
            if a == b {
                return Err(InstanceError::SelfDependency { index, task: a });
            }
            if let Some(&first) = seen.get(&(a, b)) {
                return Err(InstanceError::DuplicateDependency { index, first, prerequisite: a, dependent: b });
            }
            seen.insert((a, b), index);
            edges.push((a, b));
        }
        let mut prerequisites = vec![Vec::new(); m + 1];
        let mut successors = vec![Vec::new(); m + 1];
        for &(a, b) in &edges {
            prerequisites[b].push(a);
            successors[a].push(b);
        }
        if let Some(cycle) = find_cycle(&successors) {
            return Err(InstanceError::Cycle { cycle });
        }
        Ok(Self { name, base, tasks, dependencies: edges, uavs, prerequisites, successors })
    }

    /// The instance's name (may be empty).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Position of the base station (node 0).
    pub fn base(&self) -> DVec2 {
        self.base
    }

    /// The tasks; task id `k` is `tasks()[k - 1]`.
    pub fn tasks(&self) -> &[Task] {
        &self.tasks
    }

    /// The UAVs, in instance order.
    pub fn uavs(&self) -> &[Uav] {
        &self.uavs
    }

    /// Dependencies as `(prerequisite, dependent)` task ids, in file order.
    pub fn dependencies(&self) -> &[(usize, usize)] {
        &self.dependencies
    }

    /// Number of tasks `m`.
    pub fn num_tasks(&self) -> usize {
        self.tasks.len()
    }

    /// Number of nodes `m + 1` (the base and the tasks).
    pub fn num_nodes(&self) -> usize {
        self.tasks.len() + 1
    }

    /// Number of UAVs `n`.
    pub fn num_uavs(&self) -> usize {
        self.uavs.len()
    }

    /// Position of a node (0 is the base). Panics on an out-of-range node, which is a
    /// programming error: node ids from outside are checked before they get here.
    pub fn pos(&self, node: usize) -> DVec2 {
        if node == BASE {
            self.base
        } else {
            self.tasks[node - 1].pos
        }
    }

    /// Reward of a node (0 for the base).
    pub fn reward(&self, node: usize) -> f64 {
        if node == BASE {
            0.0
        } else {
            self.tasks[node - 1].reward
        }
    }

    /// Euclidean distance between two nodes.
    pub fn distance(&self, a: usize, b: usize) -> f64 {
        self.pos(a).distance(self.pos(b))
    }

    /// Direct prerequisites of a node.
    pub fn prerequisites(&self, node: usize) -> &[usize] {
        &self.prerequisites[node]
    }

    /// Direct dependents of a node.
    pub fn successors(&self, node: usize) -> &[usize] {
        &self.successors[node]
    }

    /// Sum of all task rewards.
    pub fn total_reward(&self) -> f64 {
        // A fold from +0.0: `Sum` for floats starts at -0.0, which would print as "-0.0".
        self.tasks.iter().fold(0.0, |total, t| total + t.reward)
    }

    /// A 64-bit FNV-1a hash of the instance's JSON form: equal instances have equal
    /// fingerprints on every platform, which lets tests compare builds cheaply.
    pub fn fingerprint(&self) -> u64 {
        self.to_json()
            .bytes()
            .fold(0xcbf2_9ce4_8422_2325, |hash, byte| (hash ^ u64::from(byte)).wrapping_mul(0x100_0000_01b3))
    }

    /// A copy with another name.
    pub fn with_name(mut self, name: impl Into<String>) -> Self {
        self.name = name.into();
        self
    }
}

fn check_point(field: &str, p: DVec2) -> Result<(), InstanceError> {
    for value in [p.x, p.y] {
        if !value.is_finite() {
            return Err(InstanceError::NonFiniteCoordinate { field: field.to_string(), value });
        }
    }
    if !(0.0..=1.0).contains(&p.x) || !(0.0..=1.0).contains(&p.y) {
        return Err(InstanceError::OutsideUnitSquare { field: field.to_string(), x: p.x, y: p.y });
    }
    Ok(())
}

/// Finds a directed cycle, returned as the tasks along it in order, or `None` for a DAG.
/// Iterative depth-first search, so that long chains cannot overflow the stack.
fn find_cycle(successors: &[Vec<usize>]) -> Option<Vec<usize>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        OnPath,
        Done,
    }
    let n = successors.len();
    let mut mark = vec![Mark::New; n];
    let mut path: Vec<usize> = Vec::new();
    let mut next_child: Vec<usize> = vec![0; n];
    for start in 0..n {
        if mark[start] != Mark::New {
            continue;
        }
        mark[start] = Mark::OnPath;
        path.push(start);
        while let Some(&node) = path.last() {
            if let Some(&child) = successors[node].get(next_child[node]) {
                next_child[node] += 1;
                match mark[child] {
                    Mark::New => {
                        mark[child] = Mark::OnPath;
                        path.push(child);
                    }
                    Mark::OnPath => {
                        let at = path.iter().position(|&p| p == child).unwrap_or(0);
                        return Some(path[at..].to_vec());
                    }
                    Mark::Done => {}
                }
            } else {
                mark[node] = Mark::Done;
                path.pop();
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> Instance {
        Instance::new(
            "tiny",
            DVec2::new(0.9, 0.1),
            vec![
                Task { pos: DVec2::new(0.2, 0.2), reward: 1.0 },
                Task { pos: DVec2::new(0.4, 0.6), reward: 1.0 },
                Task { pos: DVec2::new(0.7, 0.3), reward: 2.5 },
            ],
            vec![(1, 2), (2, 3)],
            vec![Uav { range: 1.8 }, Uav { range: 2.0 }],
        )
        .unwrap()
    }

    #[test]
    fn json_round_trip_is_exact() {
        let instance = tiny();
        let text = instance.to_json();
        assert!(text.contains("\"format\": \"c2t-instance/1\""));
        assert_eq!(Instance::from_json(&text).unwrap(), instance);
    }

    #[test]
    fn the_example_in_the_format_contract_loads() {
        let text = r#"{
          "format": "c2t-instance/1",
          "name": "T80U4-mixed-0",
          "base": [0.93, 0.11],
          "tasks": [{"pos": [0.41, 0.52], "reward": 1.0}, {"pos": [0.1, 0.2], "reward": 1.0},
                    {"pos": [0.3, 0.2], "reward": 1.0}, {"pos": [0.6, 0.2], "reward": 1.0},
                    {"pos": [0.5, 0.5], "reward": 1.0}],
          "dependencies": [[1, 5], [2, 5]],
          "uavs": [{"range": 1.8}]
        }"#;
        let instance = Instance::from_json(text).unwrap();
        assert_eq!(instance.num_nodes(), 6);
        assert_eq!(instance.prerequisites(5), &[1, 2]);
        assert_eq!(instance.successors(1), &[5]);
        assert_eq!(instance.pos(0), DVec2::new(0.93, 0.11));
        assert_eq!(instance.reward(0), 0.0);
    }

    #[test]
    fn a_cycle_is_named_by_its_tasks() {
        let err = Instance::new(
            "c",
            DVec2::ZERO,
            vec![Task { pos: DVec2::ZERO, reward: 1.0 }; 4],
            vec![(1, 2), (2, 3), (3, 4), (4, 2)],
            vec![Uav { range: 1.0 }],
        )
        .unwrap_err();
        assert_eq!(err, InstanceError::Cycle { cycle: vec![2, 3, 4] });
        assert_eq!(err.to_string(), "dependencies: cycle task 2 -> task 3 -> task 4 -> task 2");
    }

    #[test]
    fn deep_chains_do_not_overflow_the_stack() {
        let m = 100_000;
        let tasks = vec![Task { pos: DVec2::splat(0.5), reward: 1.0 }; m];
        let deps = (1..m).map(|k| (k, k + 1)).collect();
        assert!(Instance::new("chain", DVec2::ZERO, tasks, deps, vec![Uav { range: 1.0 }]).is_ok());
    }
}
