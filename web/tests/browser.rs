//! The wasm build in headless Chromium (wasm-bindgen-test): the generator gives the
//! native instance for a seed, the shipped weights load from bytes, and the CPU and
//! WebGPU backends give the same greedy plan on a tiny instance.
//!
//! Run by `scripts/test.sh` with `wasm-bindgen-test-runner` and chromedriver; the browser
//! flags (WebGPU on) are in `web/webdriver.json`.
#![cfg(target_arch = "wasm32")]

use burn::prelude::Device;
use c2t::generator::{GeneratorConfig, Preset, Structure};
use c2t::model::decode::{plan_async, InferenceOptions};
use c2t::model::store::from_bytes;
use c2t::{EnvOptions, Instance};
use wasm_bindgen_test::*;

include!("../../models/shipped.rs");

wasm_bindgen_test_configure!(run_in_browser);

/// Written by `c2t generate --preset T20U2 --seed 7` (cli/tests/suite/fixtures.rs checks that
/// the native build still writes exactly this).
const NATIVE_T20U2_SEED_7: &str = include_str!("../../tests/fixtures/wasm/T20U2-seed-7.json");
/// The index's C2T-JA; its decoder normalizes with frozen statistics
/// (`frozen_decoder_statistics`).
const C2T_JA: &[u8] = include_bytes!(concat!("../../", shipped_model!()));
const AM_JOINT: &[u8] = include_bytes!("../../models/cpu-pomo-lowlr-am-joint/model.c2t");
/// The index's ablations; their decoders normalize with batch statistics.
const NO_CGA: &[u8] = include_bytes!("../../models/cpu-imitation-no-cga/model.c2t");
const NO_PHA: &[u8] = include_bytes!("../../models/cpu-imitation-no-pha/model.c2t");
const NO_CE: &[u8] = include_bytes!("../../models/cpu-imitation-no-ce/model.c2t");

#[wasm_bindgen_test]
fn the_generator_gives_the_native_instance_for_a_seed() {
    c2t_web::start();
    let instance = c2t::generate(&Preset::find("T20U2").unwrap().config(), 7, 0).unwrap();
    assert_eq!(instance.to_json(), NATIVE_T20U2_SEED_7);
    // And through the page's own entry points, as plain objects and back.
    let object = c2t_web::generate("mixed", 20, 2, 1.8, 7.0).unwrap();
    assert_eq!(c2t_web::instance_json(object).unwrap(), NATIVE_T20U2_SEED_7);
}

#[wasm_bindgen_test]
fn the_shipped_weights_load_from_bytes() {
    c2t_web::start();
    let device = Device::flex();
    let models = [
        (C2T_JA, true, true, Some(true), Some(true)),
        (AM_JOINT, false, false, Some(true), None),
        (NO_CGA, false, true, None, None),
        (NO_PHA, true, false, None, None),
        (NO_CE, true, true, None, None),
    ];
    for (bytes, cga, pha, frozen, prior) in models {
        let (header, network) = from_bytes(bytes, &device).unwrap();
        assert_eq!((header.config.use_cga, header.config.use_pha), (cga, pha));
        assert_eq!(header.config.frozen_decoder_statistics, frozen);
        assert_eq!(header.config.distance_prior, prior);
        assert_eq!(network.decoder.distance_prior().is_some(), prior == Some(true));
    }
}

fn tiny() -> Instance {
    c2t::generate(&GeneratorConfig::new(Structure::Mixed, 8, 2, 1.2), 3, 0).unwrap()
}

async fn greedy_plan(model: &[u8], device: &Device, instance: &Instance) -> c2t::Plan {
    let (header, network) = from_bytes(model, device).unwrap();
    let planned = plan_async(
        &network,
        &header.config,
        instance,
        EnvOptions::default(),
        InferenceOptions::default(),
        true,
        device,
    )
    .await
    .unwrap();
    assert!(c2t::validate(instance, &planned.rollout.plan).is_valid());
    planned.rollout.plan
}

#[wasm_bindgen_test]
async fn cpu_and_webgpu_give_the_same_greedy_plan() {
    c2t_web::start();
    let instance = tiny();
    let webgpu = Device::wgpu_options()
        .graphics_api(burn::tensor::wgpu::WgpuBackend::WebGpu)
        .init_async()
        .await
        .expect("the test browser gives a WebGPU adapter (Chromium with --enable-unsafe-webgpu)");
    // The ablation's decoder takes the other normalization path (batch statistics).
    for model in [C2T_JA, NO_CE] {
        let cpu = greedy_plan(model, &Device::flex(), &instance).await;
        let gpu = greedy_plan(model, &webgpu, &instance).await;
        assert_eq!(cpu, gpu);
        assert!(cpu.tasks_visited() > 0, "the tiny instance is not trivial");
    }
}
