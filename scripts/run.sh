#!/usr/bin/env bash
# The main job: build c2t and the browser planner (wasm into pkg/), then serve the page
# on localhost and print its URL. Stop with Ctrl-C. PORT picks the port (default 8080).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"
port="${PORT:-8080}"

bash scripts/install-deps.sh
cargo build --release --locked -p c2t --bin c2t --features exact
bash scripts/build-web.sh
exec "$CARGO_TARGET_DIR/release/c2t" serve --port "$port" --root .
