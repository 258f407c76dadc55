//! The trainer's unit tests.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;

use super::*;
use crate::generator::{generate, GeneratorConfig, Structure};
use crate::mdp::EnvOptions;
use crate::model::decode::{Selection, TeacherOrder, TeacherScoring};
use crate::symmetry::transformed;

/// `initial_state` under a lock, with every parameter read before the lock is let go.
/// The backend draws initial weights lazily, at a parameter's first read, from one
/// generator per process, and these tests run in parallel: without the lock a seed
/// would not give the same network on every run.
fn initial(config: &TrainConfig, device: &Device) -> TrainState {
    struct Touch;
    impl ModuleVisitor for Touch {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let _ = param.val();
        }
    }
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = LOCK.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let state = initial_state(config, device).unwrap();
    state.policy.visit(&mut Touch);
    state.baseline.visit(&mut Touch);
    state
}

/// The imitation loss of `instances` (batch seed 9), the baseline on `device` and the
/// policy on its autodiff wrapper.
fn imitation(
    config: &TrainConfig,
    policy: &PolicyNetwork,
    baseline: &PolicyNetwork,
    policy_config: &PolicyConfig,
    instances: &[Instance],
    device: &Device,
) -> Result<(Tensor<1>, Vec<f64>, Vec<f64>), TrainError> {
    let training = device.clone().autodiff();
    let networks = Networks { policy, baseline, config: policy_config, training: &training, inference: device };
    imitation_loss(config, &networks, instances, None, 0, 9)
}

const CONFIG: &str = r#"
seed = 5
batch_size = 6
workers = 2
teacher_iterations = 10

[model]
d_model = 16
n_heads = 2
d_ff = 32
n_layers = 1

[[data]]
structure = "mixed"
tasks = 10
uavs = 2
range = 1.8
"#;

/// A family the untrained network plays badly and a small one can learn: 20 tasks, 2
/// UAVs and a short range, so that the order of the tasks decides how many get done.
/// BASELINE, RATE, BATCH and EPOCHS are filled in by each test.
const LEARNABLE: &str = r#"
seed = 21
epochs = EPOCHS
instances_per_epoch = 256
batch_size = BATCH
validation_instances = 64
learning_rate = RATE
baseline = "BASELINE"

[model]
d_model = 32
n_heads = 2
d_ff = 64
n_layers = 1

[[data]]
structure = "mixed"
tasks = 20
uavs = 2
range = 1.5
"#;

/// Points of validation ATCR the learning test asks for over the untrained network.
const LEARNING_MARGIN: f64 = 5.0;

/// Two workers on their threads give exactly the loss, rates and gradients of the two
/// shares computed one after the other on this thread and summed in order, for both
/// phases, and so does one worker accumulating the two shares' gradients
/// (`micro_batch`); and a gradient reaches every parameter that a one-worker step reaches.
#[test]
fn data_parallel_workers_sum_their_shares_exactly() {
    let config = TrainConfig::from_toml(CONFIG).unwrap();
    let device = Device::flex();
    let state = initial(&config, &device);
    let policy_config = config.policy_config().unwrap();
    let (training, inference) = (device.clone().autodiff(), device.clone().without_autodiff());
    let instances = training_batch(&config, 1, 0).unwrap();
    let shared = TrainConfig { baseline: BaselineKind::Shared, shared_views: 3, ..config.clone() };
    let combined = TrainConfig { imitation_weight: 0.5, teacher_start: TeacherStart::PolicyPrefix, ..shared.clone() };
    // The labelled set's first batch, as its own instances.
    let (header, batches, _) = labelled(1);
    let labels = &batches[0];
    let labelled_instances = header.batch(0).unwrap();
    for (imitation, config, labelled) in [
        (true, &config, None),
        (true, &config, Some(labels.as_slice())),
        (false, &config, None),
        (false, &shared, None),
        (false, &combined, None),
    ] {
        let instances = if labelled.is_some() { labelled_instances.clone() } else { instances.clone() };
        let step = BatchStep {
            config,
            policy_config: &policy_config,
            baseline: &state.baseline,
            imitation,
            labelled,
            batch_seed: 77,
            training: &training,
            inference: &inference,
        };
        let StepResult { loss, grads, rates, baseline_rates, imitation_loss } =
            step.run(&state.policy, &instances).unwrap();

        let (first, second) = instances.split_at(3);
        let a = step.share(&state.policy.valid().train(), first, 0, 6).unwrap();
        let b = step.share(&state.policy.valid().train(), second, 3, 6).unwrap();
        assert_eq!(loss, a.loss + b.loss, "imitation {imitation}");
        assert_eq!(imitation_loss, a.imitation_loss + b.imitation_loss);
        assert_eq!(imitation_loss > 0.0, config.imitation_weight > 0.0);
        assert_eq!(rates, [a.rates, b.rates].concat());
        assert_eq!(baseline_rates, [a.baseline_rates, b.baseline_rates].concat());
        let mut sum = GradSum { parts: vec![a.grads, b.grads], sum: GradientsParams::new() };
        state.policy.visit(&mut sum);
        let expected = crate::model::gradients(&state.policy, &sum.sum);
        let got = crate::model::gradients(&state.policy, &grads);
        assert_eq!(got, expected, "imitation {imitation}");

        // Gradient accumulation: one worker taking the batch in chunks of 3 computes what
        // the two workers computed, to the bit.
        let micro = TrainConfig { workers: 1, micro_batch: 3, ..(*config).clone() };
        let accumulated = BatchStep { config: &micro, ..step }.run(&state.policy.valid().train(), &instances).unwrap();
        assert_eq!(accumulated.loss, loss, "imitation {imitation}");
        assert_eq!(accumulated.imitation_loss, imitation_loss);
        assert_eq!(accumulated.rates, rates);
        assert_eq!(accumulated.baseline_rates, baseline_rates);
        assert_eq!(crate::model::gradients(&state.policy, &accumulated.grads), got, "imitation {imitation}");

        let single = TrainConfig { workers: 1, ..(*config).clone() };
        let one = BatchStep { config: &single, ..step };
        let one_grads = one.run(&state.policy.valid().train(), &instances).unwrap().grads;
        let reached = crate::model::gradients(&state.policy, &one_grads);
        assert_eq!(reached.len(), got.len());
        assert!(!got.is_empty());
    }
    assert!(TrainConfig::from_toml(&CONFIG.replace("workers = 2", "workers = 7"))
        .unwrap_err()
        .to_string()
        .contains("must not exceed batch_size"));
    for bad in ["0.0", "-0.5", "nan", "inf"] {
        let refused = TrainConfig::from_toml(&CONFIG.replace("workers = 2", &format!("sampling_temperature = {bad}")));
        assert!(refused.unwrap_err().to_string().contains("sampling_temperature"), "{bad}");
    }
    assert!(TrainConfig::from_toml(&CONFIG.replace("workers = 2", "sampling_temperature = 0.5")).is_ok());
    for bad in ["0.5", "nan", "inf"] {
        let shared = CONFIG.replace("workers = 2", &format!("baseline = \"shared\"\nleader_reward = {bad}"));
        assert!(TrainConfig::from_toml(&shared).unwrap_err().to_string().contains("leader_reward"), "{bad}");
    }
    assert!(TrainConfig::from_toml(&CONFIG.replace("workers = 2", "leader_reward = 2.0"))
        .unwrap_err()
        .to_string()
        .contains("goes with baseline = \"shared\""));
    assert!(
        TrainConfig::from_toml(&CONFIG.replace("workers = 2", "baseline = \"shared\"\nleader_reward = 2.0")).is_ok()
    );
    assert!(TrainConfig::from_toml(&CONFIG.replace("workers = 2", "shared_views = 9"))
        .unwrap_err()
        .to_string()
        .contains("between 2 and 8"));
    assert!(TrainConfig::from_toml(&CONFIG.replace("workers = 2", "workers = 0"))
        .unwrap_err()
        .to_string()
        .contains("workers must be at least 1"));
}

