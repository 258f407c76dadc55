#!/usr/bin/env bash
# The whole test suite: the formatting check; unit, integration and property tests of
# every crate (the exact solver included); clippy; the wasm build of the core compared
# byte for byte with the native build; the wasm-bindgen tests of the browser build in
# headless Chromium (generator, shipped weights, CPU against WebGPU); and the end-to-end
# suite that drives the planner page. Installs what is missing first
# (scripts/install-deps.sh all). Any failure fails it.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"

bash scripts/install-deps.sh all

echo "== cargo fmt --check (rustfmt.toml)"
cargo fmt --all --check

echo "== cargo test (release profile, target dir $CARGO_TARGET_DIR)"
cargo test --release --workspace --locked --features c2t-cli/exact

echo "== cargo clippy (every target, warnings are errors)"
cargo clippy --release --locked --workspace --features c2t-cli/exact --all-targets -- -D warnings

echo "== wasm: the generator and the greedy policy in wasm agree with the native CLI"
# The native CLI is the one `cargo test` just built for the integration tests: building it
# again with `cargo build -p c2t-cli` would unify other features (no dev-dependencies) and
# rebuild burn a second time.
cargo build --release --locked --target wasm32-unknown-unknown -p c2t-wasm-probe
node tests/wasm/determinism.mjs \
  "$CARGO_TARGET_DIR/wasm32-unknown-unknown/release/c2t_wasm_probe.wasm" \
  "$CARGO_TARGET_DIR/release/c2t"

echo "== wasm-bindgen tests of the browser build, in headless Chromium"
(
  cd web
  CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner \
    CHROMEDRIVER=/usr/bin/chromedriver WASM_BINDGEN_TEST_TIMEOUT=300 \
    cargo test --release --locked --target wasm32-unknown-unknown -p c2t-web
)

echo "== browser: the planner page in headless Chromium"
bash scripts/build-web.sh
if [ ! -d node_modules/playwright-core ]; then
  npm ci --no-audit --no-fund
fi
C2T_BIN="$CARGO_TARGET_DIR/release/c2t" node --test --test-concurrency=1 tests/e2e/
