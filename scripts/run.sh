#!/usr/bin/env bash
# The main job: build the browser planner (wasm into pkg/) and a small static server, then
# serve the page on localhost and print its URL. Stop with Ctrl-C. PORT picks the port
# (default 8080). It builds only what serving needs: the planner runs in the browser, so
# neither burn nor HiGHS is built natively here (scripts/test.sh builds everything).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"
port="${PORT:-8080}"

bash scripts/install-deps.sh serve
cargo build --release --locked -p c2t-serve
bash scripts/build-web.sh
exec "$CARGO_TARGET_DIR/release/c2t-serve" --port "$port" --root .
