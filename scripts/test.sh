#!/usr/bin/env bash
# The whole test suite: unit, integration and property tests of every crate, then the
# wasm build of the core compared byte for byte with the native build.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"

echo "== cargo test (release profile, target dir $CARGO_TARGET_DIR)"
cargo test --release --workspace --locked

echo "== wasm: the generator and the greedy policy in wasm agree with the native CLI"
cargo build --release --locked -p c2t --bin c2t
cargo build --release --locked --target wasm32-unknown-unknown -p c2t-wasm-probe
node tests/wasm/determinism.mjs \
  "$CARGO_TARGET_DIR/wasm32-unknown-unknown/release/c2t_wasm_probe.wasm" \
  "$CARGO_TARGET_DIR/release/c2t"
