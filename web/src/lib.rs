//! The browser facade of c2t: wasm-bindgen bindings over the core and the policy network.
//!
//! Every function here converts between plain JavaScript objects and the core's types
//! and calls one function of the core; none of them decides anything about instances or
//! plans. Objects cross the boundary in the shapes of `docs/FORMAT.md` (`c2t-instance/1`,
//! `c2t-plan/1`, `c2t-trace/1`), converted by serde-wasm-bindgen, so the page reads and
//! writes the same files as the command line. Errors are `Error` objects whose message is
//! the core's own, with the path of the offending field.
//!
//! With the `model` feature (the default) it also has [`Planner`], the policy network:
//! that build is the planning worker's. Without it, the core alone is the page's main
//! thread's build, a tenth of the size.
//!
//! Natively this crate is empty: it exists only for `wasm32-unknown-unknown`.
#![cfg(target_arch = "wasm32")]

#[cfg(feature = "model")]
mod planner;
#[cfg(feature = "model")]
pub use planner::Planner;

use c2t::generator::{GeneratorConfig, Structure, PRESETS};
use c2t::search::SearchOptions;
use c2t::{EnvOptions, Instance, Plan, Rollout, Solver};
use serde::{Deserialize, Serialize};
use wasm_bindgen::prelude::*;

unsafe extern "C" {
    /// The constructors the linker gathers (cubecl registers its IR types through
    /// `inventory`, which uses them).
    fn __wasm_call_ctors();
}

/// Runs once when the module is instantiated. Calling the constructors here, once, also
/// tells the linker not to wrap every export in a call to them: without it, each call
/// into the module (every allocation across the boundary included) ran all of cubecl's
/// registrations again, which made planning some fifteen times slower.
/// Tests, which do not run the start function, call it themselves; later calls do nothing.
#[wasm_bindgen(start)]
pub fn start() {
    static CONSTRUCTED: std::sync::Once = std::sync::Once::new();
    // SAFETY: run once, before the module plans anything; the constructors only register
    // static items.
    CONSTRUCTED.call_once(|| unsafe { __wasm_call_ctors() });
    console_error_panic_hook::set_once();
}

fn error(message: impl std::fmt::Display) -> JsError {
    JsError::new(&message.to_string())
}

/// Converts to a plain object (maps as objects, 64-bit integers as numbers).
fn to_js<T: Serialize + ?Sized>(value: &T) -> Result<JsValue, JsError> {
    value.serialize(&serde_wasm_bindgen::Serializer::json_compatible()).map_err(error)
}

fn from_js<T: for<'de> Deserialize<'de>>(value: JsValue, what: &str) -> Result<T, JsError> {
    serde_wasm_bindgen::from_value(value).map_err(|e| error(format!("{what}: {e}")))
}

/// A file's JSON text as a plain object.
fn json_to_js(text: &str) -> Result<JsValue, JsError> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(error)?;
    to_js(&value)
}

/// A plain object as JSON text, for the core's loaders (which check it and name the path
/// of any bad field).
fn js_to_json(value: JsValue, what: &str) -> Result<String, JsError> {
    let value: serde_json::Value = from_js(value, what)?;
    Ok(value.to_string())
}

fn instance_from_js(value: JsValue) -> Result<Instance, JsError> {
    Instance::from_json(&js_to_json(value, "instance")?).map_err(|e| error(format!("instance: {e}")))
}

fn plan_from_js(value: JsValue) -> Result<Plan, JsError> {
    Plan::from_json(&js_to_json(value, "plan")?).map_err(|e| error(format!("plan: {e}")))
}

/// A seed given as a JavaScript number: a whole number in `0..2^53`.
fn seed_from(seed: f64) -> Result<u64, JsError> {
    if seed.is_finite() && seed >= 0.0 && seed.fract() == 0.0 && seed <= 9_007_199_254_740_991.0 {
        Ok(seed as u64)
    } else {
        Err(error(format!("seed must be a whole number from 0 to 2^53 - 1, got {seed}")))
    }
}

