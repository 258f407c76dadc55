//! The policy network on the CPU backend: shapes, masks, equivariance, determinism,
//! variants, inference options and weights.

use burn::module::{Module, ModuleVisitor, Param};
use burn::prelude::*;
use c2t::instance::{Task, Uav};
use c2t::model::calibrate::{calibrate_batch_norm, calibrate_batch_norm_by_round};
use c2t::model::decode::{
    beam_search, decode_on_device, plan, Beam, Decoding, InferenceOptions, Selection, TeacherOrder, Teaching,
};
use c2t::model::features::node_inputs;
use c2t::model::store::{from_bytes, read_header, to_bytes, StoreError};
use c2t::model::{PolicyConfig, PolicyNetwork, Variant};
use c2t::symmetry::transformed;
use c2t::{generate, validate, EnvOptions, GeneratorConfig, Instance, Structure};
use glam::DVec2;
use std::sync::{Mutex, MutexGuard, PoisonError};

fn device() -> Device {
    Device::flex()
}

/// The backend has one random generator for the whole process, and the tests of this file
/// run in parallel: whoever draws from it (initializing weights, unseeded sampling) holds
/// this lock, so that a test that seeds it gets the same weights on every run. Without it
/// another test's draws could land between the seeding and the initialization.
static GENERATOR: Mutex<()> = Mutex::new(());

/// The generator, held; a test that failed while holding it does not poison the others.
fn generator() -> MutexGuard<'static, ()> {
    GENERATOR.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A small network, so that the tests stay quick; the paper's sizes are the defaults.
/// Initialized from a fixed seed, so that every run tests the same weights.
fn small(variant: Variant) -> (PolicyConfig, PolicyNetwork) {
    small_on(variant, &device())
}

/// The small network on a given device (an autodiff one, for calibration).
fn small_on(variant: Variant, device: &Device) -> (PolicyConfig, PolicyNetwork) {
    small_seeded(variant, device, 0)
}

/// The small network initialized after seeding the generator with `seed`.
fn small_seeded(variant: Variant, device: &Device, seed: u64) -> (PolicyConfig, PolicyNetwork) {
    let config = small_config(variant);
    let network = init_seeded(&config, device, seed);
    (config, network)
}

fn small_config(variant: Variant) -> PolicyConfig {
    PolicyConfig::variant(variant).with_d_model(32).with_n_heads(4).with_d_ff(64).with_n_layers(2)
}

/// `config`'s network, initialized after seeding the generator with `seed`. Burn draws a
/// parameter's initial values when it is first read, not when the module is built, so the
/// parameters are read here, under the lock, rather than later beside other tests' draws.
fn init_seeded(config: &PolicyConfig, device: &Device, seed: u64) -> PolicyNetwork {
    let _generator = generator();
    device.seed(seed);
    let network = config.init(device).unwrap();
    float_tensors(&network);
    network
}

fn instances(count: u64, tasks: usize, uavs: usize) -> Vec<Instance> {
    (0..count)
        .map(|i| {
            let structure = Structure::ALL[i as usize % 4];
            generate(&GeneratorConfig::new(structure, tasks + i as usize, uavs + (i as usize % 2), 1.8), 11, i).unwrap()
        })
        .collect()
}

/// The helpers above are what makes every test of this file see the same weights on every
/// run, whatever the other tests draw meanwhile: a seed gives one network, on the plain
/// device and on its autodiff wrapper alike, and another seed another one.
#[test]
fn a_seed_gives_the_same_small_network_every_time() {
    let weights = |device: &Device, seed| float_tensors(&small_seeded(Variant::C2tJa, device, seed).1.valid());
    let first = weights(&device(), 3);
    // Draws between two initializations do not move the second one.
    small_seeded(Variant::AmJoint, &device(), 4);
    assert!(first == weights(&device(), 3), "seed 3 gave two networks");
    assert!(first == weights(&device().autodiff(), 3), "seed 3 gave another network on the autodiff device");
    assert!(first != weights(&device(), 4), "seeds 3 and 4 gave the same network");
}

#[test]
fn shapes_follow_the_paper() {
    let (config, network) = small(Variant::C2tJa);
    let batch = instances(3, 20, 2);
    let refs: Vec<&Instance> = batch.iter().collect();
    let nodes = batch.iter().map(Instance::num_nodes).max().unwrap();
    let inputs = node_inputs(&refs, None, config.channel_hops(), nodes, &device());
    assert_eq!(inputs.features.dims(), [3, nodes, 3]);
    assert_eq!(inputs.operators.as_ref().unwrap().dims(), [3, 6, nodes, nodes]);
    let (encoded, layers) = network.encode(&inputs);
    assert_eq!(encoded.nodes.dims(), [3, nodes, 32]);
    assert_eq!(layers.len(), 2);
    assert_eq!(layers[0].attention.dims(), [3, 4, nodes, nodes]);
    assert_eq!(layers[0].message_norms.as_ref().unwrap().dims(), [3, 6, nodes]);
    let weights: Vec<f32> = layers[0].channel_weights.clone().unwrap().try_into_vec_as().unwrap();
    assert!((weights.iter().sum::<f32>() - 1.0).abs() < 1e-5);
}

#[test]
fn every_decoded_plan_is_valid_for_every_variant_and_selection_scored_or_not() {
    let batch = instances(6, 15, 2);
    let refs: Vec<&Instance> = batch.iter().collect();
    for variant in Variant::ALL {
        let (config, network) = small(variant);
        for selection in [Selection::Greedy, Selection::sample(3)] {
            for options in [EnvOptions::default(), EnvOptions::with_perception_radius(0.3).unwrap()] {
                let decoded =
                    Decoding::new(&network, &config, &device()).env(options).selection(selection).run(&refs).unwrap();
                assert_eq!(decoded.rollouts.len(), batch.len());
                for (instance, rollout) in batch.iter().zip(&decoded.rollouts) {
                    let report = validate(instance, &rollout.plan);
                    assert!(report.is_valid(), "{variant:?} {selection:?}: {:?}", report.violations);
                    assert_eq!(report.metrics.reward, rollout.reward);
                }
                let log_probs: Vec<f32> = decoded.log_probs.clone().try_into_vec_as().unwrap();
                assert!(log_probs.iter().all(|p| p.is_finite() && *p <= 1e-4), "{log_probs:?}");
                // Unscored, the same plans, and no log-probabilities.
                let unscored = Decoding::new(&network, &config, &device())
                    .env(options)
                    .selection(selection)
                    .scored(false)
                    .run(&refs)
                    .unwrap();
                let plans =
                    |d: &c2t::model::decode::Decoded| d.rollouts.iter().map(|r| r.plan.clone()).collect::<Vec<_>>();
                assert_eq!(plans(&unscored), plans(&decoded), "{variant:?} {selection:?}");
                let zeros: Vec<f32> = unscored.log_probs.try_into_vec_as().unwrap();
                assert!(zeros.iter().all(|&p| p == 0.0), "{zeros:?}");
            }
        }
    }
}

