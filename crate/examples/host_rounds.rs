//! Greedy decoding of generated instances with the decoder's rounds on the host and in
//! burn, side by side in one process (the two alternating, one instance at a time), so that
//! a busy machine slows both alike: the time per instance of each, and whether their plans
//! are the same.
//!
//! ```text
//! cargo run --release --example host_rounds -- MODEL PRESET COUNT [REPEATS]
//! ```

use std::time::{Duration, Instant};

use burn::prelude::*;
use c2t::generator::{generate, Preset};
use c2t::model::decode::Decoding;
use c2t::model::features::node_inputs;
use c2t::model::store::from_bytes;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (model, preset, count, repeats) = match args.as_slice() {
        [m, p, c] => (m, p, c.parse::<usize>()?, 3),
        [m, p, c, r] => (m, p, c.parse::<usize>()?, r.parse::<usize>()?),
        _ => return Err("usage: host_rounds MODEL PRESET COUNT [REPEATS]".into()),
    };
    let device = Device::flex();
    let (header, network) = from_bytes(&std::fs::read(model)?, &device)?;
    let config = header.config;
    let generator = Preset::find(preset)?.config();
    let instances = (0..count as u64).map(|i| generate(&generator, 2026, i)).collect::<Result<Vec<_>, _>>()?;
    let mut times = [Duration::ZERO; 3];
    let mut differ = 0;
    for _ in 0..repeats {
        for instance in &instances {
            let mut plans = Vec::new();
            for (k, host) in [true, false].into_iter().enumerate() {
                let start = Instant::now();
                let decoded =
                    Decoding::new(&network, &config, &device).scored(false).host_rounds(host).run(&[instance])?;
                times[k] += start.elapsed();
                plans.push(decoded.rollouts.into_iter().next().map(|r| r.plan));
            }
            differ += usize::from(plans[0] != plans[1]);
            let start = Instant::now();
            let inputs = node_inputs(&[instance], None, config.channel_hops(), instance.num_nodes(), &device);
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
