//! Invariants of the core over random instances: generated ones of every structure and
//! size from 1 to 200 tasks, and arbitrary ones with random DAGs and uneven ranges; tight
//! and loose ranges; with and without a perception radius.

use c2t::instance::{Task, Uav};
use c2t::mdp::{Env, JointAction};
use c2t::rng::Rng;
use c2t::{
    generate, replay, rollout, validate, EnvOptions, GeneratorConfig, GreedyPolicy, Instance, Policy, RandomPolicy,
    Structure, BASE,
};
use glam::DVec2;
use proptest::prelude::*;

/// A generated instance description: structure, tasks, UAVs, range, seed.
fn generated() -> impl Strategy<Value = Instance> {
    let range = prop_oneof![0.2f64..1.0, 1.5f64..4.0];
    (0usize..4, 1usize..=200, 1usize..=8, range, any::<u64>()).prop_map(|(s, tasks, uavs, range, seed)| {
        let config = GeneratorConfig::new(Structure::ALL[s], tasks, uavs, range);
        generate(&config, seed, 0).expect("valid generator parameters")
    })
}

/// An arbitrary instance: tasks anywhere in the square, a random DAG, uneven ranges and
/// rewards, the base anywhere.
fn arbitrary() -> impl Strategy<Value = Instance> {
    (1usize..=120, 1usize..=6, 0.0f64..0.2, any::<u64>()).prop_map(|(m, n, density, seed)| {
        let mut rng = Rng::seed_from(seed);
        let point = |rng: &mut Rng| DVec2::new(rng.next_f64(), rng.next_f64());
        let tasks = (0..m).map(|_| Task { pos: point(&mut rng), reward: rng.uniform(0.0, 3.0) }).collect();
        let mut label: Vec<usize> = (1..=m).collect();
        rng.shuffle(&mut label);
        let mut deps = Vec::new();
        for a in 0..m {
            for b in a + 1..m {
                if rng.chance(density) {
                    deps.push((label[a], label[b]));
                }
            }
        }
        let uavs = (0..n).map(|_| Uav { range: rng.uniform(0.05, 3.5) }).collect();
        Instance::new("arbitrary", point(&mut rng), tasks, deps, uavs).expect("a DAG by construction")
    })
}

fn any_instance() -> impl Strategy<Value = Instance> {
    prop_oneof![generated(), arbitrary()]
}

fn options() -> impl Strategy<Value = EnvOptions> {
    prop_oneof![
        Just(EnvOptions::full_information()),
        (0.05f64..0.6).prop_map(|r| EnvOptions::with_perception_radius(r).unwrap()),
    ]
}

/// Wraps a policy and checks, at every decision, that every pending UAV has the base open
/// in both the MDP and the joint action, that the joint action's mask is the MDP's mask
/// with the round's choices removed, and that the chosen pair is open.
struct Checked<P>(P);

impl<P: Policy> Policy for Checked<P> {
    fn choose(&mut self, env: &Env<'_>, action: &JointAction) -> (usize, usize) {
        let mask = env.mask();
        for u in action.pending() {
            assert!(env.is_feasible(u, BASE), "a flying UAV must always be able to go home");
            assert!(action.is_feasible(u, BASE));
        }
        let taken: Vec<usize> = action.pairs().iter().map(|&(_, j)| j).filter(|&j| j != BASE).collect();
        for u in 0..mask.uavs() {
            for j in 0..mask.nodes() {
                let open = mask.get(u, j) && action.assignment(u).is_none() && !taken.contains(&j);
                assert_eq!(action.is_feasible(u, j), open, "u={u} j={j}");
                assert_eq!(mask.get(u, j), env.is_feasible(u, j), "u={u} j={j}: mask and infeasibility disagree");
            }
        }
        let (u, j) = self.0.choose(env, action);
        assert!(action.is_feasible(u, j), "policy chose a masked pair ({u}, {j})");
        (u, j)
    }
}

/// The mask recomputed from its definition: availability AND dependency AND energy AND
/// knowledge, with the base open to every UAV still flying.
fn mask_by_definition(env: &Env<'_>, u: usize, j: usize) -> bool {
    let instance = env.instance();
    let uav = &env.state().uavs[u];
    if uav.returned {
        return false;
    }
    if j == BASE {
        return true;
    }
    let unlocked = !env.is_completed(j) && instance.prerequisites(j).iter().all(|&p| env.is_completed(p));
    let energy =
        uav.flown + uav.pos.distance(instance.pos(j)) + instance.pos(j).distance(instance.base()) <= uav.range + 1e-9;
    unlocked && energy && env.is_known(j)
}

struct MaskByDefinition<P>(P);