#[test]
fn greedy_decoding_is_deterministic() {
    let (config, network) = small(Variant::C2tJa);
    let batch = instances(3, 25, 3);
    let refs: Vec<&Instance> = batch.iter().collect();
    let a = greedy_decode(&network, &config, &refs, &device());
    let b = greedy_decode(&network, &config, &refs, &device());
    let plans = |d: &c2t::model::decode::Decoded| d.rollouts.iter().map(|r| r.plan.clone()).collect::<Vec<_>>();
    assert_eq!(plans(&a), plans(&b));
    // Decoding alone and in a batch gives the same plan.
    let alone = greedy_decode(&network, &config, &refs[1..2], &device());
    assert_eq!(alone.rollouts[0].plan, a.rollouts[1].plan);
}

/// Relabels the tasks of an instance by `order` (new task `k + 1` is old task `order[k]`).
fn permuted(instance: &Instance, order: &[usize]) -> Instance {
    let mut new_id = vec![0; instance.num_nodes()];
    for (k, &old) in order.iter().enumerate() {
        new_id[old] = k + 1;
    }
    let tasks = order.iter().map(|&old| instance.tasks()[old - 1]).collect();
    let deps = instance.dependencies().iter().map(|&(a, b)| (new_id[a], new_id[b])).collect();
    Instance::new("p", instance.base(), tasks, deps, instance.uavs().to_vec()).unwrap()
}

#[test]
fn the_encoder_is_equivariant_to_task_order() {
    for variant in [Variant::C2tJa, Variant::AmJoint] {
        let (config, network) = small(variant);
        let instance = &instances(1, 30, 2)[0];
        let m = instance.num_tasks();
        let order: Vec<usize> = (1..=m).rev().collect();
        let other = permuted(instance, &order);
        let embed = |i: &Instance| -> Vec<f32> {
            let inputs = node_inputs(&[i], None, config.channel_hops(), i.num_nodes(), &device());
            network.encode(&inputs).0.nodes.try_into_vec_as().unwrap()
        };
        let (a, b) = (embed(instance), embed(&other));
        let d = 32;
        for (k, &old) in order.iter().enumerate() {
            for f in 0..d {
                let (x, y) = (a[old * d + f], b[(k + 1) * d + f]);
                assert!((x - y).abs() < 1e-4, "{variant:?}: node {old} feature {f}: {x} vs {y}");
            }
        }
        for f in 0..d {
            assert!((a[f] - b[f]).abs() < 1e-4, "the base keeps its embedding");
        }
    }
}

/// The 8 symmetries are 8 different maps of the square onto itself that keep every
/// distance; the network sees them as different instances (greedy decoding of the views
/// and sampling give different plans, so best-of-N has candidates to choose from), and
/// the best of them is a valid plan no worse than greedy decoding.
#[test]
fn symmetries_preserve_distances_and_inference_options_only_improve() {
    let instance = &instances(1, 30, 3)[0];
    let mut images = Vec::new();
    for k in 0..8 {
        let t = transformed(instance, k);
        for (a, b) in [(0, 1), (3, 17), (29, 30)] {
            assert!((t.distance(a, b) - instance.distance(a, b)).abs() < 1e-12);
        }
        let p = c2t::symmetry::symmetry(glam::DVec2::new(0.1, 0.3), k);
        assert!((0.0..=1.0).contains(&p.x) && (0.0..=1.0).contains(&p.y), "symmetry {k} leaves the square: {p}");
        images.push(p);
    }
    for i in 0..8 {
        for j in 0..i {
            assert!(images[i].distance(images[j]) > 1e-9, "symmetries {j} and {i} map (0.1, 0.3) alike");
        }
    }
    let (config, network) = small(Variant::C2tJa);
    let views: Vec<Instance> = (0..8).map(|k| transformed(instance, k)).collect();
    let refs: Vec<&Instance> = views.iter().collect();
    let greedy_views = greedy_decode(&network, &config, &refs, &device());
    let distinct = |plans: Vec<&c2t::Plan>| plans.iter().enumerate().filter(|(i, p)| !plans[..*i].contains(*p)).count();
    assert!(distinct(greedy_views.rollouts.iter().map(|r| &r.plan).collect()) > 1, "the 8 views decode to one plan");
    let sampled: Vec<_> = (0..4)
        .map(|s| Decoding::new(&network, &config, &device()).selection(Selection::sample(s)).run(&[instance]).unwrap())
        .collect();
    assert!(distinct(sampled.iter().map(|d| &d.rollouts[0].plan).collect()) > 1, "4 samples gave one plan");
    let greedy =
        plan(&network, &config, instance, EnvOptions::default(), InferenceOptions::default(), &device()).unwrap();
    let options = InferenceOptions { samples: 4, symmetries: true, ..Default::default() };
    let best = plan(&network, &config, instance, EnvOptions::default(), options, &device()).unwrap();
    assert!(validate(instance, &best.plan).is_valid());
    assert!(best.reward >= greedy.reward);
    // The samples are seeded: planning again with the same seed gives the same plan.
    let again = plan(&network, &config, instance, EnvOptions::default(), options, &device()).unwrap();
    assert_eq!(again.plan, best.plan, "best-of-N is not reproducible for one seed");
}

