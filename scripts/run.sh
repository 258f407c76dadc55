#!/usr/bin/env bash
# The main job: build c2t, make an example (a T100U4 instance, its greedy trace and a
# search plan), then serve the viewer on localhost and print its URL. Stop with Ctrl-C.
# (The browser planner, with the model in wasm, will take this page's place.)
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"
out="${C2T_OUT:-out}"
port="${PORT:-8080}"

bash scripts/install-deps.sh
cargo build --release --locked -p c2t --bin c2t --features exact
c2t="$CARGO_TARGET_DIR/release/c2t"

mkdir -p "$out"
"$c2t" generate --preset T100U4 --seed 126 > "$out/instance.json"
"$c2t" solve "$out/instance.json" --solver greedy --trace --out "$out/greedy-trace.json"
"$c2t" solve "$out/instance.json" --solver search --time-limit 5 --out "$out/search-plan.json"
"$c2t" validate "$out/instance.json" "$out/search-plan.json"
echo "open the page, then choose $out/instance.json and $out/greedy-trace.json (or $out/search-plan.json)"
exec "$c2t" serve --port "$port" --root .
