#!/usr/bin/env bash
# Installs what a fresh machine lacks for c2t, then checks that each tool works.
#
#   bash scripts/install-deps.sh serve   # what the main command needs: the wasm32 target,
#                                        # wasm-bindgen-cli at the Cargo.lock version and
#                                        # Debian's binaryen (wasm-opt)
#   bash scripts/install-deps.sh         # everything (the test suite): the above, and Node.js
#                                        # and npm, Debian's Chromium and chromium-driver,
#                                        # cmake, a C++ compiler and libclang (HiGHS)
#
# Idempotent: it installs only what is missing, and each check looks for what the build
# actually uses (the libclang.so that bindgen opens, not any file named libclang*). It ends
# by running each tool and printing its version, or names the package that would fix it.
set -euo pipefail
mode="${1:-all}"
case "$mode" in
  serve | all) ;;
  *)
    echo "install-deps.sh: unknown mode '$mode' (serve or all)" >&2
    exit 2
    ;;
esac
root="$(cd "$(dirname "$0")/.." && pwd)"

# The libclang that clang-sys (bindgen's loader) would open: LIBCLANG_PATH first, then the
# places it searches, by the names it accepts; a candidate counts only if it exports
# clang_createIndex, which rules out LLVM's C++ library libclang-cpp.so.
find_libclang() {
  local dirs=() dir file
  [ -n "${LIBCLANG_PATH:-}" ] && dirs+=("$LIBCLANG_PATH")
  dirs+=(/usr/lib/llvm-*/lib /usr/lib/x86_64-linux-gnu /usr/lib/aarch64-linux-gnu /usr/lib64 /usr/lib /usr/local/lib)
  for dir in "${dirs[@]}"; do
    for file in "$dir"/libclang.so "$dir"/libclang.so.* "$dir"/libclang-[0-9]*.so "$dir"/libclang-[0-9]*.so.*; do
      [ -e "$file" ] || continue
      # Not grep -q: it would stop reading early, and under pipefail nm's SIGPIPE would
      # fail the test.
      if nm -D --defined-only "$file" 2>/dev/null | grep -w clang_createIndex >/dev/null; then
        echo "$file"
        return 0
      fi
    done
  done
  return 1
}

if ! rustup target list --installed | grep -qx wasm32-unknown-unknown; then
  rustup target add wasm32-unknown-unknown
fi

missing=()
command -v wasm-opt >/dev/null || missing+=(binaryen)
if [ "$mode" = all ]; then
  command -v node >/dev/null || missing+=(nodejs)
  command -v npm >/dev/null || missing+=(npm)
  [ -x /usr/bin/chromium ] || missing+=(chromium)
  [ -x /usr/bin/chromedriver ] || missing+=(chromium-driver)
  command -v cmake >/dev/null || missing+=(cmake)
  command -v c++ >/dev/null || missing+=(g++)
  command -v nm >/dev/null || missing+=(binutils)
  find_libclang >/dev/null || missing+=(libclang-dev)
fi
if [ "${#missing[@]}" -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "missing: ${missing[*]}; install them (apt-get install ${missing[*]}) or run as root" >&2
    exit 1
  fi
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
fi

# wasm-bindgen's output must come from the CLI of exactly the library's version.
wanted="$(awk '/^name = "wasm-bindgen"$/ { getline; gsub(/version = |"/, ""); print; exit }' "$root/Cargo.lock")"
if [ "$(wasm-bindgen --version 2>/dev/null | awk '{print $2}')" != "$wanted" ]; then
  echo "installing wasm-bindgen-cli $wanted (about 4 minutes on two cores)"
  # Not --locked: the CLI's own lock file pins crates that some registry mirrors lack.
  cargo install wasm-bindgen-cli --version "=$wanted"
fi

# Each tool, run: its version, or what is wrong and which package fixes it.
failed=0
check() {
  local name="$1" fix="$2"
  shift 2
  local out
  # The whole output, then its first line: a pipe into head could cut the tool off.
  # Standard error is left out (Debian's chromium wrapper prints a warning there).
  if out="$("$@" 2>/dev/null)" && [ -n "$out" ]; then
    printf '  %-16s %s\n' "$name" "${out%%$'\n'*}"
  else
    printf '  %-16s FAILED: %s\n' "$name" "$fix" >&2
    failed=1
  fi
}
echo "install-deps ($mode):"
check rustc "install the Rust toolchain (rustup)" rustc --version
check wasm32 "rustup target add wasm32-unknown-unknown" \
  bash -c 'rustup target list --installed | grep -x wasm32-unknown-unknown'
check wasm-bindgen "cargo install wasm-bindgen-cli --version =$wanted" \
  bash -c "wasm-bindgen --version | grep -F ' $wanted'"
check wasm-opt "apt-get install binaryen" wasm-opt --version
if [ "$mode" = all ]; then
  check node "apt-get install nodejs" node --version
  check npm "apt-get install npm" npm --version
  check chromium "apt-get install chromium" /usr/bin/chromium --version
  check chromedriver "apt-get install chromium-driver" /usr/bin/chromedriver --version
  check cmake "apt-get install cmake" cmake --version
  check c++ "apt-get install g++" c++ --version
  check libclang "apt-get install libclang-dev (bindgen opens libclang.so, not libclang-cpp.so)" find_libclang
fi
if [ "$failed" -ne 0 ]; then
  echo "install-deps: some tools are missing or broken (see above)" >&2
  exit 1
fi
