//! Feeds arbitrary text to the plan (or trace) loader.
//!
//! Whatever `Plan::from_plan_or_trace_json` accepts is checked against a fixed small
//! instance by the validator and replayed through the MDP. Neither may panic, and the two
//! must agree: a plan replays exactly when the validator passes it, and then to the
//! validator's reward and routes.
#![no_main]

use std::sync::OnceLock;

use c2t::{replay, validate, EnvOptions, Instance, Plan};
use libfuzzer_sys::fuzz_target;

/// Base in the middle; eight tasks with a diamond of dependencies and a chain,
///
/// 1 -> 2 -> 3 -> 6, 1 -> 4 -> 5 -> 6, and 7 -> 8,
///
/// task 7 on the base and worth nothing, and three UAVs, the last of which cannot reach
/// the far tasks and come back.
const FIXED_INSTANCE: &str = r#"{
  "format": "c2t-instance/1",
  "name": "fuzz-fixed",
  "base": [0.5, 0.5],
  "tasks": [
    {"pos": [0.6, 0.5], "reward": 1.0},
    {"pos": [0.7, 0.6], "reward": 0.5},
    {"pos": [0.9, 0.9], "reward": 2.0},
    {"pos": [0.4, 0.3], "reward": 1.0},
    {"pos": [0.2, 0.2], "reward": 0.25},
    {"pos": [0.1, 0.9], "reward": 3.0},
    {"pos": [0.5, 0.5], "reward": 0.0},
    {"pos": [1.0, 0.0], "reward": 1.5}
  ],
  "dependencies": [[1, 2], [2, 3], [3, 6], [1, 4], [4, 5], [5, 6], [7, 8]],
  "uavs": [{"range": 2.5}, {"range": 1.2}, {"range": 0.5}]
}"#;

fn instance() -> &'static Instance {
    static INSTANCE: OnceLock<Instance> = OnceLock::new();
    INSTANCE.get_or_init(|| Instance::from_json(FIXED_INSTANCE).expect("the fixed fuzz instance is valid"))
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(plan) = Plan::from_plan_or_trace_json(text) else { return };
    let instance = instance();
    let report = validate(instance, &plan);
    let replayed = replay(instance, &plan, EnvOptions::default());
    assert_eq!(
        report.is_valid(),
        replayed.is_ok(),
        "the validator says {:?} and replay {:?} of {plan:?}",
        report.violations,
        replayed.as_ref().err()
    );
    if report.is_valid() {
        let env = replayed.unwrap_or_else(|e| panic!("the validator passes {plan:?} but replay fails: {e}"));
        assert_eq!(env.reward(), report.metrics.reward, "replay and validator disagree on the reward of {plan:?}");
        assert_eq!(env.plan().routes, plan.routes, "replay flew other routes than {plan:?}");
    }
});
