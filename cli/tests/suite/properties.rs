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
    (1usize..=120, 1usize..=6, 0.0f64..0.2, any::<u64>())
        .prop_map(|(m, n, density, seed)| random_instance("arbitrary", seed, m, n, density, (0.0, 3.0), (0.05, 3.5)))
}

/// `m` tasks uniform in the square with rewards uniform in `rewards`, a random DAG that
/// joins each ordered pair of a random labelling with probability `density`, `n` UAVs with
/// ranges uniform in `ranges`, and the base anywhere.
fn random_instance(
    name: &str,
    seed: u64,
    m: usize,
    n: usize,
    density: f64,
    rewards: (f64, f64),
    ranges: (f64, f64),
) -> Instance {
    let mut rng = Rng::seed_from(seed);
    let point = |rng: &mut Rng| DVec2::new(rng.next_f64(), rng.next_f64());
    let tasks = (0..m).map(|_| Task { pos: point(&mut rng), reward: rng.uniform(rewards.0, rewards.1) }).collect();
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
    let uavs = (0..n).map(|_| Uav { range: rng.uniform(ranges.0, ranges.1) }).collect();
    Instance::new(name, point(&mut rng), tasks, deps, uavs).expect("a DAG by construction")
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
            for (j, &done) in completed.iter().enumerate().take(nodes) {
                prop_assert_eq!(
                    done,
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

/// Checks the MDP's mask from outside, at every decision of a full-information episode:
/// for each UAV still to choose this round and each task, the plan so far (the rounds
/// played and this round's picks) with that task appended to that UAV's route passes the
/// validator exactly when the pair is open. The validator is written from the format's
/// semantics without the MDP, so a bug in how the MDP tracks distance flown, completion or
/// the round's picks shows up as a disagreement.
struct ValidatorAgrees<P>(P);

impl<P: Policy> Policy for ValidatorAgrees<P> {
    fn choose(&mut self, env: &Env<'_>, action: &JointAction) -> (usize, usize) {
        let instance = env.instance();
        let mut so_far = env.plan();
        for &(u, j) in action.pairs() {
            if j != BASE {
                so_far.routes[u].push(j);
            }
        }
        let pending: Vec<usize> = action.pending().collect();
        for &u in &pending {
            for j in 1..instance.num_nodes() {
                let mut extended = so_far.clone();
                extended.routes[u].push(j);
                let report = validate(instance, &extended);
                assert_eq!(
                    action.is_feasible(u, j),
                    report.is_valid(),
                    "UAV {u}, task {j}, after {:?}: the mask says {}, the validator {:?}",
                    so_far.routes,
                    action.is_feasible(u, j),
                    report.violations
                );
            }
        }
        self.0.choose(env, action)
    }
}

/// Every route set of `uavs` routes over tasks `1..=tasks`: each task left out or placed at
/// any position of any route, so that every set arises exactly once.
fn all_route_sets(tasks: usize, uavs: usize) -> Vec<Vec<Vec<usize>>> {
    let mut sets = vec![vec![Vec::new(); uavs]];
    for task in 1..=tasks {
        let mut next = Vec::new();
        for set in &sets {
            next.push(set.clone());
            for u in 0..uavs {
                for at in 0..=set[u].len() {
                    let mut placed = set.clone();
                    placed[u].insert(at, task);
                    next.push(placed);
                }
            }
        }
        sets = next;
    }
    sets
}

/// A tiny instance with a dense random DAG: up to 6 tasks, 2 UAVs of uneven ranges.
fn tiny_dense() -> impl Strategy<Value = Instance> {
    (1usize..=6, 0.3f64..0.9, any::<u64>())
        .prop_map(|(m, density, seed)| random_instance("tiny-dense", seed, m, 2, density, (0.5, 2.0), (0.6, 2.5)))
}

/// Moves that turn a valid plan into a nearby one that may break a rule.
fn mutated(plan: &c2t::Plan, kind: usize, a: usize, b: usize) -> c2t::Plan {
    let mut routes = plan.routes.clone();
    let n = routes.len();
    let (ra, rb) = (a % n, b % n);
    match kind {
        // Swap two tasks of one route.
        0 if routes[ra].len() >= 2 => {
            let len = routes[ra].len();
            routes[ra].swap(a % len, b % len);
        }
        // Drop a task.
        1 if !routes[ra].is_empty() => {
            let len = routes[ra].len();
            routes[ra].remove(b % len);
        }
        // Move a task to another route, at some position.
        2 if !routes[ra].is_empty() => {
            let len = routes[ra].len();
            let task = routes[ra].remove(a % len);
            let at = b % (routes[rb].len() + 1);
            routes[rb].insert(at, task);
        }
        // Visit a task twice.
        3 if !routes[ra].is_empty() => {
            let task = routes[ra][a % routes[ra].len()];
            routes[rb].push(task);
        }
        _ => {}
    }
    c2t::Plan { instance: plan.instance.clone(), routes }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn the_validator_accepts_exactly_the_open_pairs(instance in any_instance(), seed in any::<u64>()) {
        prop_assume!(instance.num_tasks() <= 60);
        rollout(&instance, EnvOptions::full_information(), &mut ValidatorAgrees(RandomPolicy::new(seed))).unwrap();
    }

    /// The MDP-based exhaustive search finds the best reward of all route sets, each
    /// judged by the validator alone, on tiny instances where precedence binds.
    #[test]
    fn exhaustive_search_finds_the_best_of_all_route_sets(instance in tiny_dense()) {
        let best = all_route_sets(instance.num_tasks(), 2)
            .into_iter()
            .map(|routes| validate(&instance, &c2t::Plan { instance: String::new(), routes }))
            .filter(|report| report.is_valid())
            .map(|report| report.metrics.reward)
            .fold(0.0, f64::max);
        let found = validate(&instance, &c2t::exact::exhaustive(&instance));
        prop_assert!(found.is_valid());
        prop_assert!((found.metrics.reward - best).abs() < 1e-9, "exhaustive {} against {best}", found.metrics.reward);
        #[cfg(feature = "exact")]
        {
            let mip = c2t::exact::solve_mip(&instance, &c2t::exact::MipOptions::default(), None).unwrap();
            prop_assert_eq!(mip.summary.status, c2t::exact::MipStatus::Optimal);
            prop_assert!((mip.summary.objective - best).abs() < 1e-9, "MIP {} against {best}", mip.summary.objective);
        }
    }

    /// The validator and the MDP's replay, two implementations of the same rules, agree on
    /// plans near valid ones: swapped, dropped, moved and repeated tasks.
    #[test]
    fn the_validator_and_replay_agree_on_mutated_plans(
        instance in any_instance(), seed in any::<u64>(), kind in 0usize..4, a in any::<usize>(), b in any::<usize>()
    ) {
        let outcome = rollout(&instance, EnvOptions::full_information(), &mut RandomPolicy::new(seed)).unwrap();
        let plan = mutated(&outcome.plan, kind, a, b);
        let valid = validate(&instance, &plan).is_valid();
        let replayed = replay(&instance, &plan, EnvOptions::full_information());
        prop_assert_eq!(valid, replayed.is_ok(), "plan {:?}: validator {}, replay {:?}", plan.routes, valid, replayed.err());
    }
}

/// The route sets enumerated are all distinct and as many as there are: with 3 tasks and
/// 2 UAVs, 1 + 3·2 + 3·2·3 + 6·4 = 49.
#[test]
fn all_route_sets_are_enumerated_once() {
    let sets = all_route_sets(3, 2);
    assert_eq!(sets.len(), 49);
    let mut sorted = sets.clone();
    sorted.sort();
    sorted.dedup();
    assert_eq!(sorted.len(), sets.len());
}
