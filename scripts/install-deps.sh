#!/usr/bin/env bash
# Installs what a fresh machine lacks for building and testing c2t: the wasm32 target,
# wasm-bindgen-cli at the Cargo.lock version of wasm-bindgen (the browser build), Node.js
# and npm (the wasm check, the browser tests), Debian's Chromium and chromium-driver (the
# browser tests), and cmake and libclang (to build HiGHS for the exact solver).
# Idempotent: it installs only what is missing.
set -euo pipefail

if ! rustup target list --installed | grep -qx wasm32-unknown-unknown; then
  rustup target add wasm32-unknown-unknown
fi
missing=()
command -v node >/dev/null || missing+=(nodejs)
command -v npm >/dev/null || missing+=(npm)
[ -x /usr/bin/chromium ] || missing+=(chromium)
[ -x /usr/bin/chromedriver ] || missing+=(chromium-driver)
command -v cmake >/dev/null || missing+=(cmake)
ls /usr/lib/llvm-*/lib/libclang*.so* >/dev/null 2>&1 || missing+=(libclang-dev)
command -v c++ >/dev/null || missing+=(g++)
if [ "${#missing[@]}" -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "missing: ${missing[*]}; install them (apt-get install ${missing[*]}) or run as root" >&2
    exit 1
  fi
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
fi

# wasm-bindgen's output must come from the CLI of exactly the library's version.
root="$(cd "$(dirname "$0")/.." && pwd)"
wanted="$(awk '/^name = "wasm-bindgen"$/ { getline; gsub(/version = |"/, ""); print; exit }' "$root/Cargo.lock")"
if [ "$(wasm-bindgen --version 2>/dev/null | awk '{print $2}')" != "$wanted" ]; then
  echo "installing wasm-bindgen-cli $wanted (about 10 minutes on two cores)"
  # Not --locked: the CLI's own lock file pins crates that some registry mirrors lack.
  cargo install wasm-bindgen-cli --version "=$wanted"
fi