/// Under `imitation_weight` a REINFORCE step's loss is REINFORCE's plus the weight times
/// the imitation term, and so is its gradient: the step is linear in the weight, with the
/// same episodes and the same teacher whatever the weight. The term is refused with a
/// labelled set and when it is negative.
#[test]
fn the_imitation_term_adds_its_weight_times_the_imitation_loss() {
    let base = TrainConfig::from_toml(&CONFIG.replace("workers = 2", "workers = 1\nteacher_start = \"policy-prefix\""))
        .unwrap();
    let device = Device::flex();
    let state = initial(&base, &device);
    let policy_config = base.policy_config().unwrap();
    let (training, inference) = (device.clone().autodiff(), device.clone().without_autodiff());
    let instances = training_batch(&base, 1, 0).unwrap();
    let step_with = |weight: f64| {
        let config = TrainConfig { imitation_weight: weight, ..base.clone() };
        let step = BatchStep {
            config: &config,
            policy_config: &policy_config,
            baseline: &state.baseline,
            imitation: false,
            labelled: None,
            batch_seed: 31,
            training: &training,
            inference: &inference,
        };
        let result = step.run(&state.policy, &instances).unwrap();
        let grads = crate::model::gradients(&state.policy, &result.grads);
        (result, grads)
    };
    let (none, g0) = step_with(0.0);
    let (one, g1) = step_with(1.0);
    let (three, g3) = step_with(3.0);
    assert_eq!(none.imitation_loss, 0.0);
    assert!(one.imitation_loss > 0.0);
    assert_eq!(one.imitation_loss, three.imitation_loss);
    assert_eq!((none.rates.clone(), none.baseline_rates.clone()), (one.rates.clone(), one.baseline_rates.clone()));
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-4 * (1.0 + a.abs().max(b.abs()));
    assert!(close(one.loss - none.loss, one.imitation_loss), "{} {} {}", one.loss, none.loss, one.imitation_loss);
    assert!(close(three.loss - none.loss, 3.0 * one.imitation_loss));
    let (mut moved, mut largest) = (0.0f64, 0.0f64);
    for ((a, b), c) in g0.iter().flatten().zip(g1.iter().flatten()).zip(g3.iter().flatten()) {
        let (a, b, c) = (f64::from(*a), f64::from(*b), f64::from(*c));
        largest = largest.max(a.abs()).max(c.abs());
        moved = moved.max((b - a).abs());
        assert!((c - a - 3.0 * (b - a)).abs() <= 1e-3 * (1.0 + c.abs()), "{a} {b} {c}");
    }
    assert!(moved > 1e-4 * largest, "the imitation term changed no gradient");

    // A run records the term's mean in the REINFORCE epochs that have it, and only there.
    let short = "workers = 1\nepochs = 2\nimitation_epochs = 1\ninstances_per_epoch = 6\nvalidation_instances = 6";
    for weight in [0.0, 0.5] {
        let text = CONFIG.replace("workers = 2", &format!("{short}\nimitation_weight = {weight}"));
        let config = TrainConfig::from_toml(&text).unwrap();
        let state = train(&config, initial(&config, &device), None, &device, &mut Recorder(Vec::new())).unwrap();
        assert_eq!(state.history[0].mean_imitation_loss, None);
        let term = state.history[1].mean_imitation_loss;
        assert_eq!(term.is_some(), weight > 0.0);
        assert!(term.is_none_or(|t| t > 0.0), "{term:?}");
    }
    let err = TrainConfig::from_toml(&CONFIG.replace("workers = 2", "imitation_weight = -0.1")).unwrap_err();
    assert!(err.to_string().contains("imitation_weight (-0.1) must be a number of at least 0"), "{err}");
    let err = TrainConfig::from_toml(
        &CONFIG
            .replace("workers = 2", "imitation_weight = 0.1\nlabels = \"set.jsonl\"\nepochs = 2\nimitation_epochs = 1"),
    )
    .unwrap_err();
    assert!(err.to_string().contains("the labelled set teaches only the imitation epochs"), "{err}");
    let err = TrainConfig::from_toml(
        &CONFIG.replace("teacher_iterations = 10", "teacher_iterations = 0\nimitation_weight = 0.1"),
    )
    .unwrap_err();
    assert!(err.to_string().contains("teacher_iterations must be at least 1"), "{err}");
}