impl<P: Policy> Policy for MaskByDefinition<P> {
    fn choose(&mut self, env: &Env<'_>, action: &JointAction) -> (usize, usize) {
        let mask = env.mask();
        for u in 0..mask.uavs() {
            for j in 0..mask.nodes() {
                assert_eq!(mask.get(u, j), mask_by_definition(env, u, j), "u={u} j={j}");
            }
        }
        self.0.choose(env, action)
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn every_plan_of_every_policy_passes_the_validator(
        instance in any_instance(), options in options(), seed in any::<u64>()
    ) {
        let policies: Vec<Box<dyn Policy>> = vec![
            Box::new(Checked(GreedyPolicy)),
            Box::new(Checked(RandomPolicy::new(seed))),
            Box::new(Checked(RandomPolicy::new(seed).with_return_probability(0.0))),
        ];
        for mut policy in policies {
            let outcome = rollout(&instance, options, policy.as_mut()).unwrap();
            let report = validate(&instance, &outcome.plan);
            prop_assert!(report.is_valid(), "{:?}", report.violations);
            prop_assert!((report.metrics.reward - outcome.reward).abs() < 1e-9);
            prop_assert_eq!(outcome.trace.rounds.len(), report.metrics.rounds);
        }
    }

    #[test]
    fn the_mask_is_the_and_of_its_definitions(instance in any_instance(), options in options(), seed in any::<u64>()) {
        rollout(&instance, options, &mut MaskByDefinition(RandomPolicy::new(seed))).unwrap();
    }

    #[test]
    fn replaying_a_plan_gives_the_same_reward_and_routes(
        instance in any_instance(), options in options(), seed in any::<u64>()
    ) {
        let outcome = rollout(&instance, options, &mut RandomPolicy::new(seed)).unwrap();
        // Knowledge only removes choices, so a plan made under partial observability also
        // replays under full information.
        let env = replay(&instance, &outcome.plan, EnvOptions::full_information()).unwrap();
        prop_assert_eq!(env.reward(), outcome.reward);
        prop_assert_eq!(env.plan(), outcome.plan.clone());
        // Under the same options the replay passes through the same states; only the order
        // in which each round's pairs were chosen may differ.
        let sorted = |mut trace: c2t::Trace| {
            trace.rounds.iter_mut().for_each(|r| { r.assignments.sort_unstable(); r.completed.sort_unstable(); });
            trace
        };
        let again = replay(&instance, &outcome.plan, options).unwrap();
        prop_assert_eq!(sorted(again.trace()), sorted(outcome.trace));
    }

    #[test]
    fn the_generator_is_deterministic_per_seed(
        s in 0usize..4, tasks in 1usize..=200, uavs in 1usize..=8, seed in any::<u64>(), index in 0u64..1000
    ) {
        let config = GeneratorConfig::new(Structure::ALL[s], tasks, uavs, 1.8);
        let a = generate(&config, seed, index).unwrap();
        prop_assert_eq!(&a, &generate(&config, seed, index).unwrap());
        prop_assert_eq!(&Instance::from_json(&a.to_json()).unwrap(), &a);
    }
}

/// The generator's output for fixed seeds, pinned so that a change to it (or a platform
/// that computes it differently) is caught. The wasm test compares against the same values.
#[test]
fn generated_instances_are_pinned() {
    let config = c2t::Preset::find("T20U2").unwrap().config();
    let instance = generate(&config, 126, 0).unwrap();
    assert_eq!(instance.name(), "T20U2-mixed-126-0");
    assert_eq!(
        format!("{:016x}", instance.fingerprint()),
        PINNED_T20U2_126_0,
        "the generator's output changed:\n{}",
        instance.to_json()
    );
}

const PINNED_T20U2_126_0: &str = "07e311de182187c6";

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn the_search_keeps_plans_valid_and_never_loses_reward(instance in any_instance(), seed in any::<u64>()) {
        let greedy = rollout(&instance, EnvOptions::default(), &mut GreedyPolicy).unwrap();
        let options = c2t::search::SearchOptions { iterations: 25, seed, ..Default::default() };
        let plan = c2t::search::improve(&instance, &greedy.plan, &options, &mut |_| true);
        let report = validate(&instance, &plan);
        prop_assert!(report.is_valid(), "{:?}", report.violations);
        prop_assert!(report.metrics.reward >= greedy.reward - 1e-9);
        prop_assert_eq!(replay(&instance, &plan, EnvOptions::default()).unwrap().reward(), report.metrics.reward);
    }
}

/// The MDP on tensors (`c2t::model::tensor_env`) against the core's, driven with the same
/// random joint actions on a batch of instances of different sizes (so padding is
/// exercised): the same masks (except that the f32 range check may close a pair within its
/// margin of a UAV's range, never open one), the same states, rewards and ends.
#[cfg(feature = "model")]
mod tensor_environment {
    use super::*;
    use burn::prelude::*;
    use c2t::model::tensor_env::{TensorEnv, RANGE_MARGIN};

