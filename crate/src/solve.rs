//! The solvers offered by name, behind one entry point for the CLI and the browser.

use crate::instance::Instance;
use crate::mdp::{EnvOptions, MdpError};
use crate::policy::{rollout, GreedyPolicy, RandomPolicy, Rollout};

/// A solver the command line and the web app can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SolverName {
    /// [`GreedyPolicy`]: nearest open task first.
    Greedy,
    /// [`RandomPolicy`]: a uniformly random feasible choice, seeded.
    Random,
}

impl SolverName {
    pub const ALL: [SolverName; 2] = [SolverName::Greedy, SolverName::Random];

    pub fn name(self) -> &'static str {
        match self {
            SolverName::Greedy => "greedy",
            SolverName::Random => "random",
        }
    }

    /// Parses a solver name.
    pub fn parse(text: &str) -> Result<Self, String> {
        Self::ALL.into_iter().find(|s| s.name() == text).ok_or_else(|| {
            let names: Vec<&str> = Self::ALL.iter().map(|s| s.name()).collect();
            format!("unknown solver {text:?}: expected one of {}", names.join(", "))
        })
    }
}

impl std::fmt::Display for SolverName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Solves an instance with the named solver. `seed` drives the randomized solvers.
pub fn solve(instance: &Instance, options: EnvOptions, solver: SolverName, seed: u64) -> Result<Rollout, MdpError> {
    match solver {
        SolverName::Greedy => rollout(instance, options, &mut GreedyPolicy),
        SolverName::Random => rollout(instance, options, &mut RandomPolicy::new(seed)),
    }
}