#[test]
fn a_beam_of_one_is_greedy_decoding_and_wider_beams_never_do_worse() {
    let (config, network) = small(Variant::C2tJa);
    let one = Beam { width: 1, expansion: 1 };
    let mut improved = false;
    for radius in [None, Some(0.3)] {
        let env = EnvOptions::with_optional_radius(radius).unwrap();
        for instance in &instances(3, 16, 3) {
            let greedy =
                Decoding::new(&network, &config, &device()).env(env).run(&[instance]).unwrap().rollouts.remove(0);
            let narrow = beam_search(&network, &config, instance, env, one, &device()).unwrap();
            assert_eq!(narrow.plan, greedy.plan, "{radius:?}: a beam of one is not greedy decoding");
            for beam in [Beam { width: 2, expansion: 2 }, Beam { width: 3, expansion: 4 }] {
                let wide = beam_search(&network, &config, instance, env, beam, &device()).unwrap();
                assert!(validate(instance, &wide.plan).is_valid(), "{radius:?} {beam}: an invalid plan");
                assert!(wide.reward >= greedy.reward, "{radius:?} {beam}: worse than greedy decoding");
                improved |= wide.reward > greedy.reward;
                let again = beam_search(&network, &config, instance, env, beam, &device()).unwrap();
                assert_eq!(again.plan, wide.plan, "{radius:?} {beam}: not deterministic");
            }
        }
    }
    assert!(improved, "no beam found a better plan than greedy decoding on any instance");
    let options = InferenceOptions { beam: Some(Beam { width: 2, expansion: 3 }), ..Default::default() };
    let instance = &instances(1, 16, 3)[0];
    let planned = plan(&network, &config, instance, EnvOptions::default(), options, &device()).unwrap();
    let searched =
        beam_search(&network, &config, instance, EnvOptions::default(), Beam { width: 2, expansion: 3 }, &device())
            .unwrap();
    assert!(planned.reward >= searched.reward);
    let empty =
        beam_search(&network, &config, instance, EnvOptions::default(), Beam { width: 0, expansion: 3 }, &device());
    assert!(empty.unwrap_err().to_string().contains("at least 1"));
}

#[test]
fn the_inspection_covers_layers_rounds_and_picks() {
    let (config, network) = small(Variant::C2tJa);
    let instance = &instances(1, 12, 2)[0];
    let decoded = Decoding::new(&network, &config, &device()).inspect(true).run(&[instance]).unwrap();
    let inspection = decoded.inspection.unwrap();
    assert_eq!(inspection.channels, ["succ-1", "pred-1", "succ-2", "pred-2", "succ-3", "pred-3"]);
    assert_eq!(inspection.layers.len(), 2);
    let layer = &inspection.layers[0];
    assert_eq!(layer.channel_weights.len(), 6);
    assert_eq!(layer.mix.len(), 2);
    assert_eq!(layer.attention.len(), 4);
    assert_eq!(layer.attention[0].len(), instance.num_nodes());
    let rollout = &decoded.rollouts[0];
    assert_eq!(inspection.rounds.len(), rollout.trace.rounds.len());
    for (view, round) in inspection.rounds.iter().zip(&rollout.trace.rounds) {
        let picked: Vec<(usize, usize)> = view.picks.iter().map(|p| (p.uav, p.node)).collect();
        assert_eq!(picked, round.assignments, "the inspection shows the pairs in the order chosen");
        for pick in &view.picks {
            let total: f32 = pick.probabilities.iter().flatten().sum();
            assert!((total - 1.0).abs() < 1e-4, "{total}");
            assert!(pick.probabilities[pick.uav][pick.node] > 0.0);
        }
        assert_eq!(view.history_attention.len(), instance.num_uavs());
    }
    assert_eq!(inspection.distance_prior, None, "a network without the prior shows none");
    // With the distance prior, the inspection shows its weights as they act on the logits.
    let config = config.with_distance_prior(Some(true));
    let network = init_seeded(&config, &device(), 0);
    let decoded = Decoding::new(&network, &config, &device()).inspect(true).run(&[instance]).unwrap();
    let prior = decoded.inspection.unwrap().distance_prior.expect("the prior's weights");
    for (got, initial) in prior.iter().zip(c2t::model::decoder::DISTANCE_PRIOR_INITIAL) {
        assert!((got - initial).abs() < 1e-4, "{prior:?}");
    }
}

#[test]
fn weights_round_trip_through_bytes_with_identical_plans() {
    for variant in [Variant::C2tJa, Variant::NoPha] {
        let (config, network) = small(variant);
        let batch = instances(3, 20, 2);
        let refs: Vec<&Instance> = batch.iter().collect();
        let bytes = to_bytes(&config, &network, Default::default()).unwrap();
        let (header, loaded) = from_bytes(&bytes, &device()).unwrap();
        assert_eq!(header.config, config);
        let before = greedy_decode(&network, &config, &refs, &device());
        let after = greedy_decode(&loaded, &header.config, &refs, &device());
        for (a, b) in before.rollouts.iter().zip(&after.rollouts) {
            assert_eq!(a.plan, b.plan);
        }
        let a: Vec<f32> = before.log_probs.try_into_vec_as().unwrap();
        let b: Vec<f32> = after.log_probs.try_into_vec_as().unwrap();
        assert_eq!(a, b);
    }
}

#[test]
fn bad_model_files_get_clear_errors() {
    let (config, network) = small(Variant::C2tJa);
    let bytes = to_bytes(&config, &network, Default::default()).unwrap();
    assert_eq!(from_bytes(b"not a model", &device()).unwrap_err(), StoreError::NotAModel);
    assert!(matches!(from_bytes(&bytes[..10], &device()).unwrap_err(), StoreError::Truncated(_)));
    assert!(matches!(from_bytes(&bytes[..bytes.len() / 2], &device()).unwrap_err(), StoreError::Weights(_)));
    // A header that promises another network than the weights hold.
    let (other, _) = small(Variant::AmJoint);
    let header = serde_json::to_vec(&serde_json::json!({"format": "c2t-model/1", "config": other})).unwrap();
    let (_, weights) = read_header(&bytes).unwrap();
    let mut forged = b"C2TMODEL".to_vec();
    forged.extend_from_slice(&(header.len() as u32).to_le_bytes());
    forged.extend_from_slice(&header);
    forged.extend_from_slice(weights);
    let err = from_bytes(&forged, &device()).unwrap_err();
    assert!(matches!(err, StoreError::Weights(_)), "{err:?}");
    let bad = PolicyConfig::new().with_n_heads(7);
    assert!(bad.init(&device()).unwrap_err().to_string().contains("multiple of n_heads"));
}

