//! The solver flags that `solve` and `eval` share, and the solver they build.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use c2t::model::backend::DeviceChoice;
use c2t::model::decode::{Beam, InferenceOptions};
use c2t::search::{SearchOptions, SearchProgress};
use c2t::temperature::Temperature;
use c2t::{EnvOptions, LoadedModel, Plan, Solver, SolverName};

use crate::files::{load_model, load_model_bytes, read_input};

include!("../../models/shipped.rs");

/// The shipped C2T-JA model, used by `--solver model` without `--model`: its file in the
/// tree, and its bytes built into the binary, so that a binary run outside the checkout has
/// it too.
pub const DEFAULT_MODEL: &str = shipped_model!();
const DEFAULT_MODEL_BYTES: &[u8] = include_bytes!(concat!("../../", shipped_model!()));

#[derive(clap::Args)]
pub struct SolverArgs {
    /// The solver: greedy, random, model, search or exact.
    #[arg(long, default_value = "greedy", value_parser = SolverName::parse)]
    pub solver: SolverName,
    /// The model file for `--solver model` (a `.c2t` file); by default the shipped C2T-JA
    /// model (models/index.json's `c2t-ja`), which the binary carries.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// With `--solver model`: also sample this many episodes and keep the best plan.
    #[arg(long, default_value_t = 0)]
    pub samples: usize,
    /// With `--samples`: the temperature the samples are drawn at; below 1 they keep closer
    /// to the greedy plan, above 1 they spread.
    #[arg(long, default_value = "1")]
    pub temperature: Temperature,
    /// With `--solver model`: decode all 8 symmetries of the square and keep the best plan.
    #[arg(long)]
    pub symmetries: bool,
    /// With `--solver model`: also plan by beam search with greedy rollouts, WIDTHxEXPANSION
    /// (4x4, say), and keep the best plan.
    #[arg(long)]
    pub beam: Option<Beam>,
    /// With `--solver model`: then the search from the model's plan for this many seconds
    /// (it keeps the model's plan unless it finds a better one): the model plus search.
    #[arg(long, value_name = "SECONDS")]
    pub then_search: Option<f64>,
    /// With `--solver search` or `exact`: stop after this many seconds, keeping the best
    /// plan so far. Given alone, it is the search's only stop; given with `--iterations`,
    /// the search stops at whichever limit it reaches first.
    #[arg(long)]
    pub time_limit: Option<f64>,
    /// With `--solver search`: stop after this many iterations (deterministic for `--seed`).
    /// Default: 2000 when no `--time-limit` is given, no limit when one is.
    #[arg(long)]
    pub iterations: Option<usize>,
    /// With `--solver search`: start from this plan (a model's, say) instead of the greedy one.
    #[arg(long)]
    pub warm_start: Option<PathBuf>,
    /// Seed of randomized solvers (the random policy, the search, and a model's samples).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Partial observability: tasks become known within this distance of the base or a UAV.
    #[arg(long, allow_negative_numbers = true)]
    pub perception_radius: Option<f64>,
}

impl SolverArgs {
    /// The environment the solver plans in: full information, or the perception radius.
    pub fn env_options(&self) -> Result<EnvOptions> {
        Ok(EnvOptions::with_optional_radius(self.perception_radius)?)
    }

    /// The model `--solver model` plans with: `--model`, or the shipped one.
    pub fn model(&self, device: DeviceChoice) -> Result<Option<LoadedModel>> {
        match (&self.model, self.solver) {
            (Some(path), _) => load_model(path, device).map(Some),
            (None, SolverName::Model) => {
                load_model_bytes(DEFAULT_MODEL_BYTES, &format!("the shipped model ({DEFAULT_MODEL})"), device).map(Some)
            }
            _ => Ok(None),
        }
    }

