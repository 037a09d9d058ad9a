#!/usr/bin/env bash
# Training throughput of one data-parallel group against one process with the
# same global batch, one after the other on the same machine and data:
#   2 ranks x 1 thread (c10d Gloo over loopback), --batch B/2 per rank
#   1 rank  x 2 threads, --batch B
#
#   bench/scale_out_throughput.sh [--data DIR] [--minutes M] [--batch B] [--order 1x2-first|2x1-first]
#
# Defaults: --data data/prism, --minutes 1.5, --batch 32 (global), model so3.
# Each run stops by --max-minutes; the figure is rbd-train's own windows/s
# (windows of the whole group per second of training).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DATA="$ROOT/data/prism" MINUTES=1.5 BATCH=32 ORDER=1x2-first
while [ $# -gt 0 ]; do
  case "$1" in
    --data) DATA="$2"; shift 2 ;;
    --minutes) MINUTES="$2"; shift 2 ;;
    --batch) BATCH="$2"; shift 2 ;;
    --order) ORDER="$2"; shift 2 ;;
    -h|--help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "scale_out_throughput: unknown option '$1' (try --help)" >&2; exit 2 ;;
  esac
done
[ -f "$DATA/meta.json" ] || { echo "scale_out_throughput: no dataset in $DATA (./rbd datagen --body prism --out data)" >&2; exit 2; }
[ $((BATCH % 2)) -eq 0 ] || { echo "scale_out_throughput: --batch must be even" >&2; exit 2; }
BIN="$ROOT/build/host-release/bin/rbd-train"
[ -x "$BIN" ] || { echo "scale_out_throughput: build first (./rbd build)" >&2; exit 2; }
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
rate() { grep 'windows/s (' "$1" | tail -1 | sed -E 's/.*rbd-train: ([0-9.]+) windows\/s.*/\1/'; }
one_by_two() {
  "$BIN" --data "$DATA" --model so3 --out "$WORK/1x2" --batch "$BATCH" --threads 2 --max-minutes "$MINUTES" \
    --quiet > "$WORK/1x2.log" 2>&1
  rate "$WORK/1x2.log"
}
two_by_one() {
  local port
  port=$(( 20000 + RANDOM % 20000 ))
  local common=(--data "$DATA" --model so3 --out "$WORK/2x1" --batch $((BATCH / 2)) --threads 1
                --max-minutes "$MINUTES" --quiet --world-size 2 --master "127.0.0.1:$port")
  "$BIN" "${common[@]}" --rank 0 > "$WORK/2x1-0.log" 2>&1 &
  local p0=$!
  "$BIN" "${common[@]}" --rank 1 > "$WORK/2x1-1.log" 2>&1
  wait "$p0"
  rate "$WORK/2x1-0.log"
}
echo "scale_out_throughput: $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), global batch $BATCH, $MINUTES min each"
if [ "$ORDER" = 2x1-first ]; then b=$(two_by_one); a=$(one_by_two); else a=$(one_by_two); b=$(two_by_one); fi
echo "1 rank  x 2 threads, batch $BATCH:          $a windows/s"
echo "2 ranks x 1 thread,  batch $((BATCH / 2)) per rank: $b windows/s"
awk -v a="$a" -v b="$b" 'BEGIN { printf "ratio (2 ranks / 1 rank): %.2f\n", b / a }'
