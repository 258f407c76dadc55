//! Data-driven cases from `tests/fixtures`: every rejected instance with the message it
//! must get, every valid instance, and plans with the violations they must be charged.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use c2t::{rollout, validate, EnvOptions, GreedyPolicy, Instance, Plan};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures")
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn json_files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".json") && n != "expected.json")
        .collect();
    names.sort();
    names
}

#[test]
fn every_invalid_instance_gets_its_message() {
    let dir = fixtures().join("instances/invalid");
    let expected: BTreeMap<String, String> = serde_json::from_str(&read(&dir.join("expected.json"))).unwrap();
    let files = json_files(&dir);
    assert_eq!(files, expected.keys().cloned().collect::<Vec<_>>(), "each fixture needs an expected message");
    for (file, message) in &expected {
        let error = Instance::from_json(&read(&dir.join(file))).expect_err(file).to_string();
        assert!(error.contains(message.as_str()), "{file}: got {error:?}, expected it to contain {message:?}");
    }
}

#[test]
fn every_valid_instance_loads_round_trips_and_solves() {
    let dir = fixtures().join("instances/valid");
    for file in json_files(&dir) {
        let instance = Instance::from_json(&read(&dir.join(&file))).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert_eq!(Instance::from_json(&instance.to_json()).unwrap(), instance, "{file}");
        let outcome = rollout(&instance, EnvOptions::default(), &mut GreedyPolicy).unwrap();
        assert!(validate(&instance, &outcome.plan).is_valid(), "{file}");
    }
}

#[derive(serde::Deserialize)]
struct PlanCases {
    instance: String,
    cases: BTreeMap<String, Vec<String>>,
}

#[test]
fn plans_are_charged_with_exactly_their_violations() {
    let dir = fixtures().join("plans");
    let cases: PlanCases = serde_json::from_str(&read(&dir.join("expected.json"))).unwrap();
    assert_eq!(json_files(&dir), cases.cases.keys().cloned().collect::<Vec<_>>());
    let instance = Instance::from_json(&read(&dir.join(&cases.instance))).unwrap();
    for (file, expected) in &cases.cases {
        let plan = Plan::from_json(&read(&dir.join(file))).unwrap();
        let found: Vec<String> = validate(&instance, &plan).violations.iter().map(|v| v.to_string()).collect();
        assert_eq!(found.len(), expected.len(), "{file}: {found:?}");
        for (f, e) in found.iter().zip(expected) {
            assert!(f.starts_with(e.as_str()), "{file}: {f:?} should start with {e:?}");
        }
    }
}

/// The browser tests (web/tests/browser.rs) compare the wasm generator with this file, so
/// it must stay what the native generator writes.
#[test]
fn the_wasm_fixture_is_what_the_native_generator_writes() {
    let instance = c2t::generate(&c2t::Preset::find("T20U2").unwrap().config(), 7, 0).unwrap();
    assert_eq!(read(&fixtures().join("wasm/T20U2-seed-7.json")), instance.to_json());
}
