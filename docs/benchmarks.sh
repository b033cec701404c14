#!/usr/bin/env bash
# Regenerates every figure of docs/BENCHMARKS.md's comparison sections in one command:
#
#   docs/benchmarks.sh [OUT]        (default OUT: bench/docs, git-ignored)
#
# 1. builds the workspace (release) and generates the box field (64 boxes on a floor);
# 2. the box-field light sweep: 1..1024 lights (×4 steps), 640 × 360, every technique;
# 3. the bundled scenes' light sweep: 1, 16, 64 lights, 320 × 180;
# 4. what accuracy costs: --accuracy at 64 lights, 320 × 180, on the box field and the bundled
#    scenes (every precision setting and BC against uncompressed textures, plus the cooker's
#    texture quality levels);
# 5. the load table (`player load`): cold-cook phases, load steps and peak memory;
# 6. copies the PNG charts into docs/bench/ (what BENCHMARKS.md shows).
#
# About 15 minutes on the 2-core development machine (lavapipe); the CSV and JSON files stay
# in OUT. Run it on a quiet machine: the ratios between techniques hold under load, the
# absolute times do not.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-bench/docs}"
mkdir -p "$OUT"
cargo build --release --workspace --examples
P=target/release/player
target/release/examples/gen_boxfield "$OUT/boxfield.dae" 8
common=(--cache "$OUT/cache")
"$P" bench "$OUT/boxfield.dae" --lights 1..1024:x4 --size 640x360 --frames 5 --out "$OUT/boxfield" "${common[@]}" | tee "$OUT/boxfield.txt"
"$P" bench assets --lights 1,16,64 --size 320x180 --frames 5 --out "$OUT/assets" "${common[@]}" | tee "$OUT/assets.txt"
"$P" bench "$OUT/boxfield.dae" assets --lights 64 --size 320x180 --frames 5 --accuracy --out "$OUT/accuracy" "${common[@]}" | tee "$OUT/accuracy.txt"
"$P" load assets "$OUT/boxfield.dae" --size 640x360 --out "$OUT/load" | tee "$OUT/load.txt"
mkdir -p docs/bench
rm -f docs/bench/*.png
cp "$OUT"/boxfield/*.png "$OUT"/assets/*.png docs/bench/
# The accuracy run's own frame-time charts (one light count) would overwrite the sweeps'.
cp "$OUT"/accuracy/accuracy_*.png "$OUT"/accuracy/texture_quality_*.png docs/bench/
echo "charts copied into docs/bench/; tables in $OUT/*.txt"
