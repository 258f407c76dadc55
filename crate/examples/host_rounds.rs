//! Greedy decoding of generated instances with the decoder's rounds on the host and in
//! burn, side by side in one process (the two alternating, one instance at a time), so that
//! a busy machine slows both alike: the time per instance of each, and whether their plans
//! are the same.
//!
//! ```text
//! cargo run --release --example host_rounds -- MODEL PRESET COUNT [REPEATS [BATCH]]
//! ```
//!
//! With BATCH, the instances are decoded BATCH at a time (as validation decodes them).

use std::time::{Duration, Instant};

use burn::prelude::*;
use c2t::generator::{generate, Preset};
use c2t::instance::Instance;
use c2t::model::decode::Decoding;
use c2t::model::features::node_inputs;
use c2t::model::store::from_bytes;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (model, preset, count, repeats, batch) = match args.as_slice() {
        [m, p, c] => (m, p, c.parse::<usize>()?, 3, 1),
        [m, p, c, r] => (m, p, c.parse::<usize>()?, r.parse::<usize>()?, 1),
        [m, p, c, r, b] => (m, p, c.parse::<usize>()?, r.parse::<usize>()?, b.parse::<usize>()?.max(1)),
        _ => return Err("usage: host_rounds MODEL PRESET COUNT [REPEATS [BATCH]]".into()),
    };
    let device = Device::flex();
    let (header, network) = from_bytes(&std::fs::read(model)?, &device)?;
    let config = header.config;
    let generator = Preset::find(preset)?.config();
    let instances = (0..count as u64).map(|i| generate(&generator, 2026, i)).collect::<Result<Vec<_>, _>>()?;
    let mut times = [Duration::ZERO; 3];
    let mut differ = 0;
    for _ in 0..repeats {
        for chunk in instances.chunks(batch) {
            let refs: Vec<&Instance> = chunk.iter().collect();
            let mut plans = Vec::new();
            for (k, host) in [true, false].into_iter().enumerate() {
                let start = Instant::now();
                let decoded = Decoding::new(&network, &config, &device).scored(false).host_rounds(host).run(&refs)?;
                times[k] += start.elapsed();
                plans.push(decoded.rollouts.into_iter().map(|r| r.plan).collect::<Vec<_>>());
            }
            differ += plans[0].iter().zip(&plans[1]).filter(|(a, b)| a != b).count();
            let start = Instant::now();
            let nodes = chunk.iter().map(Instance::num_nodes).max().unwrap_or(1);
            let inputs = node_inputs(&refs, None, config.channel_hops(), nodes, &device);
            let (encoded, _) = network.encode(&inputs);
            let _ = encoded.nodes.into_data();
            times[2] += start.elapsed();
        }
    }
    let per = |t: Duration| t.as_secs_f64() * 1e3 / (count * repeats) as f64;
    println!(
        "{preset}, {count} instances x {repeats}: host rounds {:.2} ms, burn rounds {:.2} ms per instance (of which encoding {:.2}); plans differ on {differ}",
        per(times[0]),
        per(times[1]),
        per(times[2])
    );
    Ok(())
}
