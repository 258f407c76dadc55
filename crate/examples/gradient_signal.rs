//! How consistently each parameter's REINFORCE gradient points one way from batch to
//! batch, for a trained model. Adam moves a parameter by about its learning rate per step
//! only while the gradient keeps its sign; a parameter whose gradient flips from batch to
//! batch stays where it is, whatever the gradient's size. The loss is the shipped models'
//! last stage: the shared baseline over the 8 symmetries of the square.
//!
//! ```text
//! cargo run --release --features exact --example gradient_signal -- MODEL [BATCHES]
//! ```
//!
//! For each parameter (by path) it prints the size of the mean gradient against the mean
//! size of the batches' gradients (1 when every batch agrees, about `1 / sqrt(BATCHES)`
//! when they are independent noise), then the median of that ratio over all parameters,
//! and the mean cosine between two batches' whole gradients.
//! The batches are Mixed T100U4 instances from seed 7, 8 instances of 8 views each.

use std::collections::BTreeMap;

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::prelude::*;
use c2t::model::decode::{Decoding, Selection};
use c2t::model::store::from_bytes;
use c2t::symmetry::transformed;
use c2t::train::shared_advantages;
use c2t::{generate, GeneratorConfig, Instance, Structure};

/// Every float parameter's gradient as numbers, by path (BatchNorm statistics left out).
struct Collect<'a> {
    grads: &'a GradientsParams,
    path: Vec<String>,
    found: BTreeMap<String, Vec<f32>>,
}

impl ModuleVisitor for Collect<'_> {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if self.path.last().is_some_and(|name| name.starts_with("running_")) {
            return;
        }
        let values = self.grads.get::<D>(param.id).map(|g| g.into_data().try_to_vec::<f32>().unwrap());
        self.found.insert(self.path.join("."), values.unwrap_or_default());
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        return Err("usage: gradient_signal MODEL [BATCHES]".into());
    };
    let batches: usize = args.get(1).map(|b| b.parse()).transpose()?.unwrap_or(16);
    let autodiff = Device::flex().autodiff();
    let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
    let (header, network) = from_bytes(&bytes, &autodiff)?;
    let views_per = 8;
    let mut per_batch: Vec<BTreeMap<String, Vec<f32>>> = Vec::new();
    for b in 0..batches {
        let instances: Vec<Instance> = (0..8)
            .map(|i| generate(&GeneratorConfig::new(Structure::Mixed, 100, 4, 1.8), 7, (b * 8 + i) as u64))
            .collect::<Result<_, _>>()?;
        let views: Vec<Instance> =
            instances.iter().flat_map(|i| (0..views_per).map(move |k| transformed(i, k))).collect();
        let refs: Vec<&Instance> = views.iter().collect();
        let sampled =
            Decoding::new(&network, &header.config, &autodiff).selection(Selection::sample(b as u64)).run(&refs)?;
        let rates: Vec<f64> = views.iter().zip(&sampled.rollouts).map(|(i, r)| r.reward / i.total_reward()).collect();
        let advantages: Vec<f32> = shared_advantages(&rates, views_per, 1.0).iter().map(|&a| a as f32).collect();
        let n = advantages.len();
        let loss =
            Tensor::<1>::from_data(TensorData::new(advantages, [n]), &autodiff).mul(sampled.log_probs).neg().mean();
        let grads = GradientsParams::from_grads(loss.backward(), &network);
        let mut collect = Collect { grads: &grads, path: Vec::new(), found: BTreeMap::new() };
        network.visit(&mut collect);
        per_batch.push(collect.found);
        eprintln!("batch {} of {batches}: mean completion {:.3}", b + 1, rates.iter().sum::<f64>() / n as f64);
    }
    let mut ratios = Vec::new();
    println!("| parameter | size | |mean gradient| / mean |gradient| |");
    println!("|---|---|---|");
    for name in per_batch[0].keys() {
        let grads: Vec<Vec<f64>> =
            per_batch.iter().map(|b| b[name].iter().map(|&x| f64::from(x)).collect::<Vec<f64>>()).collect();
        if grads.iter().any(|g| g.is_empty()) {
            println!("| {name} | — | no gradient |");
            continue;
        }
        let len = grads[0].len();
        let mean: Vec<f64> = (0..len).map(|j| grads.iter().map(|g| g[j]).sum::<f64>() / grads.len() as f64).collect();
        let mean_size = grads.iter().map(|g| norm(g)).sum::<f64>() / grads.len() as f64;
        let ratio = if mean_size > 0.0 { norm(&mean) / mean_size } else { 0.0 };
        ratios.push(ratio);
        if name.contains("alpha") || name.contains("beta") || len <= 2 {
            println!("| {name} | {len} | {ratio:.3} |");
        }
    }
    ratios.sort_by(f64::total_cmp);
    println!(
        "\nmedian over {} parameters: {:.3}; 1/sqrt({batches}) = {:.3}",
        ratios.len(),
        ratios[ratios.len() / 2],
        1.0 / (batches as f64).sqrt()
    );
    // The whole gradient of each batch, every parameter's in one vector, and the mean
    // cosine between two batches' vectors: about `s² / (s² + 1)` for a signal `s` times the
    // size of one batch's noise, 0 for independent noise.
    let whole: Vec<Vec<f64>> = per_batch
        .iter()
        .map(|b| b.values().filter(|g| !g.is_empty()).flat_map(|g| g.iter().map(|&x| f64::from(x))).collect())
        .collect();
    let mut cosines = Vec::new();
    for i in 0..whole.len() {
        for j in i + 1..whole.len() {
            let dot: f64 = whole[i].iter().zip(&whole[j]).map(|(a, b)| a * b).sum();
            cosines.push(dot / (norm(&whole[i]) * norm(&whole[j])).max(f64::MIN_POSITIVE));
        }
    }
    let mean = cosines.iter().sum::<f64>() / cosines.len().max(1) as f64;
    let spread = (cosines.iter().map(|c| (c - mean).powi(2)).sum::<f64>() / (cosines.len().max(2) - 1) as f64).sqrt();
    println!(
        "mean cosine between two batches' whole gradients: {mean:.4} (standard deviation {spread:.4} over {} pairs; 0 for noise); signal to one batch's noise {:.3}",
        cosines.len(),
        (mean.max(0.0) / (1.0 - mean).max(f64::MIN_POSITIVE)).sqrt()
    );
    Ok(())
}