/// The log-probability `policy` gives each episode (its trace's picks, in the order
/// they were made), scored on the training device as the loss scores it.
fn episode_log_probs(
    policy: &PolicyNetwork,
    policy_config: &PolicyConfig,
    views: &[Instance],
    rollouts: &[crate::policy::Rollout],
    device: &Device,
) -> Vec<f64> {
    let refs: Vec<&Instance> = views.iter().collect();
    let traces: Vec<crate::plan::Trace> = rollouts.iter().map(|r| r.trace.clone()).collect();
    let log_probs =
        Decoding::new(policy, policy_config, device).score_teachers(&refs, &traces, Default::default()).unwrap();
    log_probs.detach().into_data().try_to_vec::<f32>().unwrap().into_iter().map(f64::from).collect()
}

/// One REINFORCE step moves probability towards the episodes that beat their baseline.
/// With the shared baseline, the step's own sampled episodes change log-probability so
/// that their advantage-weighted sum rises and the episodes above their instance's mean
/// gain more than those below it. And one episode alone, given a positive advantage,
/// becomes more likely, given a negative one less. A flipped sign, or a loss whose
/// gradient does not reach the policy, fails this.
#[test]
fn a_reinforce_step_makes_above_baseline_episodes_more_likely() {
    let views_per = 4;
    let device = Device::flex();
    let (training, inference) = (device.clone().autodiff(), device.clone().without_autodiff());
    // A network whose sampled episodes differ in reward: an untrained one may send
    // every UAV home at once. Seeds are tried in order, so the test is the same every run.
    let (config, state, instances, views, sampled, advantages) = (0..32)
        .find_map(|seed| {
            let text = LEARNABLE
                .replace("seed = 21", &format!("seed = {seed}"))
                .replace("BASELINE", "shared")
                .replace("RATE", "1e-3")
                .replace("BATCH", "4")
                .replace("EPOCHS", "1")
                .replace("validation_instances = 64", "validation_instances = 4");
            let config = TrainConfig::from_toml(&format!("shared_views = {views_per}\n{text}")).unwrap();
            let state = initial(&config, &device);
            let instances = training_batch(&config, 1, 0).unwrap();
            let views: Vec<Instance> =
                instances.iter().flat_map(|i| (0..views_per).map(move |k| transformed(i, k))).collect();
            let refs: Vec<&Instance> = views.iter().collect();
            let policy_config = config.policy_config().unwrap();
            let sampling = Selection::sample(derive_seed(11, 0));
            let sampled =
                Decoding::new(&state.policy, &policy_config, &training).selection(sampling).run(&refs).unwrap();
            let rates = completion_rates(&views, sampled.rollouts.iter().map(|r| r.reward));
            let advantages = shared_advantages(&rates, views_per, 1.0);
            let mixed = advantages.iter().any(|&a| a > 1e-9) && advantages.iter().any(|&a| a < -1e-9);
            mixed.then_some((config, state, instances, views, sampled, advantages))
        })
        .expect("one of 32 seeds gives episodes of different rewards");
    let policy_config = config.policy_config().unwrap();
    let step = BatchStep {
        config: &config,
        policy_config: &policy_config,
        baseline: &state.baseline,
        imitation: false,
        labelled: None,
        batch_seed: 11,
        training: &training,
        inference: &inference,
    };
    let before = episode_log_probs(&state.policy, &policy_config, &views, &sampled.rollouts, &training);
    let StepResult { grads, baseline_rates: means, .. } = step.run(&state.policy, &instances).unwrap();
    let rates = completion_rates(&views, sampled.rollouts.iter().map(|r| r.reward));
    let expected_means: Vec<f64> = rates.chunks(views_per).map(|g| g.iter().sum::<f64>() / g.len() as f64).collect();
    assert_eq!(means, expected_means, "the step sampled other episodes than the test replays");
    let TrainState { policy, mut optimizer, .. } = state.clone();
    let policy = optimizer.step(config.learning_rate, policy, grads);
    let after = episode_log_probs(&policy, &policy_config, &views, &sampled.rollouts, &training);
    let change: Vec<f64> = after.iter().zip(&before).map(|(a, b)| a - b).collect();
    let weighted: f64 = advantages.iter().zip(&change).map(|(a, c)| a * c).sum();
    assert!(
        weighted > 0.0,
        "the advantage-weighted log-probability fell: {weighted} (advantages {advantages:?}, changes {change:?})"
    );
    let mean_change = |above: bool| {
        let picked: Vec<f64> = advantages
            .iter()
            .zip(&change)
            .filter(|(a, _)| if above { **a > 1e-9 } else { **a < -1e-9 })
            .map(|(_, c)| *c)
            .collect();
        picked.iter().sum::<f64>() / picked.len() as f64
    };
    assert!(
        mean_change(true) > mean_change(false),
        "above-baseline episodes gained {} and below-baseline ones {}",
        mean_change(true),
        mean_change(false)
    );

    for sign in [1.0, -1.0] {
        let one = &views[..1];
        let single = step.decode(&state.policy, &[&one[0]], Selection::sample(5), true, &training).unwrap();
        let before = episode_log_probs(&state.policy, &policy_config, one, &single.rollouts, &training)[0];
        let loss = reinforce_loss(&[sign], single.log_probs, &training);
        let grads = GradientsParams::from_grads(loss.backward(), &state.policy);
        let TrainState { policy, mut optimizer, .. } = state.clone();
        let policy = optimizer.step(config.learning_rate, policy, grads);
        let after = episode_log_probs(&policy, &policy_config, one, &single.rollouts, &training)[0];
        assert!(
            (after - before) * sign > 0.0,
            "advantage {sign}: the episode's log-probability went from {before} to {after}"
        );
    }
}

