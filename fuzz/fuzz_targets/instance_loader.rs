//! Feeds arbitrary bytes to the instance loader.
//!
//! Whatever `Instance::from_json` accepts must write back to an equal instance, and a
//! small enough one must give a greedy rollout whose plan the validator accepts, with the
//! same reward as the episode.
#![no_main]

use c2t::{rollout, validate, EnvOptions, GreedyPolicy, Instance};
use libfuzzer_sys::fuzz_target;

/// Above these sizes only the loader and the round trip run, to keep iterations fast.
const MAX_TASKS: usize = 300;
const MAX_UAVS: usize = 20;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(instance) = Instance::from_json(text) else { return };

    let written = instance.to_json();
    let reread = Instance::from_json(&written)
        .unwrap_or_else(|e| panic!("to_json wrote a document from_json rejects: {e}\n{written}"));
    assert_eq!(reread, instance, "the JSON round trip changed the instance\n{written}");

    if instance.num_tasks() > MAX_TASKS || instance.num_uavs() > MAX_UAVS {
        return;
    }
    let episode = rollout(&instance, EnvOptions::default(), &mut GreedyPolicy)
        .unwrap_or_else(|e| panic!("the greedy rollout failed: {e}"));
    let report = validate(&instance, &episode.plan);
    assert!(report.is_valid(), "the greedy plan breaks the rules: {:?}\n{:?}", report.violations, episode.plan);
    assert_eq!(report.metrics.reward, episode.reward, "validator and MDP disagree on the reward");
});
