#!/usr/bin/env bash
# Builds the browser planner: the c2t-web crate to wasm (release), then wasm-bindgen
# (`--target web`) into pkg/, which index.html and web/*.js import. A cold build compiles
# burn with its flex and WebGPU backends for wasm32 (about 20 minutes on two cores).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"
cargo build --release --locked --target wasm32-unknown-unknown -p c2t-web
wasm-bindgen --target web --no-typescript --remove-name-section --out-dir pkg "$CARGO_TARGET_DIR/wasm32-unknown-unknown/release/c2t_web.wasm"
ls -l pkg/c2t_web_bg.wasm
