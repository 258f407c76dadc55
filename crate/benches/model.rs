//! Greedy inference with the paper-sized network (d = 128, L = 3, 8 heads, R = 3) on the
//! CPU backend (flex): time per instance at batch 1 for T100U4 and T200U6, and
//! throughput at larger batches, each with the core's MDP as the environment and with
//! the environment on the device (`-device-env`). The weights are untrained: decoding cost does not depend
//! on them beyond the number of rounds, which is reported alongside.

use std::time::Duration;

use burn::prelude::*;
use c2t::model::decode::{decode_on_device, Decoding, Selection};
use c2t::model::{PolicyConfig, Variant};
use c2t::{generate, Instance, Preset};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

fn instances(preset: &str, count: u64) -> Vec<Instance> {
    let config = Preset::find(preset).unwrap().config();
    (0..count).map(|i| generate(&config, 126, i).unwrap()).collect()
}

fn greedy_inference(c: &mut Criterion) {
    let device = Device::flex();
    let config = PolicyConfig::variant(Variant::C2tJa);
    let network = config.init(&device).unwrap();
    let mut group = c.benchmark_group("model/greedy");
    group.sample_size(10).measurement_time(Duration::from_secs(10)).warm_up_time(Duration::from_secs(2));
    for (preset, batch) in [("T100U4", 1), ("T200U6", 1), ("T100U4", 64), ("T100U4", 512)] {
        let batch_instances = instances(preset, batch);
        let refs: Vec<&Instance> = batch_instances.iter().collect();
        group.throughput(Throughput::Elements(batch));
        group.bench_with_input(BenchmarkId::new(preset, format!("batch{batch}")), &refs, |b, refs| {
            b.iter(|| Decoding::new(&network, &config, &device).run(refs).unwrap())
        });
        // The same decoding with the environment on the device (`decode_on_device`).
        group.bench_with_input(BenchmarkId::new(preset, format!("batch{batch}-device-env")), &refs, |b, refs| {
            b.iter(|| decode_on_device(&network, &config, refs, Selection::Greedy, &device).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, greedy_inference);
criterion_main!(benches);
