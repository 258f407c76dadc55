//! The integration tests, one binary with a module per area, so that burn is linked once:
//!
//! - `properties`: invariants of the core over random instances, and oracles from outside
//!   the MDP;
//! - `fixtures`: the data-driven cases of `tests/fixtures/`;
//! - `cli`: the `c2t` binary as scripts use it (feature `cli`);
//! - `model`: the policy network (feature `model`);
//! - `train`: training as a user runs it, killed and resumed (features `model` and `cli`).
//!
//! `crate/tests/gpu.rs` stays a binary of its own: it needs the `wgpu` feature, a second
//! build of burn that `scripts/test.sh` leaves out.

#[cfg(feature = "cli")]
mod cli;
mod fixtures;
#[cfg(feature = "model")]
mod model;
mod properties;
#[cfg(all(feature = "model", feature = "cli"))]
mod train;
