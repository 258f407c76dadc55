//! Greedy decoding of a model with its encoder's BatchNorm statistics taken from each
//! instance alone, against the calibrated statistics the file holds: whether the averages of
//! the training mix are what holds a network back on instances unlike that mix.
//!
//! ```text
//! cargo run --release --example instance_statistics -- MODEL.c2t SEED FAMILY...
//! ```
//!
//! For each family (as `c2t bench --family` names them) it decodes 100 instances from
//! `SEED` greedily, one instance per batch, twice: on the CPU with the file's statistics, and
//! on the autodiff device in training mode with no gradient tracked, where each encoder
//! BatchNorm normalizes with the statistics of the one instance's nodes. The decoder's norm
//! is the same in both when the model freezes its statistics (`frozen_decoder_statistics`),
//! as every shipped C2T-JA does. It prints both mean completion rates.

use burn::prelude::*;
use c2t::bench::Family;
use c2t::model::store::from_bytes;
use c2t::train::greedy_rates;
use c2t::{generate, Instance};

const COUNT: u64 = 100;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path, seed, families @ ..] = args.as_slice() else {
        return Err("usage: instance_statistics MODEL.c2t SEED FAMILY...".into());
    };
    let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
    let seed: u64 = seed.parse().map_err(|e| format!("seed {seed:?}: {e}"))?;
    let device = Device::flex();
    let autodiff = device.clone().autodiff();
    let (header, calibrated) = from_bytes(&bytes, &device)?;
    let own = from_bytes(&bytes, &autodiff)?.1.train().no_grad();
    let mean = |rates: Vec<f64>| 100.0 * rates.iter().sum::<f64>() / rates.len().max(1) as f64;
    for name in families {
        let family = Family::parse(name)?;
        let instances: Vec<Instance> =
            (0..COUNT).map(|i| generate(&family.config, seed, i)).collect::<Result<_, _>>()?;
        let file = mean(greedy_rates(&calibrated, &header.config, &instances, 1, &device)?);
        let alone = mean(greedy_rates(&own, &header.config, &instances, 1, &autodiff)?);
        println!("{name}: {file:.2}% with the file's statistics, {alone:.2}% with each instance's own");
    }
    Ok(())
}