#[test]
fn masked_pairs_are_never_chosen_on_hand_made_corner_cases() {
    let (config, network) = small(Variant::C2tJa);
    // One task out of reach, one locked behind it, one free: only the free task and the base
    // may be chosen.
    let instance = Instance::new(
        "corner",
        DVec2::new(0.0, 0.0),
        vec![
            Task { pos: DVec2::new(1.0, 1.0), reward: 1.0 },
            Task { pos: DVec2::new(0.1, 0.1), reward: 1.0 },
            Task { pos: DVec2::new(0.1, 0.0), reward: 1.0 },
        ],
        vec![(1, 2)],
        vec![Uav { range: 0.5 }, Uav { range: 0.5 }],
    )
    .unwrap();
    for seed in 0..5 {
        let decoded =
            Decoding::new(&network, &config, &device()).selection(Selection::sample(seed)).run(&[&instance]).unwrap();
        let plan = &decoded.rollouts[0].plan;
        assert!(validate(&instance, plan).is_valid());
        assert!(plan.routes.iter().flatten().all(|&t| t == 3), "{plan:?}");
    }
}

#[test]
fn gradients_reach_the_parameters_through_the_log_probabilities() {
    // With the distance prior, so that its weights are among the parameters checked.
    let (config, _) = small(Variant::C2tJa);
    let config = config.with_distance_prior(Some(true));
    let autodiff = device().autodiff();
    let network = init_seeded(&config, &autodiff, 0);
    let batch = instances(2, 10, 2);
    let refs: Vec<&Instance> = batch.iter().collect();
    let decoded = Decoding::new(&network, &config, &autodiff).selection(Selection::sample(1)).run(&refs).unwrap();
    let loss = decoded.log_probs.sum().neg();
    let grads = loss.backward();
    let params = burn::optim::GradientsParams::from_grads(grads, &network);

    /// Every float parameter by its path, and whether a non-zero gradient reached it.
    struct Reached<'a> {
        grads: &'a burn::optim::GradientsParams,
        path: Vec<String>,
        total: usize,
        unreached: Vec<String>,
    }
    impl ModuleVisitor for Reached<'_> {
        fn enter_module(&mut self, name: &str, _: &str) {
            self.path.push(name.to_string());
        }
        fn exit_module(&mut self, _: &str, _: &str) {
            self.path.pop();
        }
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.total += 1;
            let reached = self
                .grads
                .get::<D>(param.id)
                .is_some_and(|g| g.into_data().try_to_vec::<f32>().unwrap().iter().any(|&x| x != 0.0));
            // BatchNorm's running statistics are float parameters that no gradient trains.
            let statistic = self.path.last().is_some_and(|name| name.starts_with("running_"));
            if !reached && !statistic {
                self.unreached.push(self.path.join("."));
            }
        }
    }
    let mut reached = Reached { grads: &params, path: Vec::new(), total: 0, unreached: Vec::new() };
    network.visit(&mut reached);
    assert!(reached.total > 10, "the network has {} float parameters", reached.total);
    assert!(
        reached.unreached.is_empty(),
        "no gradient reached {:?} of {} parameters",
        reached.unreached,
        reached.total
    );
}

/// Imitation scores a teacher's plan by replaying its picks through the same decoder: for
/// the network's own greedy plans that must give back exactly the greedy log-probabilities.
#[test]
fn a_teacher_plan_is_scored_like_the_decoding_that_made_it() {
    for variant in [Variant::C2tJa, Variant::AmJoint] {
        let (config, network) = small(variant);
        let batch = instances(4, 14, 2);
        let refs: Vec<&Instance> = batch.iter().collect();
        let greedy = greedy_decode(&network, &config, &refs, &device());
        let traces: Vec<c2t::Trace> = greedy.rollouts.iter().map(|r| r.trace.clone()).collect();
        let scored = Decoding::new(&network, &config, &device())
            .score_teachers(&refs, &traces, Teaching { order: TeacherOrder::Trace, ..Default::default() })
            .unwrap();
        let a = greedy.log_probs.into_data().try_to_vec::<f32>().unwrap();
        let b = scored.into_data().try_to_vec::<f32>().unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() <= 1e-4 * x.abs().max(1.0), "{variant:?}: greedy {a:?}, as a teacher {b:?}");
        }
    }
}

/// How many times a trace sends a UAV home while a task is open to it: feasible at the
/// round's start and not taken by an earlier pick of the round.
fn early_returns(instance: &Instance, trace: &c2t::Trace) -> usize {
    let mut env = c2t::Env::new(instance, EnvOptions::default());
    let mut early = 0;
    for round in &trace.rounds {
        let mask = env.mask();
        for (i, &(u, j)) in round.assignments.iter().enumerate() {
            let taken = |t: usize| round.assignments[..i].iter().any(|&(_, k)| k == t);
            early += usize::from(j == c2t::BASE && (1..instance.num_nodes()).any(|t| mask.get(u, t) && !taken(t)));
        }
        env.step_pairs(&round.assignments).unwrap();
    }
    early
}

