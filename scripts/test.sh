#!/usr/bin/env bash
# The whole test suite: unit, integration and property tests of every crate (the exact
# solver included), then the wasm build of the core compared byte for byte with the
# native build. Installs what is missing first (scripts/install-deps.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"

bash scripts/install-deps.sh

echo "== cargo test (release profile, target dir $CARGO_TARGET_DIR)"
cargo test --release --workspace --locked --features c2t/exact

echo "== wasm: the generator and the greedy policy in wasm agree with the native CLI"
cargo build --release --locked -p c2t --bin c2t --features exact
cargo build --release --locked --target wasm32-unknown-unknown -p c2t-wasm-probe
node tests/wasm/determinism.mjs \
  "$CARGO_TARGET_DIR/wasm32-unknown-unknown/release/c2t_wasm_probe.wasm" \
  "$CARGO_TARGET_DIR/release/c2t"

echo "== browser: the plan viewer in headless Chromium"
if [ ! -d node_modules/playwright-core ]; then
  npm ci --no-audit --no-fund
fi
C2T_BIN="$CARGO_TARGET_DIR/release/c2t" node --test tests/e2e/
