//! A bare wasm module (no wasm-bindgen) that exposes the generator and the greedy policy
//! through a few `extern "C"` functions, so that Node.js can compare their output in wasm
//! with the native command line's, byte for byte. Only tests use it.

use std::cell::RefCell;

use c2t::{generate, solve, EnvOptions, GeneratorConfig, Solver, Structure};

thread_local! {
    static OUTPUT: RefCell<Vec<u8>> = const { RefCell::new(Vec::new()) };
}

fn set_output(text: String) -> u32 {
    OUTPUT.with(|o| {
        *o.borrow_mut() = text.into_bytes();
        o.borrow().len() as u32
    })
}

/// Pointer to the text written by the last call.
#[no_mangle]
pub extern "C" fn output_ptr() -> *const u8 {
    OUTPUT.with(|o| o.borrow().as_ptr())
}

fn run(structure: u32, tasks: u32, uavs: u32, range: f64, seed: u64, plan: bool) -> String {
    let Some(&structure) = Structure::ALL.get(structure as usize) else {
        return "error: no such structure".into();
    };
    let config = GeneratorConfig::new(structure, tasks as usize, uavs as usize, range);
    let instance = match generate(&config, seed, 0) {
        Ok(instance) => instance,
        Err(e) => return format!("error: {e}"),
    };
    if !plan {
        return instance.to_json();
    }
    match solve(&instance, EnvOptions::default(), &Solver::Greedy) {
        Ok(outcome) => outcome.plan.to_json(),
        Err(e) => format!("error: {e}"),
    }
}

/// Generates instance 0 of the batch `seed` and returns the length of its JSON text.
/// `structure` indexes `Structure::ALL` (mixed, divergent, convergent, long-chain).
#[no_mangle]
pub extern "C" fn generate_instance(structure: u32, tasks: u32, uavs: u32, range: f64, seed: u64) -> u32 {
    set_output(run(structure, tasks, uavs, range, seed, false))
}

/// Solves that instance with the greedy policy and returns the length of the plan's JSON.
#[no_mangle]
pub extern "C" fn greedy_plan(structure: u32, tasks: u32, uavs: u32, range: f64, seed: u64) -> u32 {
    set_output(run(structure, tasks, uavs, range, seed, true))
}