/// A spec of single values draws exactly the instances it always drew (no draws are
/// spent on its fields); a spec of ranges and lists gives each batch its own size,
/// team, layout and base, shared by the batch's instances and within the ranges; bad
/// ranges and lists are refused with the entry named.
#[test]
fn data_specs_draw_a_configuration_per_batch() {
    let fixed = TrainConfig::from_toml(CONFIG).unwrap();
    let batch = training_batch(&fixed, 2, 1).unwrap();
    let stream = derive_seed(fixed.seed, 2 << 32 | 1);
    let expected: Vec<Instance> = (0..batch.len() as u64)
        .map(|i| generate(&GeneratorConfig::new(Structure::Mixed, 10, 2, 1.8), stream, i).unwrap())
        .collect();
    assert_eq!(batch, expected);

    let wide = CONFIG.replace(
        "structure = \"mixed\"\ntasks = 10\nuavs = 2\nrange = 1.8",
        "structure = [\"mixed\", \"long-chain\"]\ntasks = [8, 30]\nuavs = [1, 4]\nrange = [1.0, 2.5]\nlayout = [\"disk\", \"square\", \"clusters\", \"ring\"]\nbase = [\"annulus\", \"anywhere\"]\ndeps = [0.0, 1.0]\ndepth = [2, 6]",
    );
    let config = TrainConfig::from_toml(&wide).unwrap();
    assert_eq!(TrainConfig::from_toml(&config.to_toml()).unwrap(), config, "a wide spec round-trips through TOML");
    let mut sizes = Vec::new();
    let mut names = Vec::new();
    for b in 0..24 {
        let batch = training_batch(&config, 1, b).unwrap();
        let (tasks, uavs) = (batch[0].num_tasks(), batch[0].num_uavs());
        assert!(batch.iter().all(|i| i.num_tasks() == tasks && i.num_uavs() == uavs), "batch {b} mixes sizes");
        assert!((8..=30).contains(&tasks) && (1..=4).contains(&uavs), "batch {b}: T{tasks}U{uavs}");
        let range = batch[0].uavs()[0].range;
        assert!((1.0..=2.5).contains(&range), "batch {b}: range {range}");
        sizes.push((tasks, uavs));
        names.push(batch[0].name().to_string());
    }
    sizes.sort_unstable();
    sizes.dedup();
    assert!(sizes.len() > 10, "24 batches drew only {sizes:?}");
    for word in ["-square", "-clusters", "-ring", "-base-anywhere", "long-chain"] {
        assert!(names.iter().any(|n| n.contains(word)), "no batch drew {word}: {names:?}");
    }
    let validation = validation_set(&config).unwrap();
    let mut validation_sizes: Vec<usize> = validation.iter().map(|i| i.num_tasks()).collect();
    validation_sizes.dedup();
    assert!(validation_sizes.len() > 1, "the validation set draws its instances from the spec too");

    for (bad, says) in [
        ("tasks = [30, 8]", "data[0]: tasks: [30, 8] is not a range"),
        ("layout = []", "data[0]: layout: the list is empty"),
        ("deps = 1.5", "data[0]: deps must lie from 0 to 1"),
        ("depth = 0", "data[0]: depth must be at least 1"),
        ("base = \"moon\"", "unknown base placement"),
    ] {
        let text = if bad.starts_with("tasks") {
            CONFIG.replace("tasks = 10", bad)
        } else {
            CONFIG.replace("range = 1.8", &format!("range = 1.8\n{bad}"))
        };
        let err = TrainConfig::from_toml(&text).unwrap_err().to_string();
        assert!(err.contains(says), "{bad}: {err}");
    }
}

/// Records each epoch's validation ATCR; keeps no files.
struct Recorder(Vec<f64>);

impl TrainObserver for Recorder {
    fn now(&self) -> f64 {
        0.0
    }
    fn batch_done(&mut self, _: BatchProgress) {}
    fn epoch_done(&mut self, _: &TrainConfig, _: &TrainState, record: &EpochRecord) -> Result<(), TrainError> {
        self.0.push(record.validation_atcr);
        Ok(())
    }
}

/// REINFORCE learns: on a small family where the order of the tasks decides how many
/// get done within the range, a few seeded epochs of either baseline raise the greedy
/// validation ATCR by a clear margin over the untrained network's on the same set.
/// (Measured: from 37.3 to 45.9 with the greedy rollout, to 51.7 with the shared
/// baseline; the greedy heuristic scores about 56 on this family and the search 70.)
#[test]
fn reinforce_learns_a_learnable_family_with_either_baseline() {
    for (baseline, rate, batch, epochs) in [("greedy-rollout", "2e-3", "128", "24"), ("shared", "3e-3", "32", "12")] {
        let text = LEARNABLE
            .replace("BASELINE", baseline)
            .replace("RATE", rate)
            .replace("BATCH", batch)
            .replace("EPOCHS", epochs);
        let config = TrainConfig::from_toml(&text).unwrap();
        let device = Device::flex();
        let state = initial(&config, &device);
        // The initial state's baseline is the untrained network, validated greedily.
        let untrained = 100.0 * state.baseline_validation.iter().sum::<f64>() / state.baseline_validation.len() as f64;
        let mut recorder = Recorder(Vec::new());
        train(&config, state, None, &device, &mut recorder).unwrap();
        let best = recorder.0.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(
            best >= untrained + LEARNING_MARGIN,
            "{baseline}: validation ATCR {:?} against {untrained:.2} untrained",
            recorder.0
        );
    }
}

/// `teacher_scoring = "side-by-side"` gives the imitation loss of scoring round by
/// round (up to the order of the sums), and is refused without frozen statistics.
#[test]
fn imitation_scored_side_by_side_is_imitation_scored_by_rounds() {
    let frozen = CONFIG.replace("[model]", "[model]\nfrozen_decoder_statistics = true");
    let rounds = TrainConfig::from_toml(&frozen).unwrap();
    let side = TrainConfig::from_toml(&frozen.replace("workers = 2", "teacher_scoring = \"side-by-side\"")).unwrap();
    assert_eq!(side.teacher_scoring, TeacherScoring::SideBySide);
    let device = Device::flex();
    let state = initial(&rounds, &device);
    let policy_config = rounds.policy_config().unwrap();
    let instances = training_batch(&rounds, 1, 0).unwrap();
    let loss = |config: &TrainConfig| -> f32 {
        imitation(config, &state.policy, &state.baseline, &policy_config, &instances, &device).unwrap().0.into_scalar()
    };
    let (a, b) = (loss(&rounds), loss(&side));
    assert!((a - b).abs() <= 1e-5 * a.abs().max(1.0), "{a} against {b}");
    let err = TrainConfig::from_toml(&CONFIG.replace("workers = 2", "teacher_scoring = \"side-by-side\""))
        .unwrap_err()
        .to_string();
    assert!(err.contains("needs [model] frozen_decoder_statistics = true"), "{err}");
}

/// The largest distance of any layer's channel weights from equal weights.
fn channel_spread(policy: &PolicyNetwork) -> f64 {
    let weights = policy.encoder.channel_weights();
    let channels = weights[0].dims()[0] as f64;
    weights
        .into_iter()
        .flat_map(|w| w.into_data().try_to_vec::<f32>().unwrap())
        .map(|w| (f64::from(w) - 1.0 / channels).abs())
        .fold(0.0, f64::max)
}

