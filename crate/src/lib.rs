//! # c2t
//!
//! The planning core of C2T-JA (Causal-Channel Transformer for Joint Allocation): a team
//! of UAVs leaves one base to do tasks with prerequisites, each within its flight range,
//! and must come home; the goal is to complete as many tasks as possible.
//!
//! The core is pure: it reads and writes strings, never files, clocks or the network,
//! so that the command-line tool, the browser build and the tests share it unchanged.
//! See `ARCHITECTURE.md` at the repository root for the map.

// burn's `slice` takes one range per dimension, so `[0..n]` is a one-dimensional slice,
// not the mistaken one-element array of ranges this lint looks for.
#![allow(clippy::single_range_in_vec_init)]

#[macro_use]
pub mod names;
pub mod beam;
pub mod bench;
pub mod causal;
pub mod exact;
pub mod explain;
pub mod generator;
pub mod instance;
mod json;
pub mod mdp;
#[cfg(feature = "model")]
pub mod model;
pub mod plan;
pub mod plot;
pub mod policy;
pub mod rng;
pub mod search;
pub mod solve;
pub mod stats;
pub mod symmetry;
pub mod temperature;
#[cfg(feature = "model")]
pub mod train;
pub mod validate;

pub use generator::{generate, BasePlacement, GeneratorConfig, Layout, Preset, Structure, PRESETS};
pub use instance::{Instance, InstanceError, Task, Uav, BASE};
pub use json::JsonError;
pub use mdp::{replay, Env, EnvOptions, JointAction, Mask, MdpError};
pub use plan::{Plan, PlanError, Trace};
pub use policy::{rollout, GreedyPolicy, Policy, RandomPolicy, Rollout};
#[cfg(feature = "model")]
pub use solve::LoadedModel;
pub use solve::{solve, solve_with_stop, SolveError, Solver, SolverName};
pub use stats::Summary;
pub use validate::{validate, Metrics, Report, Violation};
