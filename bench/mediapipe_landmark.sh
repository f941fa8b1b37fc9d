#!/usr/bin/env bash
# Times Kinogram's integer landmark engine (one 256x256 inference of the
# vendored BlazePose lite model) against MediaPipe's own runtime
# (mediapipe==0.10.21 solutions.pose, model_complexity=0, tracking mode) on
# the same frame, one core each (taskset), in interleaved rounds; prints the
# median of the per-round medians and the ratio ours / MediaPipe.
#
# The mediapipe wheel ships only the full model and would download the lite
# one at run time, so the script copies models/pose_landmark_lite.tflite
# into the wheel's mediapipe/modules/pose_landmark/ folder first.
#
# usage: bench/mediapipe_landmark.sh [N_PER_ROUND=50] [ROUNDS=5]
# env:   LM_FRAME (default ../shared/data/real/jumping_jacks_a/frames/000040.jpg),
#        LM_VENV (default target/mp-venv), LM_CORE (default 1),
#        LM_BASE (optional: another build of the landmark_time example, e.g.
#          main's, timed in the same rounds for a before/after ratio),
#        LM_CRITERION=1 (then also run the `landmark` criterion bench, with
#          its per-operator profile, on the same core after the rounds)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
N=${1:-50}
ROUNDS=${2:-5}
FRAME=${LM_FRAME:-$ROOT/../shared/data/real/jumping_jacks_a/frames/000040.jpg}
VENV=${LM_VENV:-$ROOT/target/mp-venv}
CORE=${LM_CORE:-1}

if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import mediapipe" 2>/dev/null; then
    echo "creating venv $VENV (mediapipe==0.10.21)" >&2
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install -q mediapipe==0.10.21
fi
PY="$VENV/bin/python"
MODS=$("$PY" -c 'import mediapipe, os; print(os.path.join(os.path.dirname(mediapipe.__file__), "modules", "pose_landmark"))')
cp "$ROOT/models/pose_landmark_lite.tflite" "$MODS/pose_landmark_lite.tflite"

cd "$ROOT"
cargo build --release -q -p kinogram-sim --example landmark_time
OURS=./target/release/examples/landmark_time

echo "# $("$PY" -c 'import mediapipe; print("mediapipe", mediapipe.__version__)'), frame $FRAME"
echo "# N=$N per round, $ROUNDS rounds, core $CORE, loadavg $(cut -d' ' -f1-3 /proc/loadavg)"
ours=()
theirs=()
base=()
for r in $(seq 1 "$ROUNDS"); do
    o=$(taskset -c "$CORE" "$OURS" "$FRAME" "$N" 2>/dev/null | awk '/^median_ms:/ {print $2}')
    m=$(taskset -c "$CORE" "$PY" "$ROOT/bench/mediapipe_landmark.py" "$FRAME" "$N" 2>/dev/null | awk '/^median_ms:/ {print $2}')
    b=""
    if [ -n "${LM_BASE:-}" ]; then
        b=$(taskset -c "$CORE" "$LM_BASE" "$FRAME" "$N" 2>/dev/null | awk '/^median_ms:/ {print $2}')
        base+=("$b")
        b=", base $b ms"
    fi
    echo "round $r: kinogram $o ms, mediapipe lite $m ms$b"
    ours+=("$o")
    theirs+=("$m")
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR%2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
mo=$(median "${ours[@]}")
mm=$(median "${theirs[@]}")
echo "# loadavg after $(cut -d' ' -f1-3 /proc/loadavg)"
echo "kinogram median_ms: $mo"
echo "mediapipe-lite median_ms: $mm"
awk -v o="$mo" -v m="$mm" 'BEGIN {printf "ratio kinogram/mediapipe: %.2f\n", o / m}'
if [ -n "${LM_BASE:-}" ]; then
    mb=$(median "${base[@]}")
    echo "base median_ms: $mb"
    awk -v b="$mb" -v m="$mm" -v o="$mo" 'BEGIN {printf "ratio base/mediapipe: %.2f, speed-up base/kinogram: %.2f\n", b / m, b / o}'
fi
if [ "${LM_CRITERION:-0}" = 1 ]; then
    taskset -c "$CORE" cargo bench -q -p kinogram --bench landmark -- landmark_lite_inference 2>&1 |
        grep -E '^#|time:|landmark_lite'
fi