/// Under `return_when_stuck` no decoding sends a UAV home while a task is open to it:
/// greedy or sampled, with the core's MDP or the device's, nor the beam search; the same
/// network without the rule does. Imitation follows a teacher's early returns without
/// scoring them, and the rule takes the base out of each scored pick's choices while a task
/// is open, so a teacher scores higher under it in either order.
#[test]
fn under_return_when_stuck_no_uav_goes_home_while_a_task_is_open() {
    let (config, network) = small(Variant::C2tJa);
    let ruled = config.clone().with_return_when_stuck(Some(true));
    let batch = instances(6, 16, 3);
    let refs: Vec<&Instance> = batch.iter().collect();
    let early = |rollouts: &[c2t::Rollout]| -> usize {
        rollouts.iter().zip(&batch).map(|(r, instance)| early_returns(instance, &r.trace)).sum()
    };
    let plain = Decoding::new(&network, &config, &device()).run(&refs).unwrap().rollouts;
    assert!(early(&plain) > 0, "the test network never goes home early without the rule");
    // The inspection says which rule closed the base, for the page to explain it.
    for (config, rule) in [(&config, false), (&ruled, true)] {
        let inspected = Decoding::new(&network, config, &device()).inspect(true).run(&refs[..1]).unwrap();
        assert_eq!(inspected.inspection.unwrap().return_when_stuck, rule);
    }
    for selection in [Selection::Greedy, Selection::sample(3)] {
        let core = Decoding::new(&network, &ruled, &device()).selection(selection).run(&refs).unwrap().rollouts;
        let on_device = decode_on_device(&network, &ruled, &refs, selection, &device()).unwrap().rollouts;
        assert_eq!(early(&core), 0, "{selection:?}");
        assert_eq!(early(&on_device), 0, "{selection:?} on the device");
        for (b, (a, d)) in core.iter().zip(&on_device).enumerate() {
            assert_eq!(a.plan, d.plan, "instance {b}, {selection:?}");
            assert!(validate(&batch[b], &a.plan).is_valid());
        }
    }
    for instance in &batch[..2] {
        let beam = Beam { width: 2, expansion: 3 };
        let searched = beam_search(&network, &ruled, instance, EnvOptions::default(), beam, &device()).unwrap();
        assert_eq!(early_returns(instance, &searched.trace), 0, "the beam search");
    }
    let traces: Vec<c2t::Trace> = plain.iter().map(|r| r.trace.clone()).collect();
    for order in [TeacherOrder::Trace, TeacherOrder::Policy] {
        let score = |config: &PolicyConfig| {
            Decoding::new(&network, config, &device())
                .score_teachers(&refs, &traces, Teaching { order, ..Default::default() })
                .unwrap()
                .into_data()
                .try_to_vec::<f32>()
                .unwrap()
        };
        let (without, with) = (score(&config), score(&ruled));
        for (b, trace) in traces.iter().enumerate() {
            assert!(with[b].is_finite() && with[b] <= 0.0, "{order:?}, instance {b}: {}", with[b]);
            assert!(
                with[b] >= without[b] - 1e-4,
                "{order:?}, instance {b}: {} under the rule, {}",
                with[b],
                without[b]
            );
            if early_returns(&batch[b], trace) > 0 {
                assert!(with[b] > without[b] + 1e-3, "{order:?}, instance {b}: early returns scored");
            }
        }
    }
}

/// Scored in the network's own order, a teacher's round is a set: listing its pairs in
/// another order changes nothing, and its score is above that of the one order greedy
/// decoding picked it in. In the trace's order, the order counts.
#[test]
fn a_teacher_round_scored_in_the_networks_order_is_a_set() {
    let batch = instances(4, 14, 3);
    let refs: Vec<&Instance> = batch.iter().collect();
    // A network whose greedy episodes do tasks: one that sends every UAV home in the first
    // round (which a random one may) has rounds whose pairs are alike, and every order of
    // them scores the same. Seeded, so that the test is the same every run.
    let (config, network, greedy) = (0..32)
        .find_map(|seed| {
            let (config, network) = small_seeded(Variant::C2tJa, &device(), seed);
            let greedy = greedy_decode(&network, &config, &refs, &device());
            greedy.rollouts.iter().all(|r| r.reward > 0.0).then_some((config, network, greedy))
        })
        .expect("one of 32 seeds gives a network whose greedy episodes do tasks");
    let traces: Vec<c2t::Trace> = greedy.rollouts.iter().map(|r| r.trace.clone()).collect();
    let mut reversed = traces.clone();
    for trace in &mut reversed {
        for round in &mut trace.rounds {
            round.assignments.reverse();
        }
    }
    let score = |teachers: &[c2t::Trace], order| {
        Decoding::new(&network, &config, &device())
            .score_teachers(&refs, teachers, Teaching { order, ..Default::default() })
            .unwrap()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap()
    };
    let (set, set_reversed) = (score(&traces, TeacherOrder::Policy), score(&reversed, TeacherOrder::Policy));
    let (sequence, sequence_reversed) = (score(&traces, TeacherOrder::Trace), score(&reversed, TeacherOrder::Trace));
    for b in 0..batch.len() {
        assert!(
            (set[b] - set_reversed[b]).abs() <= 1e-4 * set[b].abs().max(1.0),
            "instance {b}: {set:?} against {set_reversed:?}"
        );
        // Greedy picked each round in the network's order, so the set's score adds the
        // probability of the round's other pairs to each pick's: more, never less.
        assert!(
            set[b] > sequence[b] + 1e-3,
            "instance {b}: the set scores {}, one of its orders {}",
            set[b],
            sequence[b]
        );
    }
    assert!(
        sequence.iter().zip(&sequence_reversed).any(|(a, b)| (a - b).abs() > 1e-3),
        "{sequence:?} against {sequence_reversed:?}"
    );
}

/// Rounds replayed before a teacher takes over are not scored: with none replayed the
/// score is the whole teacher's, each round replayed takes that round's (negative) score
/// away, and with every round replayed nothing is left.
#[test]
fn replayed_rounds_are_not_scored() {
    let (config, network) = small(Variant::C2tJa);
    let batch = instances(3, 14, 3);
    let refs: Vec<&Instance> = batch.iter().collect();
    let greedy = greedy_decode(&network, &config, &refs, &device());
    let traces: Vec<c2t::Trace> = greedy.rollouts.iter().map(|r| r.trace.clone()).collect();
    let whole = Decoding::new(&network, &config, &device())
        .score_teachers(&refs, &traces, Teaching { order: TeacherOrder::Policy, ..Default::default() })
        .unwrap()
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    let longest = traces.iter().map(|t| t.rounds.len()).max().unwrap();
    let mut previous = vec![f32::NEG_INFINITY; batch.len()];
    for replayed in 0..=longest {
        let unscored = vec![replayed; batch.len()];
        let score = Decoding::new(&network, &config, &device())
            .score_teachers(
                &refs,
                &traces,
                Teaching { unscored: &unscored, order: TeacherOrder::Policy, ..Default::default() },
            )
            .unwrap()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        for b in 0..batch.len() {
            if replayed == 0 {
                assert!(
                    (score[b] - whole[b]).abs() <= 1e-5 * whole[b].abs().max(1.0),
                    "instance {b}: {} against {}",
                    score[b],
                    whole[b]
                );
            }
            assert!(
                score[b] <= 0.0 && score[b] >= previous[b] - 1e-4,
                "instance {b}, {replayed} replayed: {} after {}",
                score[b],
                previous[b]
            );
            if replayed >= traces[b].rounds.len() {
                assert_eq!(score[b], 0.0, "instance {b}: every round replayed");
            }
        }
        previous = score;
    }
    assert!(whole.iter().all(|&w| w < -1e-3), "a random network is unsure of its own greedy picks: {whole:?}");
}

