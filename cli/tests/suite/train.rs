//! Training as a user runs it: `c2t train`, killed at any moment and resumed, reaches the
//! same state as a run that was never interrupted.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use burn::prelude::*;

use crate::model::float_tensors;
use c2t::model::decode::Decoding;
use c2t::model::store::from_bytes;
use c2t::stats::paired_t_test_greater;
use c2t::train::TrainConfig;
use c2t::{generate, GeneratorConfig, Instance, Structure};

const CONFIG: &str = r#"
variant = "c2t-ja"
seed = 3
epochs = 4
instances_per_epoch = 48
batch_size = 8
validation_instances = 8
imitation_epochs = 1
teacher_iterations = 20

[model]
d_model = 16
n_heads = 2
d_ff = 32
n_layers = 1

[[data]]
structure = "mixed"
tasks = 12
uavs = 2
range = 1.8

[[data]]
structure = "long-chain"
tasks = 10
uavs = 3
range = 2.0
weight = 0.5
"#;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("c2t-train-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn train(out: &Path, config: &Path, resume: bool) -> std::process::Child {
    let mut command = Command::new(env!("CARGO_BIN_EXE_c2t"));
    command.args(["train", "--out", out.to_str().unwrap(), "--config", config.to_str().unwrap()]);
    if resume {
        command.arg("--resume");
    }
    command.stderr(std::process::Stdio::null()).spawn().unwrap()
}

/// The run's history without wall times, and the model's greedy behaviour on fixed
/// instances: what must not depend on interruptions.
fn outcome(out: &Path) -> (Vec<serde_json::Value>, Vec<c2t::Plan>, Vec<f32>) {
    let history = std::fs::read_to_string(out.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|line| {
            let mut record: serde_json::Value = serde_json::from_str(line).unwrap();
            record.as_object_mut().unwrap().remove("seconds");
            record
        })
        .collect();
    let device = Device::flex();
    let checkpoint = std::fs::read(out.join("checkpoint.c2tckpt")).unwrap();
    let (config, state) = c2t::train::restore(&checkpoint, &device).unwrap();
    let instances: Vec<Instance> =
        (0..4).map(|i| generate(&GeneratorConfig::new(Structure::Mixed, 12, 2, 1.8), 99, i).unwrap()).collect();
    let refs: Vec<&Instance> = instances.iter().collect();
    let (mut plans, mut log_probs) = (Vec::new(), Vec::new());
    for network in [Some(state.policy.fork(&device)), state.average] {
        let Some(network) = network else { continue };
        let decoded = Decoding::new(&network, &config.policy_config().unwrap(), &device).run(&refs).unwrap();
        plans.extend(decoded.rollouts.iter().map(|r| r.plan.clone()));
        log_probs.extend(decoded.log_probs.try_into_vec_as::<f32>().unwrap());
    }
    (history, plans, log_probs)
}

/// A model file as what it holds: its header, and every tensor's values. Burn gives each
/// parameter a random id per process and writes it into the file, so two processes never
/// write the same bytes; the ids carry no meaning beyond matching the optimizer's state.
fn model_contents(path: &Path) -> (c2t::model::store::ModelHeader, Vec<Vec<f32>>) {
    let (header, network) = from_bytes(&std::fs::read(path).unwrap(), &Device::flex()).unwrap();
    (header, float_tensors(&network))
}

/// A checkpoint as what it restores, wall times aside: the header (config, epoch, learning
/// rate, baseline validation, history without `seconds`) and the tensors of the policy, the
/// baseline and the weight average. The optimizer's moments are checked by training on.
fn checkpoint_contents(out: &Path) -> (serde_json::Value, Vec<Vec<Vec<f32>>>) {
    let bytes = std::fs::read(out.join("checkpoint.c2tckpt")).unwrap();
    let length = u32::from_le_bytes(bytes[..4].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&bytes[4..4 + length]).unwrap();
    for record in header["history"].as_array_mut().unwrap() {
        record.as_object_mut().unwrap().remove("seconds");
    }
    // The blob lengths depend on the ids' encodings, not on what the blobs hold.
    header.as_object_mut().unwrap().remove("lengths");
    header.as_object_mut().unwrap().remove("average_length");
    let (_, state) = c2t::train::restore(&bytes, &Device::flex()).unwrap();
    let mut networks = vec![float_tensors(&state.policy), float_tensors(&state.baseline)];
    networks.extend(state.average.as_ref().map(float_tensors));
    (header, networks)
}

