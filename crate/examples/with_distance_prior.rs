//! Writes a copy of a model file with the decoder's distance prior set to given weights
//! (and its density prior, given a fifth), to measure what a prior alone does to a trained
//! network before any training; given only the model, prints its priors' weights.
//!
//! ```text
//! cargo run --release --example with_distance_prior -- MODEL [W_LEG W_RANGE OUT [W_DENSITY]]
//! ```

use std::collections::BTreeMap;

use burn::prelude::*;
use c2t::model::store::{from_bytes, to_bytes};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let device = Device::flex();
    if let [model] = args.as_slice() {
        let (_, network) = from_bytes(&std::fs::read(model)?, &device)?;
        match network.decoder.distance_prior() {
            Some(prior) => println!(
                "w_leg, w_range = {:?}",
                prior.weights().into_data().try_to_vec::<f32>().map_err(|e| format!("{e:?}"))?
            ),
            None => println!("{model} has no distance prior"),
        }
        if let Some(prior) = network.decoder.density_prior() {
            println!("w_density = {:?}", prior.weight().into_data().try_to_vec::<f32>().map_err(|e| format!("{e:?}"))?);
        }
        return Ok(());
    }
    let (model, w_leg, w_range, out, w_density) = match args.as_slice() {
        [model, w_leg, w_range, out] => (model, w_leg, w_range, out, None),
        [model, w_leg, w_range, out, w_density] => (model, w_leg, w_range, out, Some(w_density.parse::<f32>()?)),
        _ => return Err("usage: with_distance_prior MODEL [W_LEG W_RANGE OUT [W_DENSITY]]".into()),
    };
    let (mut header, mut network) = from_bytes(&std::fs::read(model)?, &device)?;
    network.decoder.set_distance_prior(Some([w_leg.parse()?, w_range.parse()?]), &device);
    header.config.distance_prior = Some(true);
    let mut metadata = BTreeMap::new();
    metadata.extend(header.metadata);
    metadata.insert("distance_prior".into(), format!("set by hand to {w_leg}, {w_range}"));
    if let Some(weight) = w_density {
        network.decoder.set_density_prior(Some(weight), &device);
        header.config.density_prior = Some(true);
        metadata.insert("density_prior".into(), format!("set by hand to {weight}"));
    }
    std::fs::write(out, to_bytes(&header.config, &network, metadata)?)?;
    Ok(())
}