/// The CGA channel weights move when their logits are scaled. On deep chains (every
/// task an anchor, chains of up to 7 hops), where the successor and predecessor
/// channels carry what the precedence masks depend on, a small network imitates the
/// search for a few epochs. With the paper's parametrization the channel weights stay
/// within a few thousandths of equal weights, because Adam moves a parameter by about
/// the learning rate per step; with the logits scaled by 100 they leave them
/// (docs/TRAINING.md has the measurements).
#[test]
fn the_channel_weights_move_on_deep_chains_when_their_logits_are_scaled() {
    let text = |scale: f64| {
        format!(
            r#"
seed = 3
epochs = 8
imitation_epochs = 8
instances_per_epoch = 256
batch_size = 32
validation_instances = 8
learning_rate = 1e-3
teacher_iterations = 20

[model]
d_model = 32
n_heads = 2
d_ff = 64
n_layers = 1
logit_scale = {scale}

[[data]]
structure = "long-chain"
tasks = 20
uavs = 2
range = 2.0
deps = 1.0
depth = 7
"#
        )
    };
    let device = Device::flex();
    let mut spreads = Vec::new();
    for scale in [1.0, 100.0] {
        let config = TrainConfig::from_toml(&text(scale)).unwrap();
        let state = initial(&config, &device);
        assert!(channel_spread(&state.policy) < 1e-6);
        let state = train(&config, state, None, &device, &mut Recorder(Vec::new())).unwrap();
        spreads.push(channel_spread(&state.policy));
    }
    assert!(spreads[0] < 0.01, "the paper's logits moved {:.4}", spreads[0]);
    assert!(spreads[1] > 0.05, "the scaled logits moved only {:.4}", spreads[1]);
}

/// Started from the policy's own greedy plans, whole or after some of their rounds,
/// the teacher is never worse than them.
#[test]
fn a_teacher_started_from_the_policy_never_trails_the_policy() {
    for (name, start) in [("policy", TeacherStart::Policy), ("policy-prefix", TeacherStart::PolicyPrefix)] {
        let config =
            TrainConfig::from_toml(&CONFIG.replace("workers = 2", &format!("teacher_start = \"{name}\""))).unwrap();
        assert_eq!(config.teacher_start, start);
        let device = Device::flex();
        let state = initial(&config, &device);
        let policy_config = config.policy_config().unwrap();
        let instances = training_batch(&config, 1, 0).unwrap();
        // The policy's greedy plans with batch statistics, as in training.
        let autodiff = device.clone().autodiff();
        let refs: Vec<&Instance> = instances.iter().collect();
        let policy = state.policy.valid().train();
        let decoded = Decoding::new(&policy, &policy_config, &autodiff).run(&refs).unwrap();
        let own = completion_rates(&instances, decoded.rollouts.iter().map(|r| r.reward));
        let (loss, teacher, start) =
            imitation(&config, &policy, &state.baseline, &policy_config, &instances, &device).unwrap();
        assert_eq!(start, own, "{name}");
        assert!(teacher.iter().zip(&start).all(|(t, s)| t >= s), "{name}: {teacher:?} against {start:?}");
        let loss: f32 = loss.into_scalar();
        assert!(loss.is_finite() && loss > 0.0, "{name}: loss {loss}");
    }
    let bad =
        TrainConfig::from_toml(&CONFIG.replace("workers = 2", "teacher_start = \"oracle\"")).unwrap_err().to_string();
    assert!(bad.contains("unknown variant `oracle`"), "{bad}");
}

/// Several teacher plans per instance: the loss is minus the log of the summed probabilities
/// of each instance's best plans, averaged over the instances, finite for plans a thousand
/// nats apart, with no gradient to a plan below its instance's best (or below it by more
/// than the slack).
#[test]
fn several_teacher_plans_are_scored_as_the_set_of_the_best() {
    let device = Device::flex().autodiff();
    let values = vec![-1.0f32, -2.0, -3.0, -50.0, -1000.0, -1001.0];
    let log_probs = Tensor::<1>::from_data(TensorData::new(values, [6]), &device).require_grad();
    let rewards = [5.0, 5.0, 4.0, 3.0, 2.0, 2.0];
    let (loss, best) = best_plans_loss(log_probs.clone(), &rewards, 2, 0.0, &device);
    assert_eq!(best, vec![5.0, 4.0, 2.0]);
    let tie = 1.0 - (1.0 + (-1.0f64).exp()).ln();
    let expected = (tie + 3.0 + (999.0 + tie)) / 3.0;
    let got = f64::from(loss.clone().into_scalar::<f32>());
    assert!((got - expected).abs() < 1e-3, "loss {got}, expected {expected}");
    let grads = loss.backward();
    let grad: Vec<f32> = log_probs.grad(&grads).unwrap().into_data().iter::<f32>().collect();
    let share = 1.0 / (1.0 + (-1.0f64).exp());
    let expected = [-share / 3.0, -(1.0 - share) / 3.0, -1.0 / 3.0, 0.0, -share / 3.0, -(1.0 - share) / 3.0];
    for (g, e) in grad.iter().zip(expected) {
        assert!((f64::from(*g) - e).abs() < 1e-5, "gradient {grad:?}, expected {expected:?}");
    }
    // With a slack of one task the second instance's plans are both in its set.
    let (loss, _) = best_plans_loss(log_probs, &rewards, 2, 1.0, &device);
    let both = 3.0 - (1.0 + (-47.0f64).exp()).ln();
    let expected = (tie + both + (999.0 + tie)) / 3.0;
    let got = f64::from(loss.into_scalar::<f32>());
    assert!((got - expected).abs() < 1e-3, "loss {got}, expected {expected}");
}

