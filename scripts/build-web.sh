#!/usr/bin/env bash
# Builds the browser planner: the c2t-web crate to wasm (release), then wasm-bindgen
# (`--target web`), with binaryen's wasm-opt in between, twice:
#   pkg/core/  the core alone (feature `model` off): what the page's main thread loads;
#   pkg/       the core and the policy network: what the planning worker loads when a
#              model is first asked for.
# Each wasm and its glue get a gzip copy beside them (FILE.gz) for `c2t serve`.
# The wasm uses SIMD (simd128, set for every wasm32 build in .cargo/config.toml; every
# current browser has it). A cold build compiles burn with its flex and WebGPU backends for
# wasm32 (about 20 minutes on two cores).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"
optimized="$(mktemp -d)"
trap 'rm -rf "$optimized"' EXIT

# wasm-opt runs on cargo's output, before wasm-bindgen: run after it, Debian's binaryen (108)
# rewrites the function table that wasm-bindgen's glue fills, and the module no longer
# instantiates. The features are the ones rustc's wasm32 target emits, and SIMD; -O3 for speed.
build() { # OUT_DIR CARGO_FLAGS...
  local out="$1"
  shift
  cargo build --release --locked --target wasm32-unknown-unknown -p c2t-web "$@"
  wasm-opt -O3 --strip-debug --enable-simd --enable-bulk-memory --enable-nontrapping-float-to-int --enable-sign-ext \
    --enable-mutable-globals --enable-reference-types --enable-multivalue \
    "$CARGO_TARGET_DIR/wasm32-unknown-unknown/release/c2t_web.wasm" -o "$optimized/c2t_web.wasm"
  wasm-bindgen --target web --no-typescript --remove-name-section --out-dir "$out" "$optimized/c2t_web.wasm"
  # gzip copies beside them, which `c2t serve` sends to browsers that accept gzip.
  gzip -9 -k -f "$out/c2t_web_bg.wasm" "$out/c2t_web.js"
  ls -l "$out/c2t_web_bg.wasm" "$out/c2t_web_bg.wasm.gz"
}
build pkg/core --no-default-features
build pkg
