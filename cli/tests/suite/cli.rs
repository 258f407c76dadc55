//! The `c2t` binary as scripts use it: commands, flags, outputs and exit statuses.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn c2t(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_c2t")).args(args).output().expect("the c2t binary runs")
}

fn stdout(output: &Output) -> String {
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("c2t-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `generate --family` names a family as `bench --family` does, its structure's default
/// range included, so that scripts can draw any bench family's instances.
#[test]
fn generate_takes_a_family_as_bench_names_it() {
    let dir = scratch("family");
    let family = |args: &[&str], out: &Path| {
        let mut all = vec!["generate", "--seed", "3", "--count", "2", "--out", path(out)];
        all.extend_from_slice(args);
        let output = c2t(&all);
        assert!(output.status.success(), "{}", stderr(&output));
        ["0", "1"].map(|i| std::fs::read_to_string(out.join(format!("T15U2-divergent-3-{i}.json"))).unwrap())
    };
    let named = family(&["--family", "T15U2-divergent"], &dir.join("named"));
    let flags =
        family(&["--structure", "divergent", "--tasks", "15", "--uavs", "2", "--range", "2.0"], &dir.join("flags"));
    assert_eq!(named, flags);
    let other_range = family(&["--family", "T15U2-divergent@1.5"], &dir.join("range"));
    assert_ne!(named, other_range);
}

#[test]
fn generate_solve_validate_round_trip() {
    let dir = scratch("round-trip");
    let instances = dir.join("instances");
    let out = c2t(&["generate", "--preset", "T50U3", "--seed", "9", "--count", "3", "--out", path(&instances)]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("generated 3 T50U3 mixed instance(s)"), "{}", stderr(&out));
    let instance = instances.join("T50U3-mixed-9-1.json");
    assert!(instance.is_file());
    for solver in ["greedy", "random"] {
        let plan = dir.join(format!("{solver}.json"));
        let out = c2t(&["solve", path(&instance), "--solver", solver, "--out", path(&plan)]);
        assert!(out.status.success(), "{}", stderr(&out));
        let out = c2t(&["validate", path(&instance), path(&plan)]);
        assert!(out.status.success(), "{}", stderr(&out));
        assert_eq!(stdout(&out).lines().last(), Some("valid"), "{}", stdout(&out));
    }
    // A trace validates too, and carries the plan.
    let trace = dir.join("trace.json");
    let out = c2t(&["solve", path(&instance), "--trace", "--perception-radius", "0.3", "--out", path(&trace)]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(std::fs::read_to_string(&trace).unwrap().contains("\"format\": \"c2t-trace/1\""));
    assert!(c2t(&["validate", path(&instance), path(&trace)]).status.success());
    // Eval over the folder reports a mean with its interval.
    let out = c2t(&["eval", path(&instances), "--solver", "greedy"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stdout(&out).contains("greedy on 3 instances"), "{}", stdout(&out));
    let out = c2t(&["eval", path(&instances), "--json"]);
    let summary: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(summary["instances"], 3);
    assert!(summary["atcr"]["mean"].as_f64().unwrap() > 0.0);
    // Two jobs give the plans of one: the same ATCR, the reseeded random policy included.
    for solver in ["model", "random"] {
        let atcr = |jobs: &str| {
            let out = c2t(&["eval", path(&instances), "--solver", solver, "--jobs", jobs, "--json"]);
            assert!(out.status.success(), "{}", stderr(&out));
            serde_json::from_str::<serde_json::Value>(&stdout(&out)).unwrap()["atcr"].clone()
        };
        assert_eq!(atcr("2"), atcr("1"), "{solver}");
    }
}

/// `--then-search` improves the model's plan by the search from it, never below the
/// model's own plan, and is refused without a model or with a time that is not positive;
/// `--temperature` is refused without `--samples` or when it is not positive.
#[test]
fn the_search_after_the_model_keeps_or_improves_its_plan() {
    let dir = scratch("then-search");
    let instances = dir.join("instances");
    let out = c2t(&["generate", "--preset", "T50U3", "--seed", "4", "--count", "3", "--out", path(&instances)]);
    assert!(out.status.success(), "{}", stderr(&out));
    let atcr = |extra: &[&str]| {
        let out = c2t(&[&["eval", path(&instances), "--solver", "model", "--json"][..], extra].concat());
        assert!(out.status.success(), "{}", stderr(&out));
        let json: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
        json["atcr"]["mean"].as_f64().unwrap()
    };
    let (model, searched) = (atcr(&[]), atcr(&["--then-search", "0.2"]));
    assert!(searched >= model, "{searched} below the model's {model}");
    let instance = instances.join("T50U3-mixed-4-0.json");
    let out = c2t(&["solve", path(&instance), "--solver", "model", "--then-search", "0.1"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("model then the search 0.1 s: ATCR"), "{}", stderr(&out));
    for (args, says) in [
        (&["--solver", "greedy", "--then-search", "1"][..], "--then-search goes with --solver model"),
        (&["--solver", "model", "--then-search", "0"][..], "--then-search must be a positive number of seconds"),
        (
            &["--solver", "model", "--then-search", "1", "--perception-radius", "0.3"][..],
            "leave out --perception-radius",
        ),
        (&["--solver", "model", "--temperature", "0.5"][..], "--temperature is that of the samples"),
        (
            &["--solver", "model", "--samples", "4", "--temperature", "0"][..],
            "temperature \"0\": write a positive number",
        ),
    ] {
        let out = c2t(&[&["solve", path(&instance)][..], args].concat());
        assert!(!out.status.success());
        assert!(stderr(&out).contains(says), "{}", stderr(&out));
    }
}

#[test]
fn solve_writes_to_standard_output_by_default() {
    let dir = scratch("stdout");
    let instance = dir.join("i.json");
    let out = c2t(&["generate", "--structure", "divergent", "--tasks", "12", "--uavs", "2", "--range", "2.5"]);
    assert!(out.status.success(), "{}", stderr(&out));
    std::fs::write(&instance, &out.stdout).unwrap();
    let out = c2t(&["solve", path(&instance)]);
    assert!(out.status.success(), "{}", stderr(&out));
    let plan = c2t::Plan::from_json(&stdout(&out)).unwrap();
    assert_eq!(plan.routes.len(), 2);
    assert_eq!(plan.instance, "T12U2-divergent-0-0");
}

#[test]
fn errors_go_to_stderr_with_a_failing_status() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures");
    let bad = fixtures.join("instances/invalid/cycle.json");
    let out = c2t(&["solve", path(&bad)]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("cycle.json: dependencies: cycle task 1 -> task 2 -> task 3 -> task 1"),
        "{}",
        stderr(&out)
    );
    assert!(stdout(&out).is_empty());

    let instance = fixtures.join("instances/valid/format-example.json");
    let plan = fixtures.join("plans/precedence.json");
    let out = c2t(&["validate", path(&instance), path(&plan)]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("violation: task 5 (round 1) needs task 1 first"), "{}", stderr(&out));

    let out = c2t(&["solve", path(&instance), "--solver", "oracle"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("unknown solver \"oracle\""), "{}", stderr(&out));

    let out = c2t(&["solve", path(&instance), "--solver", "model", "--device", "tpu"]);
    assert!(!out.status.success());
    // clap names the flag and the value; the library says what is wrong with it.
    assert!(
        stderr(&out).contains("'--device <DEVICE>': unknown device \"tpu\": expected one of cpu, gpu"),
        "{}",
        stderr(&out)
    );
    if !cfg!(feature = "wgpu") {
        let out = c2t(&["solve", path(&instance), "--solver", "model", "--device", "gpu"]);
        assert!(!out.status.success());
        assert!(stderr(&out).contains("--device gpu: this c2t was built without a GPU backend"), "{}", stderr(&out));
    }

    let out = c2t(&["solve", path(&instance), "--perception-radius", "-1"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("perception radius -1 must be finite and positive"), "{}", stderr(&out));

    let out = c2t(&["generate", "--preset", "T999U1"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("unknown preset \"T999U1\""), "{}", stderr(&out));

    let out = c2t(&["generate", "--tasks", "5"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("without --preset or --family, give --uavs"), "{}", stderr(&out));

    let out = c2t(&["generate", "--family", "T20U2-sideways"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("sideways"), "{}", stderr(&out));

    let out = c2t(&["generate", "--preset", "T20U2", "--count", "2"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("more than one instance needs --out DIR"));

    let out = c2t(&["solve", "/nonexistent/instance.json"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("/nonexistent/instance.json"), "{}", stderr(&out));

    let empty = scratch("empty");
    let out = c2t(&["eval", path(&empty)]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("no *.json instance files"), "{}", stderr(&out));
}

#[test]
fn presets_are_listed() {
    let out = c2t(&["presets"]);
    assert!(out.status.success());
    for name in ["T80U4", "T200U6", "T120U4-long-chain", "T120U4-convergent"] {
        assert!(stdout(&out).contains(name), "{name}");
    }
}

#[test]
fn bench_prints_the_papers_table_layout() {
    let out = c2t(&[
        "bench",
        "--family",
        "T20U2",
        "--family",
        "T15U2-divergent",
        "--solver",
        "greedy",
        "--solver",
        "rnd=random",
        "--count",
        "5",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let table = stdout(&out);
    assert!(table.starts_with("| Instance | Method | ATCR (%) | Time (s) | Gap (%) |"), "{table}");
    assert!(
        table.contains("| T20U2 | greedy |") && table.contains("|  | rnd |") && table.contains("| T15U2-divergent |"),
        "{table}"
    );
    let out = c2t(&["bench", "--family", "T20U2", "--solver", "greedy", "--count", "3", "--json"]);
    let json: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(json["rows"][0]["gap"], 0.0);
    let out = c2t(&["bench", "--family", "T20", "--solver", "greedy"]);
    assert!(stderr(&out).contains("family \"T20\""), "{}", stderr(&out));
    let out = c2t(&["bench", "--family", "T20U2", "--solver", "greedy,samples=3"]);
    assert!(stderr(&out).contains("samples, temperature, beam and symmetries go with model:FILE"), "{}", stderr(&out));
}

/// The model the binary carries (models/shipped.rs) is the one models/index.json names as
/// the index's C2T-JA, which the page and `c2t bench --suite` load.
#[test]
fn the_shipped_model_is_the_index_c2t_ja() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("models/index.json")).unwrap()).unwrap();
    let entry = index["models"].as_array().unwrap().iter().find(|m| m["id"] == "c2t-ja").expect("an entry c2t-ja");
    assert_eq!(entry["file"], shipped_model!());
    assert!(root.join(shipped_model!()).is_file());
}

/// `--solver model` without `--model` plans with the shipped C2T-JA built into the binary:
/// from any working directory, the plan of the shipped file.
#[test]
fn the_default_model_is_the_shipped_one_from_anywhere() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures");
    let instance = fixtures.join("instances/valid/format-example.json");
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(shipped_model!());
    let elsewhere = scratch("default-model");
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_c2t")).args(args).current_dir(&elsewhere).output().unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
        stdout(&out)
    };
    let by_default = run(&["solve", path(&instance), "--solver", "model"]);
    assert_eq!(by_default, run(&["solve", path(&instance), "--solver", "model", "--model", path(&shipped)]));
    assert!(by_default.contains("c2t-plan/1"), "{by_default}");
}

/// `--paired-against` compares each method with the named one instance by instance: in
/// JSON, the mean difference is the difference of the two rows' means and the counts add up
/// to the instances; in Markdown, a second table; given twice, both comparisons; a label no
/// method has is refused before anything runs, with the labels there are.
#[test]
fn bench_compares_methods_instance_by_instance() {
    let args = ["bench", "--family", "T20U2", "--solver", "greedy", "--solver", "rnd=random", "--count", "6"];
    let out = c2t(&[&args[..], &["--paired-against", "greedy", "--json"]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    let paired = json["paired"].as_array().unwrap();
    assert_eq!(paired.len(), 1);
    let row = &paired[0];
    assert_eq!((row["method"].as_str(), row["against"].as_str()), (Some("rnd"), Some("greedy")));
    let mean = |i: usize| json["rows"][i]["atcr"]["mean"].as_f64().unwrap();
    assert!((row["difference"]["mean"].as_f64().unwrap() - (mean(1) - mean(0))).abs() < 1e-9, "{json}");
    let counts: u64 = ["ahead", "level", "behind"].iter().map(|k| row[k].as_u64().unwrap()).sum();
    assert_eq!(counts, 6);
    let out = c2t(&[&args[..], &["--paired-against", "greedy"]].concat());
    let table = stdout(&out);
    assert!(table.contains("| Instance | Method | Against | ATCR difference (points) |"), "{table}");
    assert!(table.contains("| T20U2 | rnd | greedy | "), "{table}");
    // Given twice, each method against each label, the first label's rows first.
    let out = c2t(&[&args[..], &["--paired-against", "greedy", "--paired-against", "rnd", "--json"]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    let pairs: Vec<(&str, &str)> = json["paired"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["method"].as_str().unwrap(), r["against"].as_str().unwrap()))
        .collect();
    assert_eq!(pairs, [("rnd", "greedy"), ("greedy", "rnd")]);
    let out = c2t(&[&args[..], &["--paired-against", "greedy", "--paired-against", "search"]].concat());
    assert!(!out.status.success(), "a second unknown label is refused too");
    let out = c2t(&[&args[..], &["--paired-against", "search"]].concat());
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("no method is labelled \"search\" (the methods are: greedy, rnd)"),
        "{}",
        stderr(&out)
    );
}

/// `--jobs` solves several instances at a time and gives the plans of one job: every
/// method's ATCR the same, instance by instance (a sampling model and the reseeded random
/// policy included); a job count of 0 is refused.
#[test]
fn bench_jobs_give_the_plans_of_one_job() {
    let args = [
        "bench",
        "--family",
        "T20U2",
        "--family",
        "T12U3-long-chain",
        "--solver",
        "greedy",
        "--solver",
        "rnd=random",
        "--solver",
        concat!("sampled=model:", shipped_model!(), ",samples=2"),
        "--count",
        "7",
        "--paired-against",
        "greedy",
        "--json",
    ];
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let run = |jobs: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_c2t"))
            .current_dir(root)
            .args([&args[..], &["--jobs", jobs]].concat())
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
        let json: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
        let rows = json["rows"].as_array().unwrap().iter().map(|r| (r["method"].clone(), r["atcr"].clone())).collect();
        (rows, json["paired"].clone())
    };
    let one: (Vec<(serde_json::Value, serde_json::Value)>, serde_json::Value) = run("1");
    assert_eq!(one.0.len(), 6);
    assert_eq!(run("3"), one);
    let out = c2t(&["bench", "--family", "T20U2", "--solver", "greedy", "--jobs", "0"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("--jobs"), "{}", stderr(&out));
}

/// The paper's three experiments stay runnable: each suite at a tiny count, on a small
/// family in place of its own, with every method it names.
#[test]
fn every_suite_runs_at_a_tiny_count() {
    for (suite, methods) in [("scale", 7), ("structures", 10), ("observability", 5), ("robustness", 7)] {
        let out =
            c2t(&["bench", "--suite", suite, "--family", "T10U2", "--count", "1", "--time-limit", "0.05", "--json"]);
        assert!(out.status.success(), "{suite}: {}", stderr(&out));
        let json: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
        assert_eq!(json["suite"], suite);
        assert!(json["machine"]["cpu"].is_string());
        let rows = json["rows"].as_array().unwrap();
        assert_eq!(rows.len(), methods, "{suite}: {rows:?}");
        // The shipped models are in the index; only the ablations may be missing. Every
        // method that ran solved the one instance with an ATCR that is a percentage, and
        // at least one of them completed tasks.
        let mut best: f64 = 0.0;
        for row in rows {
            let method = row["method"].as_str().unwrap();
            match row.get("failed") {
                Some(reason) => assert!(
                    method.starts_with("w/o") && reason.as_str().unwrap().contains("model index"),
                    "{suite}: {row}"
                ),
                None => {
                    let atcr = row["atcr"]["mean"].as_f64().unwrap();
                    assert!((0.0..=100.0).contains(&atcr) && row["atcr"]["n"] == 1, "{suite}: {row}");
                    best = best.max(atcr);
                }
            }
        }
        assert!(best > 0.0, "{suite}: no method completed a task: {rows:?}");
    }
    let out = c2t(&["bench", "--suite", "tables"]);
    assert!(stderr(&out).contains("unknown suite \"tables\""), "{}", stderr(&out));
    let out = c2t(&["bench", "--family", "T10U2", "--solver", "model:nope.c2t,then-search=0"]);
    assert!(!out.status.success());
}

/// The search warm-started from a model's plan, for a time of its own or within a budget
/// for both, never completes fewer tasks than the model's plan alone: its best starts as
/// that plan. The two ways of giving it time do not go together.
#[test]
fn a_models_plan_warm_starts_the_search() {
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../", shipped_model!());
    let methods =
        [format!("model:{model}"), format!("model:{model},then-search=0.02"), format!("model:{model},budget=0.05")];
    let mut args = vec!["bench", "--family", "T30U2@1.2", "--count", "4", "--json"];
    for method in &methods {
        args.extend(["--solver", method]);
    }
    let out = c2t(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    let atcr: Vec<f64> = json["rows"].as_array().unwrap().iter().map(|r| r["atcr"]["mean"].as_f64().unwrap()).collect();
    assert_eq!(atcr.len(), 3);
    assert!(atcr[1] >= atcr[0] && atcr[2] >= atcr[0], "{atcr:?}");
    let both = format!("model:{model},budget=0.05,then-search=0.02");
    let out = c2t(&["bench", "--family", "T10U2", "--solver", &both]);
    assert!(stderr(&out).contains("unknown option \"then-search=0.02\""), "{}", stderr(&out));
}

#[test]
fn search_improves_on_greedy_within_its_limits_and_takes_a_warm_start() {
    let dir = scratch("search");
    let instance = dir.join("i.json");
    let out = c2t(&["generate", "--preset", "T50U3", "--seed", "4"]);
    std::fs::write(&instance, &out.stdout).unwrap();
    let greedy = dir.join("greedy.json");
    assert!(c2t(&["solve", path(&instance), "--out", path(&greedy)]).status.success());
    let searched = dir.join("search.json");
    let out = c2t(&[
        "solve",
        path(&instance),
        "--solver",
        "search",
        "--iterations",
        "300",
        "--warm-start",
        path(&greedy),
        "--out",
        path(&searched),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let reward = |plan: &Path| {
        let out = c2t(&["validate", path(&instance), path(plan), "--json"]);
        assert!(out.status.success());
        serde_json::from_str::<serde_json::Value>(&stdout(&out)).unwrap()["metrics"]["reward"].as_f64().unwrap()
    };
    // The greedy plan does 35 of the 50 tasks; 300 iterations find more (40).
    assert!(reward(&searched) > reward(&greedy), "the search found nothing better than greedy");
    let out =
        c2t(&["solve", path(&instance), "--solver", "search", "--time-limit", "0.2", "--iterations", "100000000"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"format": "c2t-plan/1", "routes": [[1, 1], [], []]}"#).unwrap();
    let out = c2t(&["solve", path(&instance), "--solver", "search", "--warm-start", path(&bad)]);
    assert!(stderr(&out).contains("--warm-start: the plan is not valid"), "{}", stderr(&out));
    let out = c2t(&["solve", path(&instance), "--solver", "search", "--perception-radius", "0.3"]);
    assert!(stderr(&out).contains("plan with full information"), "{}", stderr(&out));
    let out = c2t(&["solve", path(&instance), "--time-limit", "1"]);
    assert!(stderr(&out).contains("go with --solver search"), "{}", stderr(&out));
}

/// A time limit given alone is the search's stop: the default iteration limit, which a tiny
/// instance reaches in milliseconds, does not cut it short. Given both, the search stops at
/// the first limit it reaches.
#[test]
fn a_time_limit_alone_is_the_searchs_stop() {
    let dir = scratch("time-limit");
    let instance = dir.join("i.json");
    let out = c2t(&["generate", "--tasks", "6", "--uavs", "2", "--seed", "5"]);
    std::fs::write(&instance, &out.stdout).unwrap();
    let timed = |args: &[&str]| {
        let started = std::time::Instant::now();
        let out = c2t(args);
        assert!(out.status.success(), "{}", stderr(&out));
        started.elapsed().as_secs_f64()
    };
    let seconds = timed(&["solve", path(&instance), "--solver", "search", "--time-limit", "0.6"]);
    assert!(seconds >= 0.6, "the search stopped after {seconds} s of a 0.6 s limit");
    let seconds = timed(&["solve", path(&instance), "--solver", "search", "--time-limit", "60", "--iterations", "50"]);
    assert!(seconds < 30.0, "50 iterations should stop the search long before 60 s; it took {seconds} s");
    let out = c2t(&["solve", path(&instance), "--solver", "greedy", "--iterations", "50"]);
    assert!(stderr(&out).contains("--iterations goes with --solver search"), "{}", stderr(&out));
}

#[cfg(feature = "exact")]
#[test]
fn the_exact_solver_reports_optimality_on_a_small_instance() {
    let dir = scratch("exact");
    let instance = dir.join("i.json");
    let out = c2t(&["generate", "--tasks", "8", "--uavs", "2", "--range", "1.4", "--seed", "2"]);
    std::fs::write(&instance, &out.stdout).unwrap();
    let out = c2t(&["solve", path(&instance), "--solver", "exact", "--time-limit", "60"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("exact: status Optimal"), "{}", stderr(&out));
    assert!(stderr(&out).contains("gap 0.00%"), "{}", stderr(&out));
    let plan = c2t::Plan::from_json(&stdout(&out)).unwrap();
    let instance_value = c2t::Instance::from_json(&std::fs::read_to_string(&instance).unwrap()).unwrap();
    assert!(c2t::validate(&instance_value, &plan).is_valid());
}

#[test]
fn serve_answers_with_files_and_their_types_and_nothing_outside_the_root() {
    use std::io::{BufRead, BufReader, Read, Write};
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut child = Command::new(env!("CARGO_BIN_EXE_c2t"))
        .args(["serve", "--port", "0", "--root", path(&root)])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let address = line.trim().rsplit("http://").next().unwrap().trim_end_matches('/').to_string();
    let get = |target: &str| {
        let mut stream = std::net::TcpStream::connect(&address).unwrap();
        write!(stream, "GET {target} HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
        let mut response = String::new();
        stream.read_to_string(&mut response).unwrap();
        response
    };
    let index = get("/");
    assert!(index.starts_with("HTTP/1.1 200 OK") && index.contains("Content-Type: text/html"), "{index}");
    assert!(get("/web/app.js").contains("Content-Type: text/javascript"));
    assert!(get("/tests/fixtures/plans/valid.json").contains("Content-Type: application/json"));
    assert!(get("/missing.html").starts_with("HTTP/1.1 404"));
    assert!(get("/../Cargo.toml").starts_with("HTTP/1.1 403"));
    assert!(get("/.git/config").starts_with("HTTP/1.1 403"));
    child.kill().unwrap();
    child.wait().unwrap();
}