/// A few gradient steps on a teacher's plans make them more likely, and an invalid
/// teacher plan is an error, not a panic.
#[test]
fn imitation_steps_make_the_teacher_plans_more_likely() {
    use burn::optim::{AdamConfig, GradientsParams};
    let (config, _) = small(Variant::C2tJa);
    let autodiff = device().autodiff();
    let batch = instances(3, 12, 2);
    let refs: Vec<&Instance> = batch.iter().collect();
    let teachers: Vec<c2t::Trace> = batch
        .iter()
        .map(|i| {
            let start = c2t::rollout(i, EnvOptions::default(), &mut c2t::GreedyPolicy).unwrap().plan;
            let plan = c2t::search::improve(
                i,
                &start,
                &c2t::search::SearchOptions { iterations: 50, ..Default::default() },
                &mut |_| true,
            );
            c2t::replay(i, &plan, EnvOptions::default()).unwrap().trace()
        })
        .collect();
    for order in [TeacherOrder::Trace, TeacherOrder::Policy] {
        let mut network = init_seeded(&config, &autodiff, 0);
        let mut optimizer = AdamConfig::new().init();
        let mean = |network: &PolicyNetwork| -> f32 {
            Decoding::new(network, &config, &autodiff)
                .score_teachers(&refs, &teachers, Teaching { order, ..Default::default() })
                .unwrap()
                .mean()
                .into_scalar()
        };
        let before = mean(&network);
        for _ in 0..8 {
            let loss = Decoding::new(&network, &config, &autodiff)
                .score_teachers(&refs, &teachers, Teaching { order, ..Default::default() })
                .unwrap()
                .neg()
                .mean();
            let grads = GradientsParams::from_grads(loss.backward(), &network);
            network = optimizer.step(1e-3, network, grads);
        }
        let after = mean(&network);
        assert!(after > before, "{order:?}: log-probability of the teacher plans: {before} before, {after} after");
    }

    let network = init_seeded(&config, &autodiff, 0);
    let mut broken = teachers[0].clone();
    broken.rounds[0].assignments[0].1 = batch[0].num_tasks() + 5;
    for order in [TeacherOrder::Trace, TeacherOrder::Policy] {
        let error = Decoding::new(&network, &config, &autodiff)
            .score_teachers(&refs[..1], &[broken.clone()], Teaching { order, ..Default::default() })
            .unwrap_err()
            .to_string();
        assert!(error.contains("round 1") && error.contains("does not exist"), "{error}");
    }
}

/// The weight average moves each tensor, running statistics included, the given
/// fraction of the way towards the current network's tensor in the same place, also when
/// the two were loaded separately (and so have different parameter ids), and leaves alone
/// tensors whose counterparts have other shapes.
#[test]
fn a_weight_average_moves_each_tensor_towards_the_current_one() {
    struct Double;
    impl burn::module::ModuleMapper for Double {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            param.map(|tensor| tensor.mul_scalar(2.0))
        }
    }
    let (config, network) = small(Variant::C2tJa);
    let doubled = network.valid().map(&mut Double);
    let moved = c2t::model::average::move_average(network.valid(), &doubled, 0.25);
    let (start, end) = (float_tensors(&network), float_tensors(&moved));
    assert_eq!(start.len(), end.len());
    for (a, b) in start.iter().zip(&end) {
        for (x, y) in a.iter().zip(b) {
            assert!((x * 1.25 - y).abs() <= 1e-5 * x.abs().max(1.0), "{x} moved to {y}");
        }
    }
    let saved = to_bytes(&config, &doubled, Default::default()).unwrap();
    let (_, loaded) = from_bytes(&saved, &device()).unwrap();
    assert_eq!(float_tensors(&c2t::model::average::move_average(network.valid(), &loaded, 0.25)), end);
    let wider = PolicyConfig { d_model: config.d_model * 2, d_ff: config.d_ff * 2, ..config.clone() };
    let stranger = init_seeded(&wider, &device(), 0);
    let kept = float_tensors(&c2t::model::average::move_average(network.valid(), &stranger, 0.5));
    assert!(kept.iter().zip(&start).any(|(a, b)| a == b), "tensors of other shapes are kept");
}

/// Every float tensor of a module (parameters and running statistics), in visiting order.
pub(crate) fn float_tensors(network: &PolicyNetwork) -> Vec<Vec<f32>> {
    struct Collect(Vec<Vec<f32>>);
    impl ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.0.push(param.val().into_data().try_to_vec::<f32>().unwrap());
        }
    }
    let mut collect = Collect(Vec::new());
    network.visit(&mut collect);
    collect.0
}

/// The largest absolute difference between two tensors' values.
fn max_difference<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
    let (a, b) = (a.into_data().try_to_vec::<f32>().unwrap(), b.into_data().try_to_vec::<f32>().unwrap());
    assert_eq!(a.len(), b.len());
    a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

/// Calibrated on a single batch, every encoder norm holds that batch's own statistics: the
/// frozen encoder reproduces, on that batch, what the training-mode encoder computes with
/// batch statistics. The weights are untouched, and the plans still pass the validator.
#[test]
fn calibration_on_one_batch_gives_the_encoder_that_batchs_statistics() {
    let autodiff = device().autodiff();
    let (config, network) = small_on(Variant::C2tJa, &autodiff);
    let batch = instances(4, 14, 2);
    let refs: Vec<&Instance> = batch.iter().collect();
    let nodes = batch.iter().map(Instance::num_nodes).max().unwrap();
    let calibrated = calibrate_batch_norm(&network, &config, std::slice::from_ref(&batch), &autodiff).unwrap();

    let training = network.encode(&node_inputs(&refs, None, config.channel_hops(), nodes, &autodiff)).0.nodes;
    let frozen = calibrated.encode(&node_inputs(&refs, None, config.channel_hops(), nodes, &device())).0.nodes;
    let difference = max_difference(training.inner(), frozen);
    assert!(difference < 1e-4, "the frozen encoder differs from batch statistics by {difference}");

    // Only the running statistics moved: two tensors for each of the five norms (two per
    // encoder layer, one in the decoder).
    let (before, after) = (float_tensors(&network.valid()), float_tensors(&calibrated));
    assert_eq!(before.len(), after.len());
    let changed = before.iter().zip(&after).filter(|(a, b)| a != b).count();
    assert_eq!(changed, 10, "the weights are the network's own; only the 10 BatchNorm statistics change");
    for instance in &batch {
        let decoded = greedy_decode(&calibrated, &config, &[instance], &device());
        assert!(validate(instance, &decoded.rollouts[0].plan).is_valid());
    }
}

