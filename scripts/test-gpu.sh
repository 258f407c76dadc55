#!/usr/bin/env bash
# The native GPU tests (cli/tests/gpu.rs): the same greedy plan on the CPU and through
# wgpu, and a training run on wgpu. Not part of scripts/test.sh: burn's wgpu stack adds
# about 31 CPU-minutes to a cold native build (measured here), too much for CI's budget on
# a fresh machine. On a machine without a GPU it uses Chromium's SwiftShader, a Vulkan
# driver on the CPU (scripts/install-deps.sh installs Chromium). The tests are ignored in a
# plain `cargo test`; here they run with --ignored, and fail when no adapter opens.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"
if [ -z "${VK_ICD_FILENAMES:-}" ] && [ -f /usr/lib/chromium/vk_swiftshader_icd.json ]; then
  export VK_ICD_FILENAMES=/usr/lib/chromium/vk_swiftshader_icd.json
  export LD_LIBRARY_PATH="/usr/lib/chromium${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
fi
cargo test --release --locked -p c2t-cli --features wgpu --test gpu -- --ignored