/// With `teacher_plans = 3` each instance's teacher is the best of three searches, the first
/// of which is the one-plan teacher's search, so its completion rate never trails the one
/// plan's, from the same starts; `teacher_plans` is refused at 0 and beside a labelled set,
/// and `teacher_plan_slack` below 0.
#[test]
fn the_best_of_several_teacher_plans_never_trails_one() {
    let one = TrainConfig::from_toml(&CONFIG.replace("workers = 2", "teacher_start = \"policy-prefix\"")).unwrap();
    let three = TrainConfig { teacher_plans: 3, ..one.clone() };
    let device = Device::flex();
    let state = initial(&one, &device);
    let policy_config = one.policy_config().unwrap();
    let instances = training_batch(&one, 1, 0).unwrap();
    let policy = state.policy.valid().train();
    let (loss_one, teacher_one, start_one) =
        imitation(&one, &policy, &state.baseline, &policy_config, &instances, &device).unwrap();
    let (loss_three, teacher_three, start_three) =
        imitation(&three, &policy, &state.baseline, &policy_config, &instances, &device).unwrap();
    assert_eq!(start_one, start_three);
    assert!(teacher_three.iter().zip(&teacher_one).all(|(t, o)| t >= o), "{teacher_three:?} against {teacher_one:?}");
    for loss in [loss_one, loss_three] {
        let loss: f32 = loss.into_scalar();
        assert!(loss.is_finite() && loss > 0.0, "loss {loss}");
    }
    let zero = TrainConfig::from_toml(&CONFIG.replace("workers = 2", "teacher_plans = 0")).unwrap_err().to_string();
    assert!(zero.contains("teacher_plans must be at least 1"), "{zero}");
    let slack =
        TrainConfig::from_toml(&CONFIG.replace("workers = 2", "teacher_plan_slack = -1")).unwrap_err().to_string();
    assert!(slack.contains("teacher_plan_slack (-1) must be"), "{slack}");
    let labelled =
        CONFIG.replace("workers = 2", "teacher_plans = 2\nlabels = \"set.jsonl\"\nepochs = 2\nimitation_epochs = 1");
    let labelled = TrainConfig::from_toml(&labelled).unwrap_err().to_string();
    assert!(labelled.contains("teacher_plans (2) is for the search teacher"), "{labelled}");
}

/// With `teacher_beam` the teacher is the baseline's beam search: its plans are those of
/// `beam_search`, never below the baseline's greedy plans, and the loss is positive when
/// it improved on one of them and zero otherwise; a
/// beam does not go with a teacher started from the policy, and a bad beam is named.
#[test]
fn a_beam_teacher_is_the_baselines_beam_search() {
    let config = TrainConfig::from_toml(&CONFIG.replace("workers = 2", "teacher_beam = \"2x3\"")).unwrap();
    let beam = crate::beam::Beam { width: 2, expansion: 3 };
    assert_eq!(config.teacher_beam, Some(beam));
    let device = Device::flex();
    let state = initial(&config, &device);
    let policy_config = config.policy_config().unwrap();
    let instances = training_batch(&config, 1, 0).unwrap();
    let (loss, teacher, greedy) =
        imitation(&config, &state.policy, &state.baseline, &policy_config, &instances, &device).unwrap();
    let searched: Vec<f64> = instances
        .iter()
        .map(|i| {
            crate::model::decode::beam_search(&state.baseline, &policy_config, i, EnvOptions::default(), beam, &device)
                .unwrap()
                .reward
        })
        .collect();
    assert_eq!(teacher, completion_rates(&instances, searched.into_iter()));
    assert!(teacher.iter().zip(&greedy).all(|(t, g)| t >= g), "{teacher:?} against {greedy:?}");
    // Only the instances the beam search improved on are scored.
    let loss: f32 = loss.into_scalar();
    let improved = teacher.iter().zip(&greedy).any(|(t, g)| t > g);
    assert!(loss.is_finite() && (loss > 0.0) == improved, "loss {loss}, improved {improved}");
    let both = CONFIG.replace("workers = 2", "teacher_beam = \"2x3\"\nteacher_start = \"policy\"");
    let err = TrainConfig::from_toml(&both).unwrap_err().to_string();
    assert!(err.contains("teacher_start goes with the search teacher"), "{err}");
    let err =
        TrainConfig::from_toml(&CONFIG.replace("workers = 2", "teacher_beam = \"wide\"")).unwrap_err().to_string();
    assert!(err.contains("write WIDTHxEXPANSION"), "{err}");
}