/// Greedy decoding of `batch` with the core's environment and no inspection.
fn greedy_decode(
    network: &PolicyNetwork,
    config: &PolicyConfig,
    batch: &[&Instance],
    device: &Device,
) -> c2t::model::decode::Decoded {
    Decoding::new(network, config, device).run(batch).unwrap()
}

/// A small C2T-JA network on `on` whose greedy episodes on `batch` all do tasks, so that
/// they last more than one round: a random network may send every UAV home at once.
/// Seeded, so that the test is the same every run.
fn network_doing_tasks(batch: &[&Instance], on: &Device) -> (PolicyConfig, PolicyNetwork) {
    (0..32)
        .find_map(|seed| {
            let (config, network) = small_seeded(Variant::C2tJa, on, seed);
            let greedy = greedy_decode(&network.valid(), &config, batch, &device());
            greedy.rollouts.iter().all(|r| r.reward > 0.0).then_some((config, network))
        })
        .expect("one of 32 seeds gives a network whose greedy episodes do tasks")
}

/// Calibrated by round on a single batch, the frozen network decodes that batch as the
/// training-mode network does with batch statistics: the same plans and log-probabilities,
/// each round normalized with its own statistics, where one set of statistics for every
/// round (plain calibration) strays further. The statistics survive saving and loading.
#[test]
fn calibration_by_round_normalizes_each_round_as_training_does() {
    let autodiff = device().autodiff();
    let batch = instances(4, 14, 2);
    let refs: Vec<&Instance> = batch.iter().collect();
    // Episodes of more than one round: with one, one set of statistics is the round's own.
    let (config, network) = network_doing_tasks(&refs, &autodiff);
    let (round_config, by_round) =
        calibrate_batch_norm_by_round(&network, &config, std::slice::from_ref(&batch), &autodiff).unwrap();
    let plain = calibrate_batch_norm(&network, &config, std::slice::from_ref(&batch), &autodiff).unwrap();
    let training = greedy_decode(&network, &config, &refs, &autodiff);
    let longest = training.rollouts.iter().map(|r| r.trace.rounds.len()).max().unwrap();
    assert!(longest > 1, "the episodes last more than one round");
    assert_eq!(round_config.round_statistics, Some(longest));
    assert_eq!(by_round.decoder.round_norm().map(|norm| norm.rounds()), Some(longest));

    let frozen = greedy_decode(&by_round, &round_config, &refs, &device());
    for (a, b) in training.rollouts.iter().zip(&frozen.rollouts) {
        assert_eq!(a.plan, b.plan);
    }
    let by_round_difference = max_difference(training.log_probs.clone().inner(), frozen.log_probs.clone());
    assert!(by_round_difference < 1e-3, "by round, the log-probabilities differ by {by_round_difference}");
    // Scored on the training-mode episodes (the teacher being those plans), plain
    // calibration normalizes every round with one mean, and strays further.
    let teachers: Vec<c2t::Trace> = training.rollouts.iter().map(|r| r.trace.clone()).collect();
    let score = |net: &PolicyNetwork, config: &PolicyConfig| {
        Decoding::new(net, config, &device())
            .score_teachers(&refs, &teachers, Teaching { order: TeacherOrder::Trace, ..Default::default() })
            .unwrap()
    };
    let plain_difference = max_difference(training.log_probs.inner(), score(&plain, &config));
    assert!(plain_difference > by_round_difference, "plain {plain_difference}, by round {by_round_difference}");

    let bytes = to_bytes(&round_config, &by_round, Default::default()).unwrap();
    let (header, loaded) = from_bytes(&bytes, &device()).unwrap();
    assert_eq!(header.config, round_config);
    let reloaded_difference = max_difference(score(&loaded, &header.config), score(&by_round, &round_config));
    assert!(reloaded_difference < 1e-5, "saved and loaded, the log-probabilities differ by {reloaded_difference}");
}

/// With frozen decoder statistics (beyond the paper) training and inference normalize
/// alike: the training-mode network decodes as its inference copy does, the same plans and
/// log-probabilities, where with batch statistics the two stray apart. The flag survives
/// saving and loading.
#[test]
fn frozen_decoder_statistics_decode_in_training_as_at_inference() {
    let autodiff = device().autodiff();
    let batch = instances(4, 14, 2);
    let refs: Vec<&Instance> = batch.iter().collect();
    // Episodes of more than one round: with one, the mean over the rounds is the round's own.
    let (config, network) = network_doing_tasks(&refs, &autodiff);
    // Calibrated on the batch itself, the encoder's statistics are the batch's own (so its
    // training-mode forward is its inference one), and the decoder's the mean over the
    // rounds, which each round's batch statistics are not.
    let calibrated = calibrate_batch_norm(&network, &config, std::slice::from_ref(&batch), &autodiff).unwrap();
    let stray = |config: &PolicyConfig| {
        let bytes = to_bytes(config, &calibrated, Default::default()).unwrap();
        let (header, loaded) = from_bytes(&bytes, &autodiff).unwrap();
        assert_eq!(&header.config, config);
        let in_training = greedy_decode(&loaded.valid().train(), &header.config, &refs, &autodiff);
        let at_inference = greedy_decode(&loaded.valid(), &header.config, &refs, &device());
        let same_plans = in_training.rollouts.iter().zip(&at_inference.rollouts).all(|(a, b)| a.plan == b.plan);
        (
            loaded.decoder.frozen_statistics(),
            same_plans,
            max_difference(in_training.log_probs.inner(), at_inference.log_probs),
        )
    };
    let (flag, same_plans, frozen_difference) = stray(&config.clone().with_frozen_decoder_statistics(Some(true)));
    assert!(flag && same_plans);
    assert!(frozen_difference < 1e-3, "frozen, the log-probabilities differ by {frozen_difference}");
    let (flag, _, batch_difference) = stray(&config);
    assert!(!flag);
    assert!(
        batch_difference > frozen_difference,
        "frozen {frozen_difference}, with batch statistics {batch_difference}"
    );
}

