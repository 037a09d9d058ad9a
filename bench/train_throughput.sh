#!/usr/bin/env bash
# Training throughput of rbd-train (windows per second) at this checkout and
# at an earlier revision, one after the other on the same machine and data.
#
#   bench/train_throughput.sh [--base REV] [--data DIR] [--minutes M] [--batch B] [--threads N]
#
# Defaults: --base 7dfaf2f (the trainer before the throughput work),
# --data data/prism (./rbd datagen --body prism --out data first), --minutes 1.5,
# --batch 32, --threads 2, model so3. The base revision is built in a
# temporary worktree (build type Release, LibTorch on; only rbd-train). Each
# run stops by --max-minutes; the figure is rbd-train's own windows/s.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BASE=7dfaf2f DATA="$ROOT/data/prism" MINUTES=1.5 BATCH=32 THREADS=2
while [ $# -gt 0 ]; do
  case "$1" in
    --base) BASE="$2"; shift 2 ;;
    --data) DATA="$2"; shift 2 ;;
    --minutes) MINUTES="$2"; shift 2 ;;
    --batch) BATCH="$2"; shift 2 ;;
    --threads) THREADS="$2"; shift 2 ;;
    -h|--help) sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "train_throughput: unknown option '$1' (try --help)" >&2; exit 2 ;;
  esac
done
[ -f "$DATA/meta.json" ] || { echo "train_throughput: no dataset in $DATA (./rbd datagen --body prism --out data)" >&2; exit 2; }
NOW_BIN="$ROOT/build/host-release/bin/rbd-train"
[ -x "$NOW_BIN" ] || { echo "train_throughput: build first (./rbd build)" >&2; exit 2; }

WORK="$(mktemp -d)"
trap 'git -C "$ROOT" worktree remove --force "$WORK/base" >/dev/null 2>&1 || true; rm -rf "$WORK"' EXIT
echo "train_throughput: building rbd-train at $BASE in a temporary worktree"
git -C "$ROOT" worktree add --detach "$WORK/base" "$BASE" >/dev/null 2>&1
cmake -S "$WORK/base" -B "$WORK/base/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DRBD_WITH_TORCH=ON \
  -DRBD_BUILD_TESTS=OFF >/dev/null
cmake --build "$WORK/base/build" --target rbd-train >/dev/null
BASE_BIN="$WORK/base/build/bin/rbd-train"

run() {  # $1 label, $2 binary
  local out="$WORK/run-$1"
  local line
  line=$("$2" --data "$DATA" --model so3 --out "$out" --batch "$BATCH" --threads "$THREADS" \
           --max-minutes "$MINUTES" --quiet 2>&1 | grep 'windows/s (' | tail -1)
  echo "$line" | sed -E 's/.*rbd-train: ([0-9.]+) windows\/s.*/\1/'
}
echo "train_throughput: $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), batch $BATCH, $THREADS threads, $MINUTES min each"
b=$(run base "$BASE_BIN")
n=$(run now "$NOW_BIN")
echo "base ($BASE):        $b windows/s"
echo "now ($(git -C "$ROOT" rev-parse --short HEAD)):  $n windows/s"
awk -v b="$b" -v n="$n" 'BEGIN { printf "speed-up:            %.2fx\n", n / b }'
