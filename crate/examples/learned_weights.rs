//! Prints the learned scalars the page shows of a network: each encoder layer's CGA channel
//! weights `softmax(alpha)` (in operator order `succ_1, pred_1, succ_2, ...`) and MHA/CGA
//! mix `softmax(beta)`, and the decoder's distance-prior weights. A model file gives its
//! network; a training checkpoint (`checkpoint.c2tckpt`) gives the policy it trains, the
//! one not yet accepted included.
//!
//! ```text
//! cargo run --release --example learned_weights -- FILE...
//! ```

use burn::prelude::*;
use c2t::model::store::from_bytes;
use c2t::model::PolicyNetwork;

fn values(tensor: Tensor<1>) -> Result<Vec<f32>, String> {
    tensor.into_data().try_to_vec::<f32>().map_err(|e| format!("{e:?}"))
}

fn show(list: &[f32]) -> String {
    list.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(" ")
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let files: Vec<String> = std::env::args().skip(1).collect();
    if files.is_empty() {
        return Err("usage: learned_weights FILE...".into());
    }
    let device = Device::flex();
    for file in &files {
        let bytes = std::fs::read(file).map_err(|e| format!("{file}: {e}"))?;
        let network: PolicyNetwork = if file.ends_with(".c2tckpt") {
            let (_, state) = c2t::train::restore(&bytes, &device).map_err(|e| format!("{file}: {e}"))?;
            println!("{file}: the policy after epoch {}", state.epoch);
            state.policy
        } else {
            println!("{file}:");
            from_bytes(&bytes, &device).map_err(|e| format!("{file}: {e}"))?.1
        };
        let mixes = network.encoder.mixes();
        for (layer, weights) in network.encoder.channel_weights().into_iter().enumerate() {
            let mix = values(mixes[layer].clone())?;
            println!("  layer {layer}: channels {}  mix (mha, cga) {}", show(&values(weights)?), show(&mix));
        }
        if let Some(prior) = network.decoder.distance_prior() {
            println!("  distance prior (w_leg, w_range): {}", show(&values(prior.weights())?));
        }
    }
    Ok(())
}
