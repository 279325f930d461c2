#!/bin/sh
# Runs every measurement behind BENCHMARKS.md, in one session, and prints the tables.
#
#   sh bench/run_all.sh [OUT_DIR]
#
# OUT_DIR (default bench-results/) receives baselines.json, cayley_bench_*.json and scaling.svg;
# criterion's raw data stay in $CARGO_TARGET_DIR/criterion (default target/criterion).
# The Python baselines create their own virtual environment (see bench/baselines/run.py).
set -eu
cd "$(dirname "$0")/.."
out="${1:-bench-results}"
mkdir -p "$out"
target="${CARGO_TARGET_DIR:-target}"

cargo bench -p cayley-models --bench rhs
cargo bench -p cayley-models --bench generation
cargo bench -p cayley-codegen --bench generation
cargo bench -p cayley-example-kinematics --bench a_omega
cargo build --release -q -p cayley-models --bin cayley
python3 bench/baselines/run.py --json "$out/baselines.json" \
    --cayley "$target/release/cayley bench --model {model} --json"
# Like-for-like instruction set: the C baselines without -march=native (the Rust build does not
# use target-cpu=native either) ...
python3 bench/baselines/run.py --cflags=-O3 --skip sympy,numpy --json "$out/baselines_O3.json"
# ... and our code with target-cpu=native (separate target directory).
CARGO_TARGET_DIR="$target/native" RUSTFLAGS="-C target-cpu=native" \
    cargo build --release -q -p cayley-models --bin cayley
for model in spacecraft wheels; do
    "$target/release/cayley" bench --model "$model" --json > "$out/cayley_bench_$model.json"
    "$target/native/release/cayley" bench --model "$model" --json \
        > "$out/cayley_bench_native_$model.json"
    cat "$out/cayley_bench_$model.json" "$out/cayley_bench_native_$model.json"
done
python3 bench/report.py --criterion "$target/criterion" --baselines "$out/baselines.json" \
    --svg "$out/scaling.svg"