fn copy_dir(from: &Path, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
    }
}

fn epochs_written(out: &Path) -> usize {
    std::fs::read_to_string(out.join("metrics.jsonl")).map_or(0, |text| text.lines().count())
}

/// A run killed (SIGKILL) right after each epoch's checkpoint in turn, and resumed, ends
/// where a run that was never interrupted ends: the same history, greedy plans, model file
/// byte for byte, and checkpoint (wall times aside).
#[test]
fn a_run_killed_after_any_epoch_and_resumed_matches_an_uninterrupted_one() {
    use std::os::unix::process::ExitStatusExt;
    let dir = scratch("kill");
    let config = dir.join("config.toml");
    // Two data-parallel workers: their threads must not make the run depend on timing. The
    // weight average is part of the state a resumed run must restore.
    std::fs::write(
        &config,
        CONFIG.replace("teacher_iterations = 20", "teacher_iterations = 20\nworkers = 2\naverage_decay = 0.9"),
    )
    .unwrap();
    let epochs = TrainConfig::from_toml(&std::fs::read_to_string(&config).unwrap()).unwrap().epochs;

    let whole = dir.join("whole");
    assert!(train(&whole, &config, false).wait().unwrap().success());
    let (history, plans, _) = outcome(&whole);
    assert_eq!(plans.len(), 8, "the policy's plans and the weight average's");
    assert_eq!(history.len(), epochs);
    assert!(history.iter().all(|record| record["validation_atcr"].is_number()));

    for kill_after in 1..epochs {
        // Kill as soon as epoch `kill_after`'s files land, so that the run dies inside the
        // next epoch, then resume it.
        let broken = dir.join(format!("broken-{kill_after}"));
        let mut child = train(&broken, &config, false);
        let started = Instant::now();
        while epochs_written(&broken) < kill_after && started.elapsed() < Duration::from_secs(300) {
            std::thread::sleep(Duration::from_millis(2));
        }
        child.kill().unwrap();
        let status = child.wait().unwrap();
        assert_eq!(status.signal(), Some(9), "after epoch {kill_after}: the run was not killed ({status})");
        let written = epochs_written(&broken);
        assert!(
            (kill_after..epochs).contains(&written),
            "killed after epoch {kill_after}, {written} of {epochs} epochs were written"
        );
        assert!(train(&broken, &config, true).wait().unwrap().success());

        assert_eq!(outcome(&whole), outcome(&broken), "killed after epoch {kill_after}");
        let model = broken.join("model.c2t");
        assert_eq!(
            model_contents(&model),
            model_contents(&whole.join("model.c2t")),
            "killed after epoch {kill_after}: the models differ"
        );
        assert_eq!(
            checkpoint_contents(&whole),
            checkpoint_contents(&broken),
            "killed after epoch {kill_after}: the checkpoints differ"
        );
        // One more epoch from each checkpoint: the same run only if the optimizer's moments
        // (and every other part of the state) were restored exactly.
        for run in [&whole, &broken] {
            let extended = dir.join(format!("extended-{kill_after}.toml"));
            std::fs::write(&extended, std::fs::read_to_string(&config).unwrap().replace("epochs = 4", "epochs = 5"))
                .unwrap();
            let again = dir.join(format!("again-{kill_after}-{}", run.file_name().unwrap().to_string_lossy()));
            copy_dir(run, &again);
            assert!(train(&again, &extended, true).wait().unwrap().success());
        }
        let again = |name: &str| dir.join(format!("again-{kill_after}-{name}"));
        assert_eq!(
            outcome(&again("whole")),
            outcome(&again(&format!("broken-{kill_after}"))),
            "one epoch on after a kill after epoch {kill_after}"
        );
        assert!(broken.join("curves.svg").is_file());
    }
}

