#!/bin/sh
# rustc time of each generated corpus file alone: a library crate that `include!`s the file,
# linked against the debug `cayley-runtime` (BENCHMARKS.md, "Corpus", compile time).
# Run from the workspace root after `cargo test -p cayley-tests --test corpus --no-run`.
set -e
root=$(pwd)
d=$root/$(dirname "$(ls -t target/debug/build/cayley-tests-*/out/corpus/report.rs | head -1)")
rt=$root/$(ls -t target/debug/deps/libcayley_runtime-*.rlib | head -1)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for m in ${MODELS:-chain1 chain3 chain5 chain7 chain10 chain15 chain21 double_pendulum_n3 gyrostat}; do
  printf '#![allow(dead_code, clippy::all)]\ninclude!("%s/%s.rs");\n' "$d" "$m" > "$tmp/lib.rs"
  for opt in 0 3; do
    s=$(date +%s.%N)
    rustc --edition 2021 --crate-type lib -C opt-level=$opt -C debuginfo=0 \
      -L dependency="$root/target/debug/deps" --extern cayley_runtime="$rt" \
      "$tmp/lib.rs" -o "$tmp/out.rlib"
    e=$(date +%s.%N)
    printf '%s opt-level %s: %.2f s (%s bytes)\n' "$m" "$opt" "$(echo "$e - $s" | bc)" "$(wc -c < "$d/$m.rs")"
  done
done
