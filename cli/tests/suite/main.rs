//! The integration tests, one binary with a module per area, so that burn is linked once:
//!
//! - `properties`: invariants of the core over random instances, and oracles from outside
//!   the MDP;
//! - `fixtures`: the data-driven cases of `tests/fixtures/`;
//! - `cli`: the `c2t` binary as scripts use it;
//! - `model`: the policy network;
//! - `train`: training as a user runs it, killed and resumed.
//!
//! They live in the binary's crate, as ripgrep's do, so that they can run the binary.
//! `cli/tests/gpu.rs` stays a binary of its own: it needs the `wgpu` feature, a second
//! build of burn that `scripts/test.sh` leaves out.

include!("../../../models/shipped.rs");

mod cli;
mod fixtures;
mod model;
mod properties;
mod train;
