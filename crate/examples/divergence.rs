//! How much of the best view's gain the rounds where it parts from the plain greedy plan
//! carry. For each instance the 8 views of the square are decoded greedily; where the best
//! view completes more than the instance as it is, the plain plan is replayed up to the
//! round where the two plans part, the best view's next K rounds are played, and the
//! network finishes the episode greedily. If the first differing round carried the gain,
//! K = 1 would recover it; if the gain is spread over the rest of the episode, small K
//! recover little, and imitating the rounds where plans part teaches the network little
//! about what made the better plan better.
//!
//! ```text
//! cargo run --release --example divergence -- MODEL [COUNT] [SEED]
//! ```
//!
//! The instances are Mixed T100U4 (range 1.8) from SEED (default 777), COUNT of them
//! (default 100). It prints, for each K, the mean change of completion against the plain
//! plan over the improved instances, the share of the best view's gain that is, and how
//! often the continuation ends above, level with and below the plain plan; and the same
//! with another view in the best one's place (the first whose plan parts from the plain
//! one, chosen without looking at what it completes), as the control: a plan perturbed at
//! the round where it parts from another and finished greedily is a fresh draw.
use burn::prelude::*;
use c2t::model::decode::Decoding;
use c2t::model::store::from_bytes;
use c2t::plan::shared_rounds;
use c2t::symmetry::{transformed, SYMMETRIES};
use c2t::{generate, replay, Env, EnvOptions, GeneratorConfig, Instance, Structure};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        return Err("usage: divergence MODEL [COUNT] [SEED]".into());
    };
    let count: u64 = args.get(1).map(|c| c.parse()).transpose()?.unwrap_or(100);
    let seed: u64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(777);
    let device = Device::flex();
    let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
    let (header, network) = from_bytes(&bytes, &device)?;
    let decoding = Decoding::new(&network, &header.config, &device).scored(false);
    let options = EnvOptions::default();
    let ks: [Option<usize>; 6] = [Some(1), Some(2), Some(4), Some(8), Some(16), None];
    // Per K: the summed change of completion against the plain plan, how many instances,
    // and above/level/below; for the best view and for the control.
    let mut sums = vec![(0.0f64, 0usize, [0usize; 3]); ks.len()];
    let mut control = sums.clone();
    let (mut improved, mut plain_sum, mut best_sum) = (0usize, 0.0f64, 0.0f64);
    for i in 0..count {
        let instance = generate(&GeneratorConfig::new(Structure::Mixed, 100, 4, 1.8), seed, i)?;
        let total = instance.total_reward();
        let views: Vec<Instance> = (0..SYMMETRIES).map(|k| transformed(&instance, k)).collect();
        let refs: Vec<&Instance> = views.iter().collect();
        let rollouts = decoding.run(&refs)?.rollouts;
        let plain = &rollouts[0];
        let Some(best) = rollouts[1..]
            .iter()
            .filter(|r| r.reward > plain.reward)
            .max_by(|a, b| a.reward.total_cmp(&b.reward))
            .and_then(|r| replay(&instance, &r.plan, options).ok())
            .map(|env| env.trace())
        else {
            continue;
        };
        improved += 1;
        plain_sum += plain.reward / total;
        best_sum += best.reward / total;
        // The control: the first other view whose plan parts from the plain one, chosen
        // without looking at what it completes.
        let other = rollouts[1..]
            .iter()
            .find(|r| r.plan != plain.plan)
            .and_then(|r| replay(&instance, &r.plan, options).ok())
            .map(|env| env.trace());
        for (teacher, sums) in [(Some(&best), &mut sums), (other.as_ref(), &mut control)] {
            let Some(teacher) = teacher else { continue };
            let shared = shared_rounds(teacher, &plain.trace);
            for (k, sum) in ks.iter().zip(sums.iter_mut()) {
                let upto = k.map_or(teacher.rounds.len(), |k| (shared + k).min(teacher.rounds.len()));
                let mut env = Env::new(&instance, options);
                for round in &plain.trace.rounds[..shared] {
                    env.step_pairs(&round.assignments)?;
                }
                for round in &teacher.rounds[shared..upto] {
                    env.step_pairs(&round.assignments)?;
                }
                let reward =
                    if env.is_done() { env.reward() } else { decoding.run_from(vec![env])?.rollouts[0].reward };
                sum.0 += (reward - plain.reward) / total;
                sum.1 += 1;
                sum.2[if reward > plain.reward {
                    0
                } else if reward == plain.reward {
                    1
                } else {
                    2
                }] += 1;
            }
        }
        eprintln!("instance {} of {count}: {improved} improved so far", i + 1);
    }
    let n = improved.max(1) as f64;
    let gain = 100.0 * (best_sum - plain_sum) / n;
    println!(
        "{improved} of {count} instances where a view beats the plain greedy plan: plain {:.2}%, best view {:.2}% (+{gain:.2})",
        100.0 * plain_sum / n,
        100.0 * best_sum / n
    );
    println!("| rounds played after the plans part | best view: change | share of its gain | above, level, below | another view: change | above, level, below |");
    println!("|---|---|---|---|---|---|");
    for ((k, (change, m, sides)), (other, o, others)) in ks.iter().zip(&sums).zip(&control) {
        let k = k.map_or("all".to_string(), |k| k.to_string());
        let (change, other) = (100.0 * change / (*m).max(1) as f64, 100.0 * other / (*o).max(1) as f64);
        println!(
            "| {k} | {change:+.2} | {:.2} | {}, {}, {} | {other:+.2} | {}, {}, {} |",
            change / gain,
            sides[0],
            sides[1],
            sides[2],
            others[0],
            others[1],
            others[2]
        );
    }
    Ok(())
}