    /// The solver the flags name; `seed` feeds the randomized ones.
    pub fn build(&self, seed: u64, model: Option<&LoadedModel>) -> Result<Solver> {
        let name = self.solver;
        if name != SolverName::Model
            && (self.model.is_some() || self.samples > 0 || self.symmetries || self.beam.is_some())
        {
            bail!("--model, --samples, --beam and --symmetries go with --solver model");
        }
        if self.temperature != Temperature::ONE && self.samples == 0 {
            bail!("--temperature is that of the samples: it goes with --samples");
        }
        if let Some(seconds) = self.then_search {
            if name != SolverName::Model {
                bail!("--then-search goes with --solver model");
            }
            if !(seconds.is_finite() && seconds > 0.0) {
                bail!("--then-search must be a positive number of seconds");
            }
            if self.perception_radius.is_some() {
                bail!("--then-search plans with full information: leave out --perception-radius");
            }
        }
        if name != SolverName::Search && self.iterations.is_some() {
            bail!("--iterations goes with --solver search");
        }
        if !matches!(name, SolverName::Search | SolverName::Exact)
            && (self.time_limit.is_some() || self.warm_start.is_some())
        {
            bail!("--time-limit and --warm-start go with --solver search or exact");
        }
        Ok(match name {
            SolverName::Greedy => Solver::Greedy,
            SolverName::Random => Solver::Random(seed),
            SolverName::Search | SolverName::Exact => {
                let warm = match &self.warm_start {
                    Some(path) => Some(
                        Plan::from_plan_or_trace_json(&read_input(&path.to_string_lossy())?)
                            .with_context(|| path.display().to_string())?,
                    ),
                    None => None,
                };
                if self.time_limit.is_some_and(|t| !(t.is_finite() && t > 0.0)) {
                    bail!("--time-limit must be a positive number of seconds");
                }
                if name == SolverName::Exact {
                    return Ok(Solver::exact(self.time_limit, warm)?);
                }
                let iterations = SearchOptions::iterations_for(self.iterations, self.time_limit);
                Solver::Search(SearchOptions { iterations, seed, ..Default::default() }, warm)
            }
            SolverName::Model => {
                let Some(model) = model else { bail!("--solver model needs a model") };
                let options = InferenceOptions {
                    samples: self.samples,
                    temperature: self.temperature,
                    symmetries: self.symmetries,
                    seed,
                    beam: self.beam,
                };
                Solver::Model(Box::new(model.clone()), options)
            }
        })
    }

    /// The solver's name as reports give it, with the search after it under `--then-search`.
    pub fn label(&self, name: SolverName) -> String {
        match self.then_search {
            Some(seconds) => format!("{name} then the search {seconds} s"),
            None => name.to_string(),
        }
    }

    /// The plan after `--then-search`: the search from `planned`'s plan for that long, or
    /// `planned` itself without the flag.
    pub fn then_search(&self, instance: &c2t::Instance, planned: c2t::Rollout) -> Result<c2t::Rollout> {
        Ok(search_after(instance, planned, self.then_search)?)
    }
}

/// The search from `planned`'s plan for `seconds`, or `planned` itself when no seconds are
/// given or left: the model plus search of `--then-search` and of `bench`'s methods.
pub fn search_after(
    instance: &c2t::Instance,
    planned: c2t::Rollout,
    seconds: Option<f64>,
) -> Result<c2t::Rollout, c2t::SolveError> {
    match seconds {
        Some(seconds) if seconds > 0.0 => {
            c2t::solve::search_from(instance, planned.plan, &mut stopwatch(Some(seconds), false))
        }
        _ => Ok(planned),
    }
}

/// The search's stop rule: a time limit if one is given, and a progress line on standard
/// error every two seconds when `verbose`.
pub fn stopwatch(limit: Option<f64>, verbose: bool) -> impl FnMut(SearchProgress) -> bool {
    let start = Instant::now();
    let mut last_report = 0.0;
    move |progress| {
        let elapsed = start.elapsed().as_secs_f64();
        if verbose && elapsed - last_report >= 2.0 {
            last_report = elapsed;
            eprintln!(
                "search: {:.0}s, iteration {}, best reward {}, current {}",
                elapsed, progress.iteration, progress.best_reward, progress.current_reward
            );
        }
        limit.is_none_or(|l| elapsed < l)
    }
}

/// `f(0), ..., f(count - 1)` in that order: with one job lazily on this thread (so that a
/// caller stopping at a failure solves nothing after it), with several computed first on
/// `jobs` threads (index `i` on thread `i % jobs`). A panic in a job is raised here again.
pub fn in_order<'a, T: Send + 'a>(
    count: usize,
    jobs: usize,
    f: impl Fn(usize) -> T + Sync + 'a,
) -> Box<dyn Iterator<Item = T> + 'a> {
    if jobs <= 1 || count <= 1 {
        return Box::new((0..count).map(f));
    }
    let mut slots: Vec<Option<T>> = (0..count).map(|_| None).collect();
    std::thread::scope(|scope| {
        let f = &f;
        let handles: Vec<_> = (0..jobs.min(count))
            .map(|j| scope.spawn(move || (j..count).step_by(jobs).map(|i| (i, f(i))).collect::<Vec<_>>()))
            .collect();
        for handle in handles {
            for (i, value) in handle.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)) {
                slots[i] = Some(value);
            }
        }
    });
    Box::new(slots.into_iter().map(|slot| slot.expect("every index was computed by its job")))
}
