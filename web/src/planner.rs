//! The policy network in the browser: a model file loaded onto WebGPU or the wasm CPU,
//! planning through the async decoder (feature `model`).

use std::cell::RefCell;
use std::rc::Rc;

use burn::prelude::Device;
use c2t::model::decode::{plan_async, Beam, InferenceOptions};
use c2t::model::store::from_bytes;
use c2t::temperature::{Temperature, TemperatureError};
use c2t::{EnvOptions, LoadedModel};
use serde::Deserialize;
use wasm_bindgen::prelude::*;

use crate::{error, from_js, instance_from_js, planned, to_js};

thread_local! {
    /// The device in use and its name. burn registers a WebGPU runtime once per page, so
    /// every model shares the first device that came up.
    static DEVICE: RefCell<Option<(Device, &'static str)>> = const { RefCell::new(None) };
}

/// The WebGPU device when asked for and the browser gives one, otherwise the CPU.
async fn device(want_webgpu: bool) -> (Device, &'static str) {
    if let Some(known) = DEVICE.with(|d| d.borrow().clone()) {
        return known;
    }
    let mut chosen = (Device::flex(), "cpu");
    if want_webgpu {
        match Device::wgpu_options().graphics_api(burn::tensor::wgpu::WgpuBackend::WebGpu).init_async().await {
            Ok(device) => chosen = (device, "webgpu"),
            Err(e) => web_sys::console::warn_1(&format!("WebGPU did not come up ({e:?}); planning on the CPU").into()),
        }
    }
    DEVICE.with(|d| *d.borrow_mut() = Some(chosen.clone()));
    chosen
}

/// A trained model, ready to plan.
#[wasm_bindgen]
pub struct Planner {
    model: Rc<LoadedModel>,
    backend: &'static str,
}

#[wasm_bindgen]
impl Planner {
    /// Loads a `.c2t` model file's bytes onto WebGPU (when `webgpu` is true and the
    /// browser gives an adapter) or the CPU.
    pub async fn load(bytes: Vec<u8>, webgpu: bool) -> Result<Planner, JsError> {
        let (device, backend) = device(webgpu).await;
        let (header, network) = from_bytes(&bytes, &device).map_err(error)?;
        Ok(Planner { model: Rc::new(LoadedModel { header, network, device }), backend })
    }

    /// The backend the model runs on: `webgpu` or `cpu`.
    #[wasm_bindgen(getter)]
    pub fn backend(&self) -> String {
        self.backend.to_string()
    }

    /// The model file's header: `{format, config, metadata}`.
    #[wasm_bindgen(getter)]
    pub fn header(&self) -> Result<JsValue, JsError> {
        to_js(&self.model.header)
    }

    /// Plans an instance: `options = {samples, temperature, symmetries, beam, inspect}`,
    /// `temperature` that of the samples (1 when left out), `beam` as `"WIDTHxEXPANSION"`
    /// (beam search with greedy rollouts). Resolves to `{plan,
    /// trace, report, source, inspection}`, where `source` says which decoding gave the
    /// kept plan and `inspection` (when asked for) is that of the plain greedy decoding.
    pub fn plan(&self, instance: JsValue, options: JsValue) -> Result<js_sys::Promise, JsError> {
        #[derive(Deserialize, Default)]
        #[serde(default, deny_unknown_fields)]
        struct PlanRequest {
            samples: usize,
            temperature: Option<f32>,
            symmetries: bool,
            beam: Option<String>,
            inspect: bool,
        }
        let instance = instance_from_js(instance)?;
        let request: PlanRequest = if options.is_undefined() || options.is_null() {
            PlanRequest::default()
        } else {
            from_js(options, "plan options")?
        };
        let beam = request.beam.as_deref().map(str::parse::<Beam>).transpose().map_err(error)?;
        let temperature = match request.temperature {
            Some(t) => Temperature::new(t).ok_or_else(|| error(TemperatureError(t.to_string())))?,
            None => Temperature::ONE,
        };
        let model = Rc::clone(&self.model);
        Ok(wasm_bindgen_futures::future_to_promise(async move {
            let inference = InferenceOptions {
                samples: request.samples,
                temperature,
                symmetries: request.symmetries,
                seed: 0,
                beam,
            };
            let planned_model = plan_async(
                &model.network,
                &model.header.config,
                &instance,
                EnvOptions::default(),
                inference,
                request.inspect,
                &model.device,
            )
            .await
            .map_err(|e| JsValue::from(error(e)))?;
            let value = planned(&instance, &planned_model.rollout).map_err(JsValue::from)?;
            js_sys::Reflect::set(&value, &"source".into(), &to_js(&planned_model.source).map_err(JsValue::from)?)?;
            if let Some(inspection) = &planned_model.inspection {
                js_sys::Reflect::set(&value, &"inspection".into(), &to_js(inspection).map_err(JsValue::from)?)?;
            }
            Ok(value)
        }))
    }
}
