//! The solvers offered by name, behind one entry point for the CLI and the browser.

use crate::instance::Instance;
use crate::mdp::{EnvOptions, MdpError};
#[cfg(feature = "model")]
use crate::model::{
    decode::{plan as model_plan, DecodeError, InferenceOptions},
    store::ModelHeader,
    PolicyNetwork,
};
use crate::plan::Plan;
use crate::policy::{rollout, GreedyPolicy, RandomPolicy, Rollout};
use crate::search::{improve, SearchOptions, SearchProgress};

crate::names::named! {
    /// A solver the command line and the web app can name.
    pub enum SolverName as "solver" {
        /// [`GreedyPolicy`]: nearest open task first.
        Greedy = "greedy",
        /// [`RandomPolicy`]: a uniformly random feasible choice, seeded.
        Random = "random",
        /// A trained policy network, loaded from a model file.
        Model = "model",
        /// Large-neighbourhood search from the greedy plan (or a warm start).
        Search = "search",
        /// The time-indexed MIP solved by HiGHS (feature `exact`).
        Exact = "exact",
    }
}

#[cfg(feature = "model")]
/// A policy network ready to plan: its header (configuration and metadata), its weights
/// and the device they live on.
#[derive(Debug, Clone)]
pub struct LoadedModel {
    pub header: ModelHeader,
    pub network: PolicyNetwork,
    pub device: burn::prelude::Device,
}

/// A solver with everything it needs.
#[derive(Debug, Clone)]
pub enum Solver {
    Greedy,
    /// The random policy with its seed.
    Random(u64),
    /// The search with its options, from a warm-start plan or else the greedy plan.
    Search(SearchOptions, Option<Plan>),
    /// The MIP with its options, warm-started from a plan or else the greedy plan.
    #[cfg(feature = "exact")]
    Exact(crate::exact::MipOptions, Option<Plan>),
    /// A network with its inference options.
    #[cfg(feature = "model")]
    Model(Box<LoadedModel>, InferenceOptions),
}

impl Solver {
    /// The exact solver with a time limit, warm-started from a plan or else the greedy plan;
    /// an error in a build without it.
    pub fn exact(time_limit: Option<f64>, warm: Option<Plan>) -> Result<Solver, SolveError> {
        #[cfg(feature = "exact")]
        return Ok(Solver::Exact(crate::exact::MipOptions { time_limit, ..Default::default() }, warm));
        #[cfg(not(feature = "exact"))]
        {
            let _ = (time_limit, warm);
            Err(SolveError::ExactUnavailable)
        }
    }

    /// The same solver with another seed: the random policy's and the search's; the others
    /// are unchanged.
    pub fn reseeded(&self, seed: u64) -> Solver {
        match self {
            Solver::Random(_) => Solver::Random(seed),
            Solver::Search(options, warm) => Solver::Search(SearchOptions { seed, ..*options }, warm.clone()),
            other => other.clone(),
        }
    }

    /// The plan a search or exact solver starts from, if it was given one.
    pub fn warm_start(&self) -> Option<&Plan> {
        match self {
            Solver::Search(_, warm) => warm.as_ref(),
            #[cfg(feature = "exact")]
            Solver::Exact(_, warm) => warm.as_ref(),
            _ => None,
        }
    }

    /// The solver's name.
    pub fn name(&self) -> SolverName {
        match self {
            Solver::Greedy => SolverName::Greedy,
            Solver::Random(_) => SolverName::Random,
            Solver::Search(..) => SolverName::Search,
            #[cfg(feature = "exact")]
            Solver::Exact(..) => SolverName::Exact,
            #[cfg(feature = "model")]
            Solver::Model(..) => SolverName::Model,
        }
    }
}

/// Why a solver failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    #[error(transparent)]
    Mdp(#[from] MdpError),
    #[error("the search and exact solvers plan with full information; drop the perception radius")]
    FullInformationOnly,
    #[error("this c2t was built without the exact solver: build with `--features exact`")]
    ExactUnavailable,
    #[cfg(feature = "exact")]
    #[error(transparent)]
    Exact(#[from] crate::exact::MipError),
    #[cfg(feature = "model")]
    #[error(transparent)]
    Decode(#[from] DecodeError),
}

/// Where the search and the exact solver start: the warm-start plan, or the greedy one.
/// Both plan with full information.
pub fn start_plan(instance: &Instance, options: EnvOptions, warm: Option<&Plan>) -> Result<Plan, SolveError> {
    if options.perception_radius.is_some() {
        return Err(SolveError::FullInformationOnly);
    }
    match warm {
        Some(plan) => Ok(plan.clone()),
        None => Ok(rollout(instance, options, &mut GreedyPolicy)?.plan),
    }
}

/// Solves an instance.
pub fn solve(instance: &Instance, options: EnvOptions, solver: &Solver) -> Result<Rollout, SolveError> {
    solve_with_stop(instance, options, solver, &mut |_| true)
}

/// Solves an instance; an anytime solver asks `keep_going` before each step and returns
/// its best plan when told to stop (the caller's clock or interrupt).
pub fn solve_with_stop(
    instance: &Instance,
    options: EnvOptions,
    solver: &Solver,
    keep_going: &mut dyn FnMut(SearchProgress) -> bool,
) -> Result<Rollout, SolveError> {
    solve_reporting(instance, options, solver, keep_going).map(|solved| solved.rollout)
}

/// A solver's plan, with what the exact solver says about it.
#[derive(Debug, Clone)]
pub struct Solved {
    pub rollout: Rollout,
    /// The MIP's status, objective, bound and gap, from the exact solver.
    pub mip: Option<crate::exact::MipSummary>,
}

/// The search from `plan`, with full information, for as long as `keep_going` says: how a
/// model's plan is improved within a time budget.
pub fn search_from(
    instance: &Instance,
    plan: Plan,
    keep_going: &mut dyn FnMut(SearchProgress) -> bool,
) -> Result<Rollout, SolveError> {
    let search = SearchOptions { iterations: usize::MAX, ..SearchOptions::default() };
    solve_with_stop(instance, EnvOptions::default(), &Solver::Search(search, Some(plan)), keep_going)
}

/// [`solve_with_stop`], keeping the exact solver's report.
pub fn solve_reporting(
    instance: &Instance,
    options: EnvOptions,
    solver: &Solver,
    keep_going: &mut dyn FnMut(SearchProgress) -> bool,
) -> Result<Solved, SolveError> {
    let (plan, mip) = match solver {
        Solver::Search(search, warm) => {
            let start = start_plan(instance, options, warm.as_ref())?;
            (improve(instance, &start, search, keep_going), None)
        }
        #[cfg(feature = "exact")]
        Solver::Exact(mip, warm) => {
            let start = start_plan(instance, options, warm.as_ref())?;
            let result = crate::exact::solve_mip(instance, mip, Some(&start))?;
            (result.plan, Some(result.summary))
        }
        Solver::Greedy => return Ok(Solved { rollout: rollout(instance, options, &mut GreedyPolicy)?, mip: None }),
        Solver::Random(seed) => {
            let rollout = rollout(instance, options, &mut RandomPolicy::new(*seed))?;
            return Ok(Solved { rollout, mip: None });
        }
        #[cfg(feature = "model")]
        Solver::Model(model, inference) => {
            let rollout =
                model_plan(&model.network, &model.header.config, instance, options, *inference, &model.device)?;
            return Ok(Solved { rollout, mip: None });
        }
    };
    // The search's and the MIP's plans are replayed so that they come with their trace.
    let env = crate::mdp::replay(instance, &plan, options)?;
    Ok(Solved { rollout: Rollout::of(&env), mip })
}