/// With `teacher_views` the teacher is the best of the baseline's greedy plans on the 8
/// symmetries: its completion is that best, never below the greedy plan of the instance as
/// it is, and the loss is positive when a view improved on that plan and zero otherwise; the
/// views do not go with another teacher.
#[test]
fn a_views_teacher_is_the_baselines_best_view() {
    // Twice the tasks, a short range, and no UAV home while a task is open to it (the
    // untrained network would send every UAV home at once), so that the views' plans differ.
    let text = CONFIG.replace("workers = 2", "teacher_views = true").replace("tasks = 10", "tasks = 20");
    let text = text.replace("n_layers = 1", "n_layers = 1\nreturn_when_stuck = true");
    let config = TrainConfig::from_toml(&text.replace("range = 1.8", "range = 1.0")).unwrap();
    assert!(config.teacher_views);
    let device = Device::flex();
    let state = initial(&config, &device);
    let policy_config = config.policy_config().unwrap();
    let mut improved_somewhere = false;
    for batch in 0..3 {
        let instances = training_batch(&config, 1, batch).unwrap();
        let (loss, teacher, greedy) =
            imitation(&config, &state.policy, &state.baseline, &policy_config, &instances, &device).unwrap();
        let best: Vec<f64> = instances
            .iter()
            .map(|instance| {
                (0..crate::symmetry::SYMMETRIES)
                    .map(|k| {
                        let view = crate::symmetry::transformed(instance, k);
                        let plan = crate::model::decode::plan(
                            &state.baseline,
                            &policy_config,
                            &view,
                            EnvOptions::default(),
                            Default::default(),
                            &device,
                        )
                        .unwrap()
                        .plan;
                        crate::mdp::replay(instance, &plan, EnvOptions::default()).map_or(0.0, |env| env.reward())
                    })
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .collect();
        assert_eq!(teacher, completion_rates(&instances, best.into_iter()));
        assert!(teacher.iter().zip(&greedy).all(|(t, g)| t >= g), "{teacher:?} against {greedy:?}");
        let loss: f32 = loss.into_scalar();
        let improved = teacher.iter().zip(&greedy).any(|(t, g)| t > g);
        improved_somewhere |= improved;
        assert!(loss.is_finite() && (loss > 0.0) == improved, "loss {loss}, improved {improved}");
    }
    assert!(improved_somewhere, "no view improved on a greedy plan in three batches: the test checks nothing");
    for other in ["teacher_beam = \"2x2\"", "teacher_start = \"policy\""] {
        let both = CONFIG.replace("workers = 2", &format!("teacher_views = true\n{other}"));
        let err = TrainConfig::from_toml(&both).unwrap_err().to_string();
        assert!(err.contains("teacher_views names the teacher"), "{other}: {err}");
    }
}

/// The two teacher orders score the same teacher plans (the same search, seeded the
/// same way) and differ only in the loss: the set's probability is above one order's.
#[test]
fn imitation_scores_the_teacher_in_the_configured_order() {
    let trace = TrainConfig::from_toml(CONFIG).unwrap();
    assert_eq!(trace.teacher_order, TeacherOrder::Trace);
    let set = TrainConfig::from_toml(&CONFIG.replace("workers = 2", "teacher_order = \"policy\"")).unwrap();
    assert_eq!(set.teacher_order, TeacherOrder::Policy);
    let device = Device::flex();
    let state = initial(&trace, &device);
    let policy_config = trace.policy_config().unwrap();
    let instances = training_batch(&trace, 1, 0).unwrap();
    let (loss_trace, teacher_trace, _) =
        imitation(&trace, &state.policy, &state.baseline, &policy_config, &instances, &device).unwrap();
    let (loss_set, teacher_set, _) =
        imitation(&set, &state.policy, &state.baseline, &policy_config, &instances, &device).unwrap();
    assert_eq!(teacher_trace, teacher_set);
    let (loss_trace, loss_set): (f32, f32) = (loss_trace.into_scalar(), loss_set.into_scalar());
    assert!(loss_set < loss_trace, "set {loss_set}, trace order {loss_trace}");
    let bad =
        TrainConfig::from_toml(&CONFIG.replace("workers = 2", "teacher_order = \"random\"")).unwrap_err().to_string();
    assert!(bad.contains("unknown variant `random`"), "{bad}");
}

/// Weight averaging is off unless asked for, and a decay outside [0, 1) is refused.
#[test]
fn weight_averaging_is_configured_with_a_decay_below_one() {
    let plain = TrainConfig::from_toml(CONFIG).unwrap();
    assert!(initial(&plain, &Device::flex()).average.is_none());
    let averaged = TrainConfig::from_toml(&CONFIG.replace("workers = 2", "average_decay = 0.99")).unwrap();
    assert!(initial(&averaged, &Device::flex()).average.is_some());
    for bad in ["1.0", "-0.5"] {
        let error = TrainConfig::from_toml(&CONFIG.replace("workers = 2", &format!("average_decay = {bad}")))
            .unwrap_err()
            .to_string();
        assert!(error.contains("average_decay") && error.contains("below 1"), "{error}");
    }
}

/// Shared-baseline advantages are each reward minus its group's mean, so they sum to
/// zero within every group; the leader reward scales the best episodes' alone.
#[test]
fn shared_advantages_sum_to_zero_within_each_instance_and_the_leaders_are_scaled() {
    let rewards = [0.5, 0.7, 0.9, 0.2, 0.2, 0.2, 1.0, 0.0, 0.5];
    let advantages = shared_advantages(&rewards, 3, 1.0);
    assert_eq!(advantages.len(), rewards.len());
    for group in advantages.chunks(3) {
        assert!(group.iter().sum::<f64>().abs() < 1e-12, "{group:?}");
    }
    assert!((advantages[0] + 0.2).abs() < 1e-12 && (advantages[2] - 0.2).abs() < 1e-12);
    assert!(advantages[3..6].iter().all(|a| a.abs() < 1e-12), "equal rewards have no advantage");
    // The leader reward multiplies the advantage of each group's best episodes (all of them
    // when they tie) and leaves every other advantage as it was.
    let leader = shared_advantages(&[0.5, 0.7, 0.9, 0.2, 0.6, 0.6, 0.3, 0.3, 0.3], 3, 3.0);
    let plain = shared_advantages(&[0.5, 0.7, 0.9, 0.2, 0.6, 0.6, 0.3, 0.3, 0.3], 3, 1.0);
    let best = [false, false, true, false, true, true, true, true, true];
    for ((l, p), best) in leader.iter().zip(&plain).zip(best) {
        let expected = if best { 3.0 * p } else { *p };
        assert!((l - expected).abs() < 1e-12, "{leader:?} against {plain:?}");
    }
    assert!(leader[6..].iter().all(|a| a.abs() < 1e-12), "equal rewards have no advantage, leaders or not");
}

/// Two label batches of CONFIG's mix at 10 iterations, and the set's text.
fn labelled(threads: usize) -> (LabelHeader, Vec<Vec<Label>>, String) {
    let header = LabelHeader::for_config(&TrainConfig::from_toml(CONFIG).unwrap(), 10);
    let batches: Vec<Vec<Label>> = (0..2).map(|b| header.label_batch(b, threads).unwrap()).collect();
    let text = header.to_line() + &batches.iter().flatten().map(Label::to_line).collect::<String>();
    (header, batches, text)
}

/// A labelled set reads back as written, whatever the threads that made it; each label is
/// the search's valid plan for its regenerated instance, never below the greedy
/// heuristic's, with its completion rate; an interrupted batch is left out, and a label out
/// of place or a broken line is named by its line.
#[test]
fn a_labelled_set_reads_back_with_valid_plans_and_leaves_out_an_interrupted_batch() {
    let (header, batches, text) = labelled(1);
    assert_eq!(labelled(3).2, text, "the labels do not depend on the threads");
    let read = LabelSet::read(&text).unwrap();
    assert_eq!(read.set.batches, batches);
    assert_eq!((read.complete_len, read.set.len()), (text.len(), 12));
    assert_eq!(read.set.clone().first(6).unwrap().batches, batches[..1]);
    for wrong in [0, 5, 18] {
        assert!(read.set.batches_of(wrong).unwrap_err().contains("are not whole batches of 6"), "{wrong}");
    }
    for (b, labels) in batches.iter().enumerate() {
        let instances = header.batch(b).unwrap();
        assert_eq!(instances, header.batch(b).unwrap());
        for (instance, label) in instances.iter().zip(labels) {
            let report = crate::validate::validate(instance, &label.plan(instance));
            assert!(report.is_valid(), "{:?}", report.violations);
            assert!((label.teacher * 100.0 - report.metrics.atcr).abs() < 1e-9);
            assert!(label.teacher >= label.heuristic);
        }
    }
    let first_batch = header.to_line().len() + batches[0].iter().map(|l| l.to_line().len()).sum::<usize>();
    // Cut within a line, and after a whole line of the second batch.
    for cut in [text.len() - 5, first_batch + batches[1][0].to_line().len()] {
        let read = LabelSet::read(&text[..cut]).unwrap();
        assert_eq!((read.set.batches.len(), read.complete_len), (1, first_batch));
    }
    let mut lines: Vec<&str> = text.split_inclusive('\n').collect();
    lines.swap(2, 3);
    let err = LabelSet::read(&lines.concat()).unwrap_err().to_string();
    assert!(err.starts_with("line 3: label of batch 0 instance 2 where batch 0 instance 1 was due"), "{err}");
    let err = LabelSet::read(&text.replacen("\"routes\"", "\"roots\"", 1)).unwrap_err().to_string();
    assert!(err.starts_with("line 2: not a label"), "{err}");
    assert_eq!(LabelSet::read(""), Err(LabelError::Empty));
    assert!(LabelSet::read("{}\n").unwrap_err().to_string().starts_with("line 1: not a labelled set's header"));
}

/// The epochs walk the labelled set pass after pass, every batch once per pass.
#[test]
fn the_epochs_walk_every_label_batch_once_per_pass() {
    // Three passes of five batches over epochs of two batches.
    let walked: Vec<usize> = (0..15).map(|i| LabelSet::batch_for(5, 3, 2, 1 + i / 2, i % 2)).collect();
    for pass in walked.chunks(5) {
        let mut sorted = pass.to_vec();
        sorted.sort_unstable();
        assert_eq!(sorted, vec![0, 1, 2, 3, 4], "{walked:?}");
    }
    assert_ne!(walked[..5], walked[5..10], "each pass has an order of its own");
}

/// With `labels`, the imitation epochs learn the set's stored plans: the rates the loss
/// reports are the labels', the run is deterministic, and a missing set, a set of another
/// batch size and a config that cannot use it are refused with what is wrong.
#[test]
fn imitation_from_a_labelled_set_learns_its_plans() {
    let (header, batches, _) = labelled(1);
    let set = LabelSet { header, batches };
    let text = CONFIG.replace(
        "workers = 2",
        "labels = \"set.jsonl\"\nepochs = 2\nimitation_epochs = 2\ninstances_per_epoch = 6\nvalidation_instances = 6",
    );
    let config = TrainConfig::from_toml(&text).unwrap();
    let device = Device::flex();
    let run = || {
        let mut recorder = Recorder(Vec::new());
        let state = train(&config, initial(&config, &device), Some(&set), &device, &mut recorder).unwrap();
        (state.history, recorder.0)
    };
    let (history, validation) = run();
    assert_eq!((history, validation.clone()), run());
    assert_eq!(validation.len(), 2);
    // Epoch 1 and 2 each imitate one of the two batches, in the first pass's order.
    let (teacher, heuristic) = set.mean_rates();
    let (h, _) = run();
    let mean_teacher = (h[0].train_atcr + h[1].train_atcr) / 2.0;
    let mean_heuristic = (h[0].baseline_train_atcr + h[1].baseline_train_atcr) / 2.0;
    assert!((mean_teacher - teacher).abs() < 1e-9 && (mean_heuristic - heuristic).abs() < 1e-9);
    assert!(h.iter().all(|r| r.phase == Phase::Imitation && r.mean_loss > 0.0));
    // Under label_symmetries the same plans are learnt on symmetric views of the instances:
    // the same teacher, another loss, and a deterministic run.
    let views = TrainConfig::from_toml(&text.replace("labels = ", "label_symmetries = true\nlabels = ")).unwrap();
    let run_views = || train(&views, initial(&views, &device), Some(&set), &device, &mut Recorder(Vec::new())).unwrap();
    let (v, again) = (run_views().history, run_views().history);
    assert_eq!(v, again);
    for (a, b) in v.iter().zip(&h) {
        assert!(
            (a.train_atcr - b.train_atcr).abs() < 1e-9 && (a.baseline_train_atcr - b.baseline_train_atcr).abs() < 1e-9
        );
        assert!((a.mean_loss - b.mean_loss).abs() > 1e-6, "the views were not used: loss {}", a.mean_loss);
    }
    let err = TrainConfig::from_toml(&CONFIG.replace("seed = 5", "seed = 5\nlabel_symmetries = true"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("label_symmetries: there is no labelled set"), "{err}");

    let err = train(&config, initial(&config, &device), None, &device, &mut Recorder(Vec::new())).err().unwrap();
    assert!(err.to_string().contains("the labelled set set.jsonl was not given"), "{err}");
    let other = TrainConfig::from_toml(&text.replace("batch_size = 6", "batch_size = 3")).unwrap();
    let err = train(&other, initial(&other, &device), Some(&set), &device, &mut Recorder(Vec::new())).err().unwrap();
    assert!(err.to_string().contains("was labelled in batches of 6, and batch_size is 3"), "{err}");
    for (change, says) in [
        ("imitation_epochs = 2", "imitation_epochs is 0"),
        (
            "imitation_epochs = 2\nteacher_beam = \"2x2\"",
            "teacher_beam, teacher_views and teacher_start name other teachers",
        ),
    ] {
        let replaced = if change.contains("beam") {
            text.replace("imitation_epochs = 2", change)
        } else {
            text.replace(change, "")
        };
        let err = TrainConfig::from_toml(&replaced).unwrap_err().to_string();
        assert!(err.contains(says), "{change}: {err}");
    }
}

/// Every config the project ships (`configs/`, the stages of docs/TRAINING.md) parses and
/// passes the checks a run makes before it starts, so that a config's command line works
/// as written.
#[test]
fn every_shipped_config_is_accepted() {
    let folder = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let mut checked = 0;
    for entry in std::fs::read_dir(&folder).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).unwrap();
            let config = TrainConfig::from_toml(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            config.policy_config().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            checked += 1;
        }
    }
    assert!(checked > 50, "only {checked} configs in {}", folder.display());
}