#[test]
fn a_finished_run_is_not_overwritten_and_configs_are_checked() {
    let dir = scratch("guard");
    let config = dir.join("config.toml");
    std::fs::write(&config, CONFIG.replace("epochs = 4", "epochs = 1")).unwrap();
    let out = dir.join("run");
    assert!(train(&out, &config, false).wait().unwrap().success());
    let again = Command::new(env!("CARGO_BIN_EXE_c2t"))
        .args(["train", "--out", out.to_str().unwrap(), "--config", config.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("pass --resume"));

    // The trained model plans through the command line like any solver.
    let instances = dir.join("instances");
    let status = Command::new(env!("CARGO_BIN_EXE_c2t"))
        .args(["generate", "--tasks", "12", "--uavs", "2", "--count", "3", "--out", instances.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(status.status.success());
    let model = out.join("model.c2t");
    let eval = Command::new(env!("CARGO_BIN_EXE_c2t"))
        .args([
            "eval",
            instances.to_str().unwrap(),
            "--solver",
            "model",
            "--model",
            model.to_str().unwrap(),
            "--samples",
            "2",
            "--symmetries",
        ])
        .output()
        .unwrap();
    assert!(eval.status.success(), "{}", String::from_utf8_lossy(&eval.stderr));
    assert!(String::from_utf8_lossy(&eval.stdout).contains("model on 3 instances"));
    let missing = Command::new(env!("CARGO_BIN_EXE_c2t"))
        .args(["eval", instances.to_str().unwrap(), "--solver", "greedy", "--model", "nowhere.c2t"])
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&missing.stderr).contains("nowhere.c2t"),
        "{}",
        String::from_utf8_lossy(&missing.stderr)
    );
    let garbage = dir.join("garbage.c2t");
    std::fs::write(&garbage, b"nope").unwrap();
    let bad_model = Command::new(env!("CARGO_BIN_EXE_c2t"))
        .args(["eval", instances.to_str().unwrap(), "--solver", "model", "--model", garbage.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&bad_model.stderr).contains("not a c2t model file"));

    // A refused config or starting model says why and leaves no run folder behind.
    let refused = dir.join("refused.toml");
    std::fs::write(&refused, CONFIG.replace("epochs = 4", "epochs = 0")).unwrap();
    let never = dir.join("never");
    let output = Command::new(env!("CARGO_BIN_EXE_c2t"))
        .args(["train", "--out", never.to_str().unwrap(), "--config", refused.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("epochs must be at least 1"));
    let output = Command::new(env!("CARGO_BIN_EXE_c2t"))
        .args(["train", "--out", never.to_str().unwrap(), "--config", config.to_str().unwrap(), "--init"])
        .arg(&garbage)
        .output()
        .unwrap();
    assert!(!output.status.success());
    assert!(
        String::from_utf8_lossy(&output.stderr).contains("garbage.c2t"),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(!never.exists(), "a refused run made {}", never.display());

    let bad = TrainConfig::from_toml("epochs = 0").unwrap_err().to_string();
    assert!(bad.contains("epochs must be at least 1"), "{bad}");
    let bad = TrainConfig::from_toml("[model]\nwidth = 3").unwrap_err().to_string();
    assert!(bad.contains("unknown field \"width\""), "{bad}");
    let bad = TrainConfig::from_toml("[[data]]\nstructure = \"spiral\"\ntasks = 5\nuavs = 1\nrange = 1.0")
        .unwrap_err()
        .to_string();
    assert!(bad.contains("data[0]: unknown structure"), "{bad}");
    let bad = TrainConfig::from_toml("variant = \"gpt\"").unwrap_err().to_string();
    assert!(bad.contains("unknown model variant"), "{bad}");
    assert!(
        TrainConfig::from_toml("").unwrap()
            == TrainConfig::from_toml(&TrainConfig::from_toml("").unwrap().to_toml()).unwrap()
    );
}

#[test]
fn the_paired_t_test_is_one_sided() {
    let base = [0.5, 0.6, 0.55, 0.52, 0.58, 0.61];
    let better: Vec<f64> = base.iter().enumerate().map(|(i, x)| x + 0.02 + 0.001 * i as f64).collect();
    assert!(paired_t_test_greater(&better, &base) < 0.01);
    assert!(paired_t_test_greater(&base, &better) > 0.99);
    assert_eq!(paired_t_test_greater(&base, &base), 1.0);
}

/// A run can start from a trained model: its first baseline is that model, so the first
/// epoch's baseline validation is the model's own, as the model's metadata says; a model of
/// another network is refused.
#[test]
fn a_run_starts_from_a_trained_model_and_refuses_another_network() {
    let dir = scratch("init");
    let config = dir.join("config.toml");
    // No policy is ever accepted (p < 0), so the model stays the initial network while the
    // epoch's policy differs from it: the case where the model's metadata could go wrong.
    let never_accepted = CONFIG
        .replace("epochs = 4", "epochs = 1")
        .replace("imitation_epochs = 1", "imitation_epochs = 0")
        .replace("seed = 3", "seed = 3\nbaseline_p_value = 0.0");
    std::fs::write(&config, never_accepted).unwrap();
    let first = dir.join("first");
    assert!(train(&first, &config, false).wait().unwrap().success());
    // A run of `config` from the model `init`, into `out`: whether it succeeded.
    let start = |out: &Path, config: &Path, init: &Path| {
        Command::new(env!("CARGO_BIN_EXE_c2t"))
            .args(["train", "--out", out.to_str().unwrap(), "--config", config.to_str().unwrap()])
            .args(["--init", init.to_str().unwrap()])
            .stderr(std::process::Stdio::null())
            .status()
            .unwrap()
            .success()
    };
    // `config` with `line` added to its `[model]` table, written as `name`.
    let with_model_line = |config: &Path, line: &str, name: &str| {
        let path = dir.join(name);
        let text = std::fs::read_to_string(config).unwrap().replace("[model]", &format!("[model]\n{line}"));
        std::fs::write(&path, text).unwrap();
        path
    };
    let second = dir.join("second");
    assert!(start(&second, &config, &first.join("model.c2t")));
    let line = |dir: &Path| -> serde_json::Value {
        serde_json::from_str(std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap().lines().next().unwrap())
            .unwrap()
    };
    let (a, b) = (line(&first), line(&second));
    let trained =
        if a["baseline_updated"].as_bool().unwrap() { &a["validation_atcr"] } else { &a["baseline_validation_atcr"] };
    assert_eq!(&b["baseline_validation_atcr"], trained, "the second run's first baseline is the first run's model");
    // The model file's metadata describes the model (the baseline), not the last epoch's
    // policy: the epoch of the last acceptance (none) and the baseline's validation ATCR.
    let (header, _) = from_bytes(&std::fs::read(first.join("model.c2t")).unwrap(), &Device::flex()).unwrap();
    assert!(!a["baseline_updated"].as_bool().unwrap());
    assert_eq!(header.metadata["epochs"], "0");
    assert_eq!(header.metadata["validation_atcr"], format!("{:.3}", a["baseline_validation_atcr"].as_f64().unwrap()));

    // The same network with its mixing logits stored at another scale: the starting
    // network computes what the model computes (the same first baseline), and its epoch of
    // several batches trains (the rescaled logits are parameters of their own).
    let scaled = with_model_line(&config, "logit_scale = 100.0", "scaled.toml");
    let fourth = dir.join("fourth");
    assert!(start(&fourth, &scaled, &first.join("model.c2t")));
    assert_eq!(&line(&fourth)["baseline_validation_atcr"], trained, "rescaled logits compute the same network");

    // A run with the distance prior may start from a model without it: the prior starts
    // at its initial weights on top of the model. The model it writes (never accepted, so
    // the starting network) has the prior, and such a model cannot start a run without it.
    let with_prior = with_model_line(&config, "distance_prior = true", "prior.toml");
    let fifth = dir.join("fifth");
    assert!(start(&fifth, &with_prior, &first.join("model.c2t")));
    // The model file a run wrote.
    let model_of = |out: &Path| from_bytes(&std::fs::read(out.join("model.c2t")).unwrap(), &Device::flex()).unwrap();
    let (header, network) = model_of(&fifth);
    assert_eq!(header.config.distance_prior, Some(true));
    let weights = network.decoder.distance_prior().expect("the model has the prior").weights();
    let weights = weights.into_data().try_to_vec::<f32>().unwrap();
    for (got, initial) in weights.iter().zip(c2t::model::decoder::DISTANCE_PRIOR_INITIAL) {
        assert!((got - initial).abs() < 1e-4, "{weights:?}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_c2t"))
        .args(["train", "--out", dir.join("sixth").to_str().unwrap(), "--config", config.to_str().unwrap()])
        .args(["--init", fifth.join("model.c2t").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success(), "a model with the prior started a run without it");
    assert!(String::from_utf8_lossy(&out.stderr).contains("different network"));

    // So may a run with the density prior start from a model with the distance prior
    // alone: the density prior starts at its initial weight, the distance prior keeps its.
    let with_density = with_model_line(&with_prior, "density_prior = true", "density.toml");
    let seventh = dir.join("seventh");
    assert!(start(&seventh, &with_density, &fifth.join("model.c2t")));
    let (header, network) = model_of(&seventh);
    assert_eq!(header.config.density_prior, Some(true));
    let weight = network.decoder.density_prior().expect("the model has the density prior").weight();
    let weight = weight.into_data().try_to_vec::<f32>().unwrap();
    assert!((weight[0] - c2t::model::decoder::DENSITY_PRIOR_INITIAL).abs() < 1e-4, "{weight:?}");
    let kept = network.decoder.distance_prior().unwrap().weights().into_data().try_to_vec::<f32>().unwrap();
    assert_eq!(kept, weights, "the distance prior's weights are the model's");

    let other = dir.join("other.toml");
    std::fs::write(&other, CONFIG.replace("variant = \"c2t-ja\"", "variant = \"am-joint\"")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_c2t"))
        .args([
            "train",
            "--out",
            dir.join("third").to_str().unwrap(),
            "--config",
            other.to_str().unwrap(),
            "--init",
            first.join("model.c2t").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("different network"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A finished run can be extended with more epochs (and more imitation epochs still ahead
/// of it), and the extended run is the run that was configured that long from the start;
/// a config that would change anything else, or the phase of a completed epoch, is refused.
#[test]
fn an_extended_run_matches_one_configured_longer_from_the_start() {
    let dir = scratch("extend");
    let short = dir.join("short.toml");
    std::fs::write(&short, CONFIG.replace("epochs = 4", "epochs = 1")).unwrap();
    let long = dir.join("long.toml");
    std::fs::write(
        &long,
        CONFIG.replace("epochs = 4", "epochs = 3").replace("imitation_epochs = 1", "imitation_epochs = 2"),
    )
    .unwrap();

    let whole = dir.join("whole");
    assert!(train(&whole, &long, false).wait().unwrap().success());
    let extended = dir.join("extended");
    assert!(train(&extended, &short, false).wait().unwrap().success());
    assert!(train(&extended, &long, true).wait().unwrap().success());
    assert_eq!(outcome(&whole), outcome(&extended));
    let saved = TrainConfig::from_toml(&std::fs::read_to_string(extended.join("config.toml")).unwrap()).unwrap();
    assert_eq!(saved, TrainConfig::from_toml(&std::fs::read_to_string(&long).unwrap()).unwrap());

    let refused = |text: String| {
        let path = dir.join("refused.toml");
        std::fs::write(&path, text).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_c2t"))
            .args(["train", "--out", extended.to_str().unwrap(), "--config", path.to_str().unwrap(), "--resume"])
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let phase =
        refused(CONFIG.replace("epochs = 4", "epochs = 5").replace("imitation_epochs = 1", "imitation_epochs = 4"));
    assert!(phase.contains("would change the phase of epochs the run has completed"), "{phase}");
    let other = refused(CONFIG.replace("epochs = 4", "epochs = 5").replace("seed = 3", "seed = 4"));
    assert!(other.contains("in more than epochs and imitation_epochs"), "{other}");
    let shorter =
        refused(CONFIG.replace("epochs = 4", "epochs = 2").replace("imitation_epochs = 1", "imitation_epochs = 2"));
    assert!(shorter.contains("below the 3 epochs the run has completed"), "{shorter}");
}

/// `calibration_batches` recomputes each epoch's BatchNorm statistics before validation,
/// and `c2t calibrate` does the same to a saved model: the result loads, its header says
/// how it was calibrated, and it plans validly. Bad requests are clear errors.
#[test]
fn models_are_calibrated_in_training_and_afterwards() {
    let dir = scratch("calibrate");
    let config = dir.join("config.toml");
    std::fs::write(
        &config,
        CONFIG.replace("epochs = 4", "epochs = 2").replace("seed = 3", "seed = 3\ncalibration_batches = 2"),
    )
    .unwrap();
    let run = dir.join("run");
    assert!(train(&run, &config, false).wait().unwrap().success());
    let trained = std::fs::read(run.join("model.c2t")).unwrap();
    let (header, _) = from_bytes(&trained, &Device::flex()).unwrap();
    assert!(header.metadata["batch_norm"].contains("calibrated on 2 batches of 8 instances"), "{:?}", header.metadata);

    let calibrate =
        |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_c2t")).arg("calibrate").args(args).output().unwrap();
    let model = run.join("model.c2t");
    let out_path = dir.join("calibrated.c2t");
    let (model, out_path, config) = (model.to_str().unwrap(), out_path.to_str().unwrap(), config.to_str().unwrap());
    let out = calibrate(&["--model", model, "--config", config, "--batches", "3", "--out", out_path]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (header, network) = from_bytes(&std::fs::read(out_path).unwrap(), &Device::flex()).unwrap();
    assert!(header.metadata["batch_norm"].contains("calibrated on 3 batches"), "{:?}", header.metadata);
    let instance = generate(&GeneratorConfig::new(Structure::Mixed, 12, 2, 1.8), 5, 0).unwrap();
    let decoded = Decoding::new(&network, &header.config, &Device::flex()).run(&[&instance]).unwrap();
    assert!(c2t::validate(&instance, &decoded.rollouts[0].plan).is_valid());
    assert_eq!(header.config.round_statistics, None);

    // By round: the header says how many rounds the decoder keeps statistics for, and a
    // run started from such a model trains without them.
    let by_round_path = dir.join("by-round.c2t");
    let by_round_path = by_round_path.to_str().unwrap();
    let out =
        calibrate(&["--model", model, "--config", config, "--batches", "2", "--by-round", "--out", by_round_path]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (header, network) = from_bytes(&std::fs::read(by_round_path).unwrap(), &Device::flex()).unwrap();
    let rounds = header.config.round_statistics.expect("calibrated by round");
    assert!(
        rounds > 1 && network.decoder.round_norm().is_some_and(|norm| norm.rounds() == rounds),
        "{:?}",
        header.config
    );
    assert!(
        header.metadata["batch_norm"].contains(&format!("the decoder by round ({rounds} rounds)")),
        "{:?}",
        header.metadata
    );
    let decoded = Decoding::new(&network, &header.config, &Device::flex()).run(&[&instance]).unwrap();
    assert!(c2t::validate(&instance, &decoded.rollouts[0].plan).is_valid());
    let continued = dir.join("continued");
    let status = Command::new(env!("CARGO_BIN_EXE_c2t"))
        .args(["train", "--config", config, "--out", continued.to_str().unwrap(), "--init", by_round_path])
        .stderr(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let (header, network) = from_bytes(&std::fs::read(continued.join("model.c2t")).unwrap(), &Device::flex()).unwrap();
    assert!(header.config.round_statistics.is_none() && network.decoder.round_norm().is_none(), "{:?}", header.config);
    assert!(!network.decoder.frozen_statistics());

    // With frozen decoder statistics (beyond the paper), a run starts from a model trained
    // without them, and its model keeps them frozen.
    let frozen_config = dir.join("frozen.toml");
    std::fs::write(
        &frozen_config,
        std::fs::read_to_string(config).unwrap().replace("[model]", "[model]\nfrozen_decoder_statistics = true"),
    )
    .unwrap();
    let frozen = dir.join("frozen");
    let status = Command::new(env!("CARGO_BIN_EXE_c2t"))
        .args([
            "train",
            "--config",
            frozen_config.to_str().unwrap(),
            "--out",
            frozen.to_str().unwrap(),
            "--init",
            model,
        ])
        .stderr(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let (header, network) = from_bytes(&std::fs::read(frozen.join("model.c2t")).unwrap(), &Device::flex()).unwrap();
    assert_eq!(header.config.frozen_decoder_statistics, Some(true));
    assert!(network.decoder.frozen_statistics());
    let decoded = Decoding::new(&network, &header.config, &Device::flex()).run(&[&instance]).unwrap();
    assert!(c2t::validate(&instance, &decoded.rollouts[0].plan).is_valid());

    let error = |out: std::process::Output| {
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let message = error(calibrate(&["--model", model, "--config", config, "--batches", "0", "--out", out_path]));
    assert!(message.contains("at least one batch"), "{message}");
    let message = error(calibrate(&["--model", config, "--config", config, "--out", out_path]));
    assert!(message.contains("not a c2t model file"), "{message}");
}

/// Training with the environment on the device (`environment = "device"`) runs REINFORCE
/// with both baselines to the end and gives a model that plans validly; a config naming
/// another environment is a clear error.
#[test]
fn training_decodes_on_the_device_when_asked() {
    let dir = scratch("device-env");
    for (name, baseline) in [("rollout", "greedy-rollout"), ("shared", "shared")] {
        let config = dir.join(format!("{name}.toml"));
        let text = CONFIG
            .replace("epochs = 4", "epochs = 2")
            .replace("imitation_epochs = 1", "imitation_epochs = 0")
            .replace("seed = 3", &format!("seed = 3\nenvironment = \"device\"\nbaseline = \"{baseline}\""));
        std::fs::write(&config, text).unwrap();
        let run = dir.join(name);
        assert!(train(&run, &config, false).wait().unwrap().success(), "{baseline}");
        let (header, network) = from_bytes(&std::fs::read(run.join("model.c2t")).unwrap(), &Device::flex()).unwrap();
        let instance = generate(&GeneratorConfig::new(Structure::Mixed, 12, 2, 1.8), 5, 0).unwrap();
        let decoded = Decoding::new(&network, &header.config, &Device::flex()).run(&[&instance]).unwrap();
        assert!(c2t::validate(&instance, &decoded.rollouts[0].plan).is_valid());
    }
    let bad =
        TrainConfig::from_toml(&CONFIG.replace("seed = 3", "seed = 3\nenvironment = \"gpu\"")).unwrap_err().to_string();
    assert!(bad.contains("environment") || bad.contains("unknown variant"), "{bad}");
}

/// `c2t train --export` writes each network of a run's checkpoint as a model file: the
/// baseline plans as the run's `model.c2t` does, the policy and the weight average give
/// valid plans, and a run that keeps no average says so.
#[test]
fn a_checkpoints_networks_export_as_model_files() {
    let dir = scratch("export");
    let config = dir.join("config.toml");
    let one_epoch = CONFIG.replace("epochs = 4", "epochs = 1");
    std::fs::write(
        &config,
        one_epoch.replace("teacher_iterations = 20", "teacher_iterations = 20\naverage_decay = 0.9"),
    )
    .unwrap();
    let out = dir.join("run");
    assert!(train(&out, &config, false).wait().unwrap().success());
    let export = |run: &Path, network: &str| {
        let to = dir.join(format!("{}-{network}.c2t", run.file_name().unwrap().to_string_lossy()));
        let output = c2t(&["train", "--out", run.to_str().unwrap(), "--export", network, "--to", to.to_str().unwrap()]);
        (output, to)
    };
    let device = Device::flex();
    let instances: Vec<Instance> =
        (0..4).map(|i| generate(&GeneratorConfig::new(Structure::Mixed, 12, 2, 1.8), 99, i).unwrap()).collect();
    let refs: Vec<&Instance> = instances.iter().collect();
    let plans = |model: &Path| {
        let (header, network) = from_bytes(&std::fs::read(model).unwrap(), &device).unwrap();
        let decoded = Decoding::new(&network, &header.config, &device).run(&refs).unwrap();
        decoded.rollouts.into_iter().map(|r| r.plan).collect::<Vec<_>>()
    };
    let shipped = plans(&out.join("model.c2t"));
    for network in ["baseline", "policy", "average"] {
        let (output, model) = export(&out, network);
        assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
        assert!(String::from_utf8_lossy(&output.stderr).contains(&format!("wrote the {network} after epoch 1")));
        let exported = plans(&model);
        for (instance, plan) in instances.iter().zip(&exported) {
            assert!(c2t::validate(instance, plan).is_valid(), "{network}");
        }
        if network == "baseline" {
            assert_eq!(exported, shipped);
        }
    }

    std::fs::write(&config, &one_epoch).unwrap();
    let plain = dir.join("plain");
    assert!(train(&plain, &config, false).wait().unwrap().success());
    let (output, model) = export(&plain, "average");
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("keeps no weight average"));
    assert!(!model.exists());
}

fn c2t(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_c2t")).args(args).output().unwrap()
}

/// `c2t label` cut short (in the middle of a line) and run again writes the same set as a
/// run that was never interrupted; a set another process holds the lock of, or made with
/// other settings, is refused, not touched; and `c2t train` finds a config's set relative to the config file, saves
/// its full path, and imitates it.
#[test]
fn a_labelled_set_resumes_after_an_interruption_and_teaches_a_run() {
    let dir = scratch("labels");
    let config = dir.join("config.toml");
    std::fs::write(&config, CONFIG).unwrap();
    let label = |out: &Path, iterations: &str| {
        c2t(&[
            "label",
            "--config",
            config.to_str().unwrap(),
            "--instances",
            "20",
            "--iterations",
            iterations,
            "--threads",
            "2",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let whole = dir.join("whole.jsonl");
    let output = label(&whole, "20");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert!(String::from_utf8_lossy(&output.stderr).contains("24 instances in 3 batches"));
    let text = std::fs::read_to_string(&whole).unwrap();
    // While another process holds the set's lock, labelling it is refused and leaves it as it was.
    let held = std::fs::File::open(&whole).unwrap();
    held.lock().unwrap();
    let output = label(&whole, "20");
    assert!(!output.status.success());
    let says = String::from_utf8_lossy(&output.stderr);
    assert!(says.contains("is being labelled by another process"), "{says}");
    assert_eq!(std::fs::read_to_string(&whole).unwrap(), text);
    drop(held);
    let broken = dir.join("broken.jsonl");
    std::fs::write(&broken, &text[..text.len() * 3 / 5]).unwrap();
    assert!(label(&broken, "20").status.success());
    assert_eq!(std::fs::read_to_string(&broken).unwrap(), text);

    let output = label(&broken, "30");
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("was labelled with another data mix"));
    assert_eq!(std::fs::read_to_string(&broken).unwrap(), text);

    let taught =
        CONFIG.replace("teacher_iterations = 20", "labels = \"whole.jsonl\"").replace("epochs = 4", "epochs = 2");
    let taught_config = dir.join("taught.toml");
    std::fs::write(&taught_config, taught).unwrap();
    let out = dir.join("run");
    assert!(train(&out, &taught_config, false).wait().unwrap().success());
    let saved = TrainConfig::from_toml(&std::fs::read_to_string(out.join("config.toml")).unwrap()).unwrap();
    assert_eq!(saved.labels, Some(whole.canonicalize().unwrap().to_string_lossy().into_owned()));
    assert_eq!(saved.label_instances, Some(24), "the run records the set it walks");
    let metrics = std::fs::read_to_string(out.join("metrics.jsonl")).unwrap();
    assert!(metrics.lines().next().unwrap().contains("\"phase\":\"imitation\""), "{metrics}");
    // Asked for more than the set holds, a run says so.
    let more = std::fs::read_to_string(&taught_config)
        .unwrap()
        .replace("labels = \"whole.jsonl\"", "labels = \"whole.jsonl\"\nlabel_instances = 32");
    std::fs::write(&taught_config, more).unwrap();
    let output =
        c2t(&["train", "--config", taught_config.to_str().unwrap(), "--out", dir.join("more").to_str().unwrap()]);
    assert!(!output.status.success());
    let says = String::from_utf8_lossy(&output.stderr);
    assert!(says.contains("32 instances are not whole batches of 8 that the set holds (it holds 3"), "{says}");
}