/// The paper's presets: `[{name, structure, tasks, uavs, range}]`.
#[wasm_bindgen]
pub fn presets() -> Result<JsValue, JsError> {
    #[derive(Serialize)]
    struct PresetView {
        name: &'static str,
        structure: &'static str,
        tasks: usize,
        uavs: usize,
        range: f64,
    }
    let views: Vec<PresetView> = PRESETS
        .iter()
        .map(|p| PresetView {
            name: p.name,
            structure: p.structure.name(),
            tasks: p.tasks,
            uavs: p.uavs,
            range: p.range,
        })
        .collect();
    to_js(&views)
}

/// Generates an instance as `c2t generate --structure S --tasks T --uavs U --range R
/// --seed SEED` does (instance index 0 of the seed).
#[wasm_bindgen]
pub fn generate(structure: &str, tasks: usize, uavs: usize, range: f64, seed: f64) -> Result<JsValue, JsError> {
    let structure = Structure::parse(structure).map_err(error)?;
    let config = GeneratorConfig::new(structure, tasks, uavs, range);
    let instance = c2t::generate(&config, seed_from(seed)?, 0).map_err(error)?;
    json_to_js(&instance.to_json())
}

/// Reads a `c2t-instance/1` file's text; the error names the line, column or field.
#[wasm_bindgen(js_name = parseInstance)]
pub fn parse_instance(text: &str) -> Result<JsValue, JsError> {
    let instance = Instance::from_json(text).map_err(error)?;
    json_to_js(&instance.to_json())
}

/// Checks an instance object (for instance one drawn by hand) and returns it as the core
/// writes it; the error says what is wrong, such as the tasks of a dependency cycle.
#[wasm_bindgen(js_name = checkInstance)]
pub fn check_instance(instance: JsValue) -> Result<JsValue, JsError> {
    json_to_js(&instance_from_js(instance)?.to_json())
}

/// The `c2t-instance/1` text of an instance object, as the command line writes it.
#[wasm_bindgen(js_name = instanceJson)]
pub fn instance_json(instance: JsValue) -> Result<String, JsError> {
    Ok(instance_from_js(instance)?.to_json())
}

/// The `c2t-plan/1` text of a plan object.
#[wasm_bindgen(js_name = planJson)]
pub fn plan_json(plan: JsValue) -> Result<String, JsError> {
    Ok(plan_from_js(plan)?.to_json())
}

/// A plan with what the page shows of it: `{plan, trace, report}` (a model's plan adds its
/// `source` and `inspection`).
#[derive(Serialize)]
struct Planned<'a> {
    plan: serde_json::Value,
    trace: serde_json::Value,
    report: &'a c2t::Report,
}

fn planned(instance: &Instance, rollout: &Rollout) -> Result<JsValue, JsError> {
    let report = c2t::validate(instance, &rollout.plan);
    let plan = serde_json::from_str(&rollout.plan.to_json()).map_err(error)?;
    let trace = serde_json::from_str(&rollout.trace.to_json()).map_err(error)?;
    to_js(&Planned { plan, trace, report: &report })
}

/// Reads a `c2t-plan/1` or `c2t-trace/1` file for an instance, checks it with the
/// validator, and returns `{plan, trace, report}`. A plan that breaks a rule is refused
/// with every violation listed.
/// Every task's status before round `round` (from 1; the plan's rounds plus one is the
/// state after it) of a plan for an instance, with full information: what
/// `c2t::explain::task_statuses` says, entry `j - 1` for task `j`, each an object with a
/// `state` of `done` (`uav`, `round`), `taken` (`uav`), `open` (`uavs`) or `held`
/// (`reasons`, each with the MDP's `reason`: `locked`, `out_of_range`, `returned`, ...).
#[wasm_bindgen(js_name = explainRound)]
pub fn explain_round(instance: JsValue, plan: JsValue, round: usize) -> Result<JsValue, JsError> {
    let instance = instance_from_js(instance)?;
    let plan = plan_from_js(plan)?;
    to_js(&c2t::explain::task_statuses(&instance, &plan, EnvOptions::default(), round).map_err(error)?)
}

