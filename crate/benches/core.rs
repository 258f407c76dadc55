//! Criterion benchmarks of the planning core: the MDP with and without a policy, the
//! scenario generator and the causal channels.
//!
//! `cargo bench --bench core` (about a minute). Throughput is in MDP rounds (joint
//! steps) for the MDP benchmarks and in instances for the generator.

use std::hint::black_box;
use std::time::Duration;

use c2t::causal::CausalChannels;
use c2t::{generate, replay, rollout, validate, EnvOptions, GreedyPolicy, Instance, Preset};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};

/// The seed and index of the benchmark instances.
const SEED: u64 = 126;
const INDEX: u64 = 0;

fn instance(preset: &str) -> Instance {
    generate(&Preset::find(preset).expect("a known preset").config(), SEED, INDEX).expect("the generator succeeds")
}

fn mdp(c: &mut Criterion) {
    let instance = instance("T200U6");
    let episode = rollout(&instance, EnvOptions::default(), &mut GreedyPolicy).expect("greedy rolls out");
    let report = validate(&instance, &episode.plan);
    assert!(report.is_valid(), "{:?}", report.violations);
    let rounds = episode.trace.rounds.len() as u64;
    let replayed = replay(&instance, &episode.plan, EnvOptions::default()).expect("the greedy plan replays");
    assert_eq!(replayed.state().round as u64, rounds);

    let mut group = c.benchmark_group("mdp");
    group.throughput(Throughput::Elements(rounds));
    group.bench_function("greedy_episode_T200U6", |b| {
        b.iter(|| rollout(black_box(&instance), EnvOptions::default(), &mut GreedyPolicy).expect("greedy rolls out"))
    });
    // The same episode without the policy: the MDP's own cost of masks, checks and steps.
    group.bench_function("step_T200U6", |b| {
        b.iter(|| {
            let env = replay(black_box(&instance), black_box(&episode.plan), EnvOptions::default()).expect("replays");
            env.state().round
        })
    });
    group.finish();
}

fn generator(c: &mut Criterion) {
    let mut group = c.benchmark_group("generator");
    group.throughput(Throughput::Elements(1));
    for preset in ["T100U4", "T200U6"] {
        let config = Preset::find(preset).expect("a known preset").config();
        group.bench_function(preset, |b| b.iter(|| generate(black_box(&config), SEED, INDEX).expect("generates")));
    }
    group.finish();
}

fn causal(c: &mut Criterion) {
    const HOPS: usize = 3;
    let instance = instance("T200U6");
    let mut group = c.benchmark_group("causal");
    group.bench_function("channels_R3_T200U6", |b| {
        b.iter(|| {
            let channels = CausalChannels::new(black_box(&instance), HOPS);
            let mut checksum = 0.0f32;
            for r in 1..=HOPS {
                let successor = channels.successor_operator(r);
                let predecessor = channels.predecessor_operator(r);
                checksum += black_box(&successor)[0] + black_box(&predecessor)[0];
            }
            checksum
        })
    });
    group.finish();
}

/// Large-neighbourhood search iterations (a destroy and a repair each) on T100U4, from the
/// greedy plan; throughput in iterations.
fn search(c: &mut Criterion) {
    let instance = instance("T100U4");
    let start = rollout(&instance, EnvOptions::default(), &mut GreedyPolicy).expect("greedy rolls out").plan;
    let iterations = 50;
    let options = c2t::search::SearchOptions { iterations, seed: 1, ..Default::default() };
    let mut group = c.benchmark_group("search");
    group.throughput(Throughput::Elements(iterations as u64));
    group.bench_function("iterations_T100U4", |b| {
        b.iter(|| c2t::search::improve(black_box(&instance), black_box(&start), &options, &mut |_| true))
    });
    group.finish();
}

fn config() -> Criterion {
    Criterion::default().warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3)).sample_size(20)
}

criterion_group! {
    name = benches;
    config = config();
    targets = mdp, generator, causal, search
}
criterion_main!(benches);
