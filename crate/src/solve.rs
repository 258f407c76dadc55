//! The solvers offered by name, behind one entry point for the CLI and the browser.

use crate::instance::Instance;
use crate::mdp::{EnvOptions, MdpError};
#[cfg(feature = "model")]
use crate::model::{
    decode::{plan as model_plan, DecodeError, InferenceOptions},
    store::ModelHeader,
    PolicyNetwork,
};
use crate::policy::{rollout, GreedyPolicy, RandomPolicy, Rollout};

/// A solver the command line and the web app can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SolverName {
    /// [`GreedyPolicy`]: nearest open task first.
    Greedy,
    /// [`RandomPolicy`]: a uniformly random feasible choice, seeded.
    Random,
    /// A trained policy network, loaded from a model file.
    Model,
}

impl SolverName {
    pub const ALL: [SolverName; 3] = [SolverName::Greedy, SolverName::Random, SolverName::Model];

    pub fn name(self) -> &'static str {
        match self {
            SolverName::Greedy => "greedy",
            SolverName::Random => "random",
            SolverName::Model => "model",
        }
    }

    /// Parses a solver name.
    pub fn parse(text: &str) -> Result<Self, String> {
        crate::parse_name(text, &Self::ALL, Self::name, "solver")
    }
}

impl std::fmt::Display for SolverName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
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
    /// A network with its inference options.
    #[cfg(feature = "model")]
    Model(Box<LoadedModel>, InferenceOptions),
}

impl Solver {
    /// The solver's name.
    pub fn name(&self) -> SolverName {
        match self {
            Solver::Greedy => SolverName::Greedy,
            Solver::Random(_) => SolverName::Random,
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
    #[cfg(feature = "model")]
    #[error(transparent)]
    Decode(#[from] DecodeError),
}

/// Solves an instance.
pub fn solve(instance: &Instance, options: EnvOptions, solver: &Solver) -> Result<Rollout, SolveError> {
    Ok(match solver {
        Solver::Greedy => rollout(instance, options, &mut GreedyPolicy)?,
        Solver::Random(seed) => rollout(instance, options, &mut RandomPolicy::new(*seed))?,
        #[cfg(feature = "model")]
        Solver::Model(model, inference) => {
            model_plan(&model.network, &model.header.config, instance, options, *inference, &model.device)?
        }
    })
}
