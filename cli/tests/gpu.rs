//! The policy network on a GPU through wgpu (feature `wgpu`): the same greedy plans as on
//! the CPU, and training runs there too.
//!
//! These tests need a wgpu adapter, so they are ignored unless asked for:
//! `scripts/test-gpu.sh` runs them with `--ignored` (pointing wgpu at Chromium's
//! SwiftShader, a Vulkan driver on the CPU, where the machine has no GPU), and then a
//! machine where no adapter opens fails them. `scripts/test.sh` does not build them.
#![cfg(feature = "wgpu")]

use std::process::Command;

use burn::prelude::*;
use c2t::model::backend::DeviceChoice;
use c2t::model::decode::{Decoding, Selection};
use c2t::model::store::from_bytes;
use c2t::{EnvOptions, Instance};

include!("../../models/shipped.rs");

const MODEL: &[u8] = include_bytes!(concat!("../../", shipped_model!()));
const INSTANCE: &str = include_str!("../../tests/fixtures/wasm/T20U2-seed-7.json");

/// The GPU; a test asked to run without one fails, saying why.
fn gpu() -> Device {
    DeviceChoice::Gpu.open().unwrap_or_else(|e| panic!("the GPU tests need a wgpu adapter: {e}"))
}

#[test]
#[ignore = "needs a wgpu adapter: scripts/test-gpu.sh runs it"]
fn cpu_and_wgpu_give_the_same_greedy_plan() {
    let gpu = gpu();
    let instance = Instance::from_json(INSTANCE).unwrap();
    let mut outcomes = Vec::new();
    for device in [Device::flex(), gpu] {
        let (header, network) = from_bytes(MODEL, &device).unwrap();
        let decoded = Decoding::new(&network, &header.config, &device).run(&[&instance]).unwrap();
        let log_prob: Vec<f32> = decoded.log_probs.into_data().convert::<f32>().try_to_vec::<f32>().unwrap();
        outcomes.push((decoded.rollouts[0].plan.clone(), log_prob[0]));
    }
    assert_eq!(outcomes[0].0, outcomes[1].0, "the CPU and the GPU chose different plans");
    assert!(
        (outcomes[0].1 - outcomes[1].1).abs() < 1e-3,
        "log-probabilities {} (CPU) and {} (GPU)",
        outcomes[0].1,
        outcomes[1].1
    );
    assert!(c2t::validate(&instance, &outcomes[1].0).is_valid());
}

#[test]
#[ignore = "needs a wgpu adapter: scripts/test-gpu.sh runs it"]
fn training_runs_on_the_gpu() {
    gpu();
    let dir = std::env::temp_dir().join(format!("c2t-gpu-train-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("config.toml");
    std::fs::write(
        &config,
        "epochs = 1\ninstances_per_epoch = 8\nbatch_size = 4\nvalidation_instances = 4\n\n[model]\nd_model = 16\nn_heads = 2\nd_ff = 32\nn_layers = 1\n\n[[data]]\nstructure = \"mixed\"\ntasks = 6\nuavs = 2\nrange = 1.8\n",
    )
    .unwrap();
    let out = dir.join("run");
    let run = Command::new(env!("CARGO_BIN_EXE_c2t"))
        .args(["train", "--device", "gpu", "--config", config.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let model = std::fs::read(out.join("model.c2t")).unwrap();
    assert!(from_bytes(&model, &Device::flex()).is_ok(), "a model trained on the GPU loads on the CPU");
}