/// The statistics are plain means, so a batch repeated twice calibrates as it does once,
/// and whatever running statistics the network had before do not matter.
#[test]
fn calibration_is_a_plain_mean_that_forgets_earlier_statistics() {
    let autodiff = device().autodiff();
    let (config, network) = small_on(Variant::C2tJa, &autodiff);
    let batch = instances(3, 12, 2);
    let once = calibrate_batch_norm(&network, &config, std::slice::from_ref(&batch), &autodiff).unwrap();
    // Training-mode forwards on other instances move the running statistics first.
    let other = instances(5, 25, 3);
    let refs: Vec<&Instance> = other.iter().collect();
    greedy_decode(&network, &config, &refs, &autodiff);
    let twice = calibrate_batch_norm(&network, &config, &[batch.clone(), batch], &autodiff).unwrap();

    let probe = &instances(1, 16, 2)[0];
    let probabilities = |net: &PolicyNetwork| {
        let decoded = Decoding::new(net, &config, &device()).inspect(true).run(&[probe]).unwrap();
        decoded
            .inspection
            .unwrap()
            .rounds
            .into_iter()
            .flat_map(|r| r.picks)
            .flat_map(|p| p.probabilities)
            .flatten()
            .collect::<Vec<f32>>()
    };
    let (a, b) = (probabilities(&once), probabilities(&twice));
    assert_eq!(a.len(), b.len(), "the same plan");
    let difference = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
    assert!(difference < 1e-4, "the decisions' probabilities differ by {difference}");
}

/// Decoding with the environment on the device gives the plans of decoding with the core's
/// MDP, greedy and sampled (the same seeded noise), on a batch of mixed sizes and team
/// sizes, with the same log-probabilities; every plan passes the validator.
#[test]
fn decoding_on_the_device_matches_decoding_with_the_core() {
    let (config, network) = small(Variant::C2tJa);
    let batch = instances(5, 18, 2);
    let refs: Vec<&Instance> = batch.iter().collect();
    for selection in [Selection::Greedy, Selection::sample(5)] {
        let core = Decoding::new(&network, &config, &device()).selection(selection).run(&refs).unwrap();
        let on_device = decode_on_device(&network, &config, &refs, selection, &device()).unwrap();
        // Episodes that end at once would compare nothing of the environments' dynamics.
        let done: usize = core.rollouts.iter().map(|r| r.plan.routes.iter().map(Vec::len).sum::<usize>()).sum();
        assert!(done >= refs.len(), "{selection:?}: {done} tasks done over {} instances", refs.len());
        for (b, (a, d)) in core.rollouts.iter().zip(&on_device.rollouts).enumerate() {
            assert_eq!(a.plan, d.plan, "instance {b}, {selection:?}");
            assert_eq!(a.trace, d.trace, "instance {b}, {selection:?}");
            assert!(validate(&batch[b], &d.plan).is_valid());
        }
        let difference = max_difference(core.log_probs, on_device.log_probs);
        assert!(difference < 1e-3, "log-probabilities differ by {difference}");
    }
}

/// Each ablation removes its component: without CGA the encoder has no channel weights,
/// mix or messages; without PHA no UAV attends over its history; without the causal
/// extension only the 1-hop channels remain; AM-joint has neither CGA nor PHA; the full
/// network has all three.
#[test]
fn each_ablation_removes_its_component() {
    let instance = &instances(1, 12, 2)[0];
    for (variant, cga, pha, channels) in [
        (Variant::C2tJa, true, true, 6),
        (Variant::NoCga, false, true, 0),
        (Variant::NoPha, true, false, 6),
        (Variant::NoCe, true, true, 2),
        (Variant::AmJoint, false, false, 0),
    ] {
        let (config, network) = small(variant);
        let decoded = Decoding::new(&network, &config, &device()).inspect(true).run(&[instance]).unwrap();
        let inspection = decoded.inspection.unwrap();
        for layer in &inspection.layers {
            assert_eq!(layer.channel_weights.len(), channels, "{variant:?}: channel weights");
            assert_eq!(!layer.mix.is_empty(), cga, "{variant:?}: the MHA/CGA mix");
            assert_eq!(layer.message_norms.len(), channels, "{variant:?}: channel messages");
        }
        let attends = inspection.rounds.iter().any(|r| r.history_attention.iter().any(|h| !h.is_empty()));
        assert_eq!(attends, pha, "{variant:?}: history attention");
    }
}

/// Under partial observability the network never sees a task the team has not perceived:
/// moving a hidden task leaves the first decision's probabilities exactly as they were,
/// while moving a known task changes them (so the comparison can see a change).
#[test]
fn hidden_tasks_never_reach_the_network() {
    let (config, network) = small(Variant::C2tJa);
    let options = EnvOptions::with_perception_radius(0.35).unwrap();
    let instance = &instances(1, 40, 2)[0];
    let env = c2t::Env::new(instance, options);
    let known: Vec<usize> = (1..instance.num_nodes()).filter(|&j| env.is_known(j)).collect();
    let hidden: Vec<usize> = (1..instance.num_nodes()).filter(|&j| !env.is_known(j)).collect();
    assert!(!known.is_empty() && !hidden.is_empty(), "known {known:?}, hidden {hidden:?}");
    // Moves a task towards the far corner from the base, which keeps a hidden task hidden.
    let moved = |task: usize, by: f64| {
        let mut tasks = instance.tasks().to_vec();
        let away = (tasks[task - 1].pos - instance.base()).normalize_or_zero();
        tasks[task - 1].pos = (tasks[task - 1].pos + away * by).clamp(DVec2::ZERO, DVec2::ONE);
        Instance::new("moved", instance.base(), tasks, instance.dependencies().to_vec(), instance.uavs().to_vec())
            .unwrap()
    };
    let first_decision = |instance: &Instance| {
        let decoded = Decoding::new(&network, &config, &device()).env(options).inspect(true).run(&[instance]).unwrap();
        decoded.inspection.unwrap().rounds[0].picks[0].probabilities.clone()
    };
    let before = first_decision(instance);
    for &task in &hidden {
        let other = moved(task, 0.05);
        assert!(!c2t::Env::new(&other, options).is_known(task), "moving task {task} revealed it");
        assert_eq!(first_decision(&other), before, "moving hidden task {task} changed the first decision");
    }
    let nearest = known[0];
    assert_ne!(first_decision(&moved(nearest, 0.02)), before, "moving known task {nearest} changed nothing");
}