/// An error naming every rule `plan` breaks on `instance`, after `what`, if it breaks any.
fn check_fits(instance: &Instance, plan: &Plan, what: &str) -> Result<(), JsError> {
    let report = c2t::validate(instance, plan);
    if report.is_valid() {
        return Ok(());
    }
    let violations: Vec<String> = report.violations.iter().map(|v| v.to_string()).collect();
    Err(error(format!("{what}the plan does not fit this instance: {}", violations.join("; "))))
}

#[wasm_bindgen(js_name = importPlan)]
pub fn import_plan(instance: JsValue, text: &str) -> Result<JsValue, JsError> {
    let instance = instance_from_js(instance)?;
    let plan = Plan::from_plan_or_trace_json(text).map_err(error)?;
    check_fits(&instance, &plan, "")?;
    let env = c2t::replay(&instance, &plan, EnvOptions::default()).map_err(error)?;
    planned(&instance, &Rollout::of(&env))
}

/// What [`solve`] is asked to do.
#[derive(Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
struct SolveRequest {
    /// `greedy`, `random` or `search`.
    solver: String,
    #[serde(default)]
    seed: f64,
    /// The search's time limit, in milliseconds.
    #[serde(default = "default_time_limit")]
    time_limit_ms: f64,
    /// The plan the search starts from (a model's, say) instead of the greedy heuristic's;
    /// only for `search`, and it must fit the instance. The search keeps it unless it finds
    /// a better one.
    #[serde(default)]
    start: Option<serde_json::Value>,
}

fn default_time_limit() -> f64 {
    2000.0
}

/// Plans with a classical solver: `{solver: "greedy" | "random" | "search", seed,
/// timeLimitMs, start}`. The search starts from `start` (a plan) when given, else from the
/// greedy heuristic's plan, calls `progress({iteration, bestReward, elapsedMs})` now and
/// then and stops at its time limit. Returns `{plan, trace, report}`.
#[wasm_bindgen]
pub fn solve(instance: JsValue, request: JsValue, progress: Option<js_sys::Function>) -> Result<JsValue, JsError> {
    let instance = instance_from_js(instance)?;
    let request: SolveRequest = from_js(request, "solve request")?;
    let seed = seed_from(request.seed)?;
    let start = match (&request.start, request.solver.as_str()) {
        (None, _) => None,
        (Some(plan), "search") => {
            let plan = Plan::from_json(&plan.to_string()).map_err(|e| error(format!("start: {e}")))?;
            check_fits(&instance, &plan, "start: ")?;
            Some(plan)
        }
        (Some(_), other) => return Err(error(format!("start: only the search starts from a plan, not {other:?}"))),
    };
    let solver = match request.solver.as_str() {
        "greedy" => Solver::Greedy,
        "random" => Solver::Random(seed),
        "search" => Solver::Search(SearchOptions { iterations: usize::MAX, seed, ..Default::default() }, start),
        other => {
            return Err(error(format!(
                "unknown solver {other:?}: expected greedy, random or search (the model plans through Planner)"
            )))
        }
    };
    if !(request.time_limit_ms.is_finite() && request.time_limit_ms > 0.0) {
        return Err(error("timeLimitMs must be a positive number of milliseconds"));
    }
    let started = js_sys::Date::now();
    let mut last_report = started;
    let mut keep_going = |p: c2t::search::SearchProgress| {
        let now = js_sys::Date::now();
        if let Some(callback) = &progress {
            if now - last_report >= 100.0 {
                last_report = now;
                #[derive(Serialize)]
                #[serde(rename_all = "camelCase")]
                struct Progress {
                    iteration: usize,
                    best_reward: f64,
                    elapsed_ms: f64,
                }
                if let Ok(value) =
                    to_js(&Progress { iteration: p.iteration, best_reward: p.best_reward, elapsed_ms: now - started })
                {
                    // A failing progress callback must not lose the plan: ignore it.
                    let _ = callback.call1(&JsValue::NULL, &value);
                }
            }
        }
        now - started < request.time_limit_ms
    };
    let rollout = c2t::solve_with_stop(&instance, EnvOptions::default(), &solver, &mut keep_going).map_err(error)?;
    planned(&instance, &rollout)
}
