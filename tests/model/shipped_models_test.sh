#!/usr/bin/env bash
# Every shipped model (models/README.md) exists, verifies in the runtime's
# loader and has its quantisation report:  shipped_models_test.sh BIN_DIR MODELS_DIR
set -u
BIN="$1"; MODELS="$2"
fail() { echo "FAIL: $*"; exit 1; }
n=0
for b in cube prism cube-nonuniform prism-nonuniform calipso cloudsat; do
  for k in f32 int8; do
    m="$MODELS/$b.$k.rbdm"
    [ -f "$m" ] || fail "missing $m"
    out=$("$BIN/rbd-inspect" "$m") || fail "inspect $m: $out"
    echo "$out" | grep -q "valid rbd model" || fail "inspect $m: $out"
    n=$((n + 1))
  done
  grep -q '"int8_over_f32"' "$MODELS/$b.report.json" || fail "no quantisation report for $b"
done
[ "$n" -eq 12 ] || fail "expected 12 models, checked $n"
echo "12 shipped models verified"
