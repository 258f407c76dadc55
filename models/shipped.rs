// The shipped C2T-JA model, written once: the path from the repository root of the model
// file that `c2t --solver model` carries and uses without `--model`, and that the tests load
// as the index's C2T-JA. `models/index.json` names the same file for its entry `c2t-ja`
// (cli/tests/suite/cli.rs checks it). Rust code reads it with
// `include!("<path to>/models/shipped.rs")` and then `shipped_model!()`, a string literal, so
// that `include_bytes!(concat!("<path to the root>/", shipped_model!()))` works.
macro_rules! shipped_model {
    () => {
        "models/cpu-glimpse-dagger-rl-c2t-ja/model.c2t"
    };
}
