#!/usr/bin/env bash
# Times Kinogram's optical flow against OpenCV DIS (FAST and ULTRAFAST) on the
# same 320x240 pair, one core each (taskset + single-threaded OpenCV), in
# interleaved rounds, and prints the median of the per-round medians and the
# ratio. The machine is shared: the rounds interleave so load hits both.
#
# usage: bench/flow_vs_opencv.sh [N_PER_ROUND=300] [ROUNDS=5]
# env:   FLOW_DATA (default ../shared/data/flow), FLOW_PAIR (translate_small),
#        FLOW_VENV (default target/flow-venv), FLOW_CORE (default 1)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
N=${1:-300}
ROUNDS=${2:-5}
DATA=${FLOW_DATA:-$ROOT/../shared/data/flow}
PAIR=${FLOW_PAIR:-translate_small}
VENV=${FLOW_VENV:-$ROOT/target/flow-venv}
CORE=${FLOW_CORE:-1}
A="$DATA/${PAIR}_a.png"
B="$DATA/${PAIR}_b.png"

if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import cv2, numpy" 2>/dev/null; then
    echo "creating venv $VENV (opencv-python-headless, numpy)" >&2
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install -q opencv-python-headless numpy
fi
PY="$VENV/bin/python"

cd "$ROOT"
cargo build --release -q -p kinogram-sim --bins --examples 2>/dev/null \
    || cargo build --release -q -p kinogram-sim
# The CLI subcommand once it is wired; the example before that.
if ./target/release/kinogram-sim flow --help >/dev/null 2>&1; then
    OURS=(./target/release/kinogram-sim flow)
else
    OURS=(./target/release/examples/flow)
fi

echo "# $("$PY" -c 'import cv2, numpy; print("opencv", cv2.__version__, "numpy", numpy.__version__)')"
echo "# pair $PAIR ($A), N=$N per round, $ROUNDS rounds, core $CORE, loadavg $(cut -d' ' -f1-3 /proc/loadavg)"
echo "# ours: ${OURS[*]} A B --bench $N"
ours=()
fast=()
ufast=()
for r in $(seq 1 "$ROUNDS"); do
    o=$(taskset -c "$CORE" "${OURS[@]}" "$A" "$B" --bench "$N" | awk '/^median_ms:/ {print $2}')
    cv=$(taskset -c "$CORE" "$PY" "$ROOT/bench/flow_opencv.py" "$A" "$B" "$N" FAST ULTRAFAST)
    f=$(echo "$cv" | awk '/^DIS_FAST / {print $3}')
    u=$(echo "$cv" | awk '/^DIS_ULTRAFAST / {print $3}')
    echo "round $r: kinogram $o ms, DIS-FAST $f ms, DIS-ULTRAFAST $u ms"
    ours+=("$o")
    fast+=("$f")
    ufast+=("$u")
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR%2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
mo=$(median "${ours[@]}")
mf=$(median "${fast[@]}")
mu=$(median "${ufast[@]}")
echo "# loadavg after $(cut -d' ' -f1-3 /proc/loadavg)"
echo "kinogram median_ms: $mo"
echo "DIS-FAST median_ms: $mf"
echo "DIS-ULTRAFAST median_ms: $mu"
awk -v o="$mo" -v f="$mf" -v u="$mu" 'BEGIN {printf "ratio kinogram/DIS-FAST: %.3f  kinogram/DIS-ULTRAFAST: %.3f\n", o/f, o/u}'
