#!/usr/bin/env bash
# Boundary F1 of the streamline segmentation (§2.1) on synthetic clips of
# every exercise (default options, and --noise 4 --shake 2) and on the shared
# real clips, next to the even-spacing chance level.
# Usage: bench/segmentation.sh [SEED]   (synthetic clips of seed SEED, default 0;
# the calibration uses seeds 1 and 2)
set -euo pipefail
seed=${1:-0}
cd "$(dirname "$0")/.."
cargo build -q --release -p kinogram-sim
sim=target/release/kinogram-sim
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
f1() { "$sim" eval "$1" "$2" | python3 bench/eval_row.py; }
printf '%-34s %8s %8s %8s %8s %5s %5s %6s\n' clip F1@0.1s chance F1@0.3s chance pred true PCK
for opts in "" "--noise 4 --shake 2"; do
  for ex in arm-raise bicep-curl squat jumping-jack knee-raise side-bend; do
    "$sim" synth --exercise "$ex" $opts --seed "$seed" --out "$tmp/c.y4m" --truth "$tmp/t.json"
    "$sim" run "$tmp/c.y4m" --out "$tmp/o" >/dev/null 2>&1
    printf '%-34s %8s %8s %8s %8s %5s %5s %6s\n' "$ex ${opts}" $(f1 "$tmp/o/report.json" "$tmp/t.json")
  done
done
real=../shared/data/real
if [ -d "$real" ]; then
  for c in bicep_curl davis_dance-twirl jhmdb_catch_goalkeeping jumping_jacks_a taiji_hybrik; do
    fps=$(python3 -c "import json;print(json.load(open('$real/$c/frames.json'))['fps'])")
    "$sim" run "$real/$c/frames" --fps "$fps" --out "$tmp/r" >/dev/null 2>&1
    printf '%-34s %8s %8s %8s %8s %5s %5s %6s\n' "$c" $(f1 "$tmp/r/report.json" "$real/$c/truth.json")
  done
fi