    /// How far within its range UAV `u` would still be after going to task `j` and home.
    fn slack(env: &Env<'_>, u: usize, j: usize) -> f64 {
        let instance = env.instance();
        let uav = &env.state().uavs[u];
        uav.range - (uav.flown + uav.pos.distance(instance.pos(j)) + instance.pos(j).distance(instance.base()))
    }

    fn agree(tensors: &TensorEnv, envs: &[Env<'_>], uavs: usize, nodes: usize) -> Result<(), TestCaseError> {
        let mask = tensors.mask().into_data().try_to_vec::<bool>().unwrap();
        let done = tensors.done().into_data().try_to_vec::<bool>().unwrap();
        let reward = tensors.reward().into_data().try_to_vec::<f32>().unwrap();
        for (b, env) in envs.iter().enumerate() {
            let core = env.mask();
            for u in 0..uavs {
                for j in 0..nodes {
                    let here = mask[(b * uavs + u) * nodes + j];
                    let there = u < core.uavs() && j < core.nodes() && core.get(u, j);
                    if here != there {
                        prop_assert!(there, "instance {b}: the device opens ({u}, {j}), which the core closes");
                        prop_assert!(
                            slack(env, u, j) < 2.0 * RANGE_MARGIN as f64,
                            "instance {b}: ({u}, {j}) closed far from the range limit"
                        );
                    }
                }
            }
            prop_assert_eq!(done[b], env.is_done(), "instance {}", b);
            prop_assert!(
                (reward[b] as f64 - env.reward()).abs() < 1e-3,
                "instance {b}: reward {} against {}",
                reward[b],
                env.reward()
            );
            let (views, completed) = tensors.view(b).unwrap();
            for (u, uav) in env.state().uavs.iter().enumerate() {
                let view = &views[u];
                prop_assert!(
                    (view.pos[0] as f64 - uav.pos.x).abs() < 1e-5 && (view.pos[1] as f64 - uav.pos.y).abs() < 1e-5
                );
                prop_assert!(
                    (view.flown as f64 - uav.flown).abs() < 1e-4,
                    "flown {} against {}",
                    view.flown,
                    uav.flown
                );
                prop_assert_eq!(view.returned, uav.returned);
                let mut history = vec![false; nodes];
                history[BASE] = true;
                uav.history.iter().for_each(|&j| history[j] = true);
                prop_assert_eq!(&view.history, &history);
            }
            for (u, view) in views.iter().enumerate().skip(env.state().uavs.len()) {
                prop_assert!(view.returned && view.history.iter().all(|&h| !h), "padding UAV {} of instance {}", u, b);
            }
            for j in 0..nodes {
                prop_assert_eq!(
                    completed[j],
                    j < env.instance().num_nodes() && env.is_completed(j),
                    "task {} of instance {}",
                    j,
                    b
                );
            }
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

        #[test]
        fn the_tensor_environment_follows_the_core_mdp(
            instances in prop::collection::vec(any_instance(), 1..4), seed in any::<u64>()
        ) {
            let device = Device::flex();
            let refs: Vec<&Instance> = instances.iter().collect();
            let nodes = instances.iter().map(Instance::num_nodes).max().unwrap();
            let uavs = instances.iter().map(Instance::num_uavs).max().unwrap();
            let mut tensors = TensorEnv::new(&refs, nodes, uavs, &device);
            let mut envs: Vec<Env<'_>> = instances.iter().map(|i| Env::new(i, EnvOptions::full_information())).collect();
            let mut rng = Rng::seed_from(seed);
            agree(&tensors, &envs, uavs, nodes)?;
            while !envs.iter().all(Env::is_done) {
                // A random joint action on the pairs both environments open, tasks
                // preferred, so that episodes run long.
                let mask = tensors.mask().into_data().try_to_vec::<bool>().unwrap();
                let mut assignment = vec![-1i64; instances.len() * uavs];
                for (b, env) in envs.iter_mut().enumerate() {
                    if env.is_done() {
                        continue;
                    }
                    let mut action = env.begin_joint_action();
                    let mut order: Vec<usize> = action.pending().collect();
                    rng.shuffle(&mut order);
                    for u in order {
                        let open: Vec<usize> =
                            (1..env.instance().num_nodes()).filter(|&j| action.is_feasible(u, j) && mask[(b * uavs + u) * nodes + j]).collect();
                        let j = if open.is_empty() || rng.chance(0.1) { BASE } else { *rng.choose(&open).unwrap() };
                        action.assign(u, j).unwrap();
                        assignment[b * uavs + u] = j as i64;
                    }
                    env.step(&action).unwrap();
                }
                tensors.step(Tensor::from_data(TensorData::new(assignment, [instances.len(), uavs]), &device));
                agree(&tensors, &envs, uavs, nodes)?;
            }
        }
    }
}
