#!/usr/bin/env bash
# The demo in a browser (WebGL2).
#
#   web/build.sh          builds scene1 for the web into web/dist (index.html, the
#                         wasm and its JavaScript)
#   web/build.sh serve    builds it, then serves it on http://127.0.0.1:8080/
#                         (PORT=... for another port)
#   web/build.sh test     builds it, then checks it in headless Chromium (see
#                         crates/web_check); SCREENSHOT=path saves what the browser shows
#
# Adds the wasm32-unknown-unknown target and installs the wasm-bindgen CLI of the version
# in Cargo.lock when they are missing; runs wasm-opt when binaryen 132 or newer is
# installed (WASM_OPT=0 skips it).
set -euo pipefail
cd "$(dirname "$0")/.."

target_dir="${CARGO_TARGET_DIR:-target}"
out=web/dist
features=debug-draw,mesh-ground

if ! rustup target list --installed | grep -qx wasm32-unknown-unknown; then
  echo "== rustup target add wasm32-unknown-unknown"
  rustup target add wasm32-unknown-unknown
fi

# wasm-bindgen's CLI must be the version of the wasm-bindgen crate the build links.
version=$(awk '/^name = "wasm-bindgen"$/ { getline; gsub(/[^0-9.]/, "", $0); print; exit }' Cargo.lock)
bindgen=wasm-bindgen
if ! command -v "$bindgen" >/dev/null 2>&1; then
  # Where cargo install puts it, when that folder is not on PATH.
  bindgen="${CARGO_HOME:-$HOME/.cargo}/bin/wasm-bindgen"
fi
if [ "$("$bindgen" --version 2>/dev/null | awk '{ print $2 }')" != "$version" ]; then
  echo "== cargo install wasm-bindgen-cli $version"
  # With the CLI's own lock file when the registry has every version it names, else
  # with the newest versions that fit its requirements.
  cargo install wasm-bindgen-cli --version "$version" --locked ||
    cargo install wasm-bindgen-cli --version "$version"
  bindgen="${CARGO_HOME:-$HOME/.cargo}/bin/wasm-bindgen"
fi

echo "== cargo build (profile web, wasm32-unknown-unknown)"
cargo build --profile web --target wasm32-unknown-unknown --example scene1 --features "$features"

echo "== wasm-bindgen"
rm -rf "$out"
mkdir -p "$out"
"$bindgen" --target web --no-typescript --out-dir "$out" --out-name scene1 \
  "$target_dir/wasm32-unknown-unknown/web/examples/scene1.wasm"

# Binaryen 132 (npm's binaryen package) makes a module the browser runs; Debian 12's 108
# makes one it rejects (a table of functions it no longer reads as such): older ones are
# passed over.
opt_version=$(wasm-opt --version 2>/dev/null | awk '{ print $3 }' || true)
if [ "${WASM_OPT:-1}" = 0 ]; then
  :
elif [ -z "$opt_version" ]; then
  echo "(no wasm-opt: the module is left as wasm-bindgen wrote it)"
elif [ "$opt_version" -lt 132 ] 2>/dev/null; then
  echo "(wasm-opt $opt_version is older than 132, whose output the browser runs: skipped)"
else
  echo "== wasm-opt $opt_version"
  wasm-opt -O1 --enable-bulk-memory --enable-mutable-globals --enable-nontrapping-float-to-int \
    --enable-sign-ext --enable-reference-types --enable-multivalue \
    -o "$out/scene1_bg.opt.wasm" "$out/scene1_bg.wasm"
  mv "$out/scene1_bg.opt.wasm" "$out/scene1_bg.wasm"
fi

cp web/index.html "$out/"
# (The demo builds its robot and terrain from code: no assets to copy.)
ls -l "$out"

case "${1:-}" in
  serve)
    cargo run --release -p web_check -- serve "$out" --port "${PORT:-8080}"
    ;;
  test)
    args=(test "$out")
    if [ -n "${SCREENSHOT:-}" ]; then
      args+=(--screenshot "$SCREENSHOT")
    fi
    cargo run --release -p web_check -- "${args[@]}"
    ;;
  "") ;;
  *)
    echo "usage: web/build.sh [serve|test]" >&2
    exit 2
    ;;
esac
