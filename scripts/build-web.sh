#!/usr/bin/env bash
# Builds the inspector's static web page: wasm/web/index.html + wasm/web/pkg/ (the wasm module
# and its JavaScript glue). `--serve` then serves it with `gtpfa serve` (http://127.0.0.1:8080/);
# `--dev` builds the wasm with the dev profile (quicker to build, slower to run; for tests).
# Without it the wasm is built with the `web` profile (the root Cargo.toml: release without debug
# information, symbol names removed, LTO, one codegen unit). GTPFA_WASM_OPT=1 runs binaryen's
# `wasm-opt -O` on it as well (skipped with a note when wasm-opt is missing). It is off by
# default: it gains ~6% raw, ~1% gzipped, and Debian's binaryen 108 breaks the page (its output
# turns wasm-bindgen's externref table into a funcref one: "WebAssembly.Table.set(): Argument 1
# is invalid for table"); check the page (scripts/e2e.sh) with a newer wasm-opt before using it.
#
# The wasm-bindgen CLI must be the exact version of the wasm-bindgen crate in Cargo.lock (it is
# pinned with `=` in the root Cargo.toml); this script checks that and installs the CLI with
# `cargo install wasm-bindgen-cli --version X --locked` when it is missing or different.
set -euo pipefail
cd "$(dirname "$0")/.."
serve=0
profile=web
for arg in "$@"; do
  case "$arg" in
    --serve) serve=1 ;;
    --dev) profile=debug ;;
    *) echo "usage: scripts/build-web.sh [--serve] [--dev]" >&2; exit 2 ;;
  esac
done

locked=$(awk '$0 == "name = \"wasm-bindgen\"" { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)
pinned=$(sed -n 's/^wasm-bindgen = "=\([0-9.]*\)"/\1/p' Cargo.toml)
if [ -z "$locked" ] || [ "$locked" != "$pinned" ]; then
  echo "wasm-bindgen: Cargo.lock has '$locked' but Cargo.toml pins '=$pinned'; run cargo update -p wasm-bindgen" >&2
  exit 1
fi
if ! wasm-bindgen --version 2>/dev/null | grep -qx "wasm-bindgen $locked"; then
  echo "installing wasm-bindgen-cli $locked"
  # --locked reuses the CLI's own lock file; when a crate it locks has been yanked since, fall
  # back to a fresh resolution of the same CLI version.
  cargo install wasm-bindgen-cli --version "$locked" --locked ||
    cargo install wasm-bindgen-cli --version "$locked"
fi
rustup target add wasm32-unknown-unknown >/dev/null 2>&1 || true

target_dir=${CARGO_TARGET_DIR:-target}
if [ "$profile" = web ]; then
  # wasm SIMD (every current browser has it): the geometry checks run ~1.4x native instead of
  # ~2x. RUSTFLAGS replaces .cargo/config.toml's flags, so its getrandom cfg is repeated here.
  RUSTFLAGS='--cfg getrandom_backend="wasm_js" -C target-feature=+simd128' \
    cargo build --lib --profile web --target wasm32-unknown-unknown -p gtpfa-wasm
else
  cargo build --lib --target wasm32-unknown-unknown -p gtpfa-wasm
fi
strip=()
[ "$profile" = web ] && strip=(--remove-name-section --remove-producers-section)
wasm-bindgen --target web --no-typescript "${strip[@]}" --out-dir wasm/web/pkg \
  "$target_dir/wasm32-unknown-unknown/$profile/gtpfa_wasm.wasm"
wasm=wasm/web/pkg/gtpfa_wasm_bg.wasm
if [ "$profile" = web ] && [ "${GTPFA_WASM_OPT:-0}" = 1 ]; then
  if command -v wasm-opt >/dev/null; then
    # The features rustc's wasm32 target emits (SIMD from RUSTFLAGS above) must be enabled for
    # wasm-opt to read the module; it only keeps what is already there.
    wasm-opt -O --enable-simd --enable-bulk-memory --enable-sign-ext --enable-nontrapping-float-to-int \
      --enable-mutable-globals --enable-reference-types --enable-multivalue \
      "$wasm" -o "$wasm.opt" && mv "$wasm.opt" "$wasm"
  else
    echo "note: wasm-opt (binaryen) not found; the wasm is not optimised further (apt-get install binaryen)"
  fi
fi
# `gtpfa serve` sends a fresh `X.gz` beside X to browsers that accept gzip (3.4 MB instead of
# 9.3 MB for the page's wasm); the dev build gets none, and an older one is removed.
rm -f wasm/web/pkg/*.gz
if [ "$profile" = web ]; then
  gzip -9 -k -f "$wasm" wasm/web/pkg/gtpfa_wasm.js
fi
echo "built wasm/web ($(du -h "$wasm" | cut -f1) wasm, $(gzip -9c "$wasm" | wc -c | numfmt --to=iec) gzipped)"

if [ "$serve" = 1 ]; then
  exec cargo run --release -q -p gtpfa-desktop -- serve --dir wasm/web
fi
