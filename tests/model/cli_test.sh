#!/usr/bin/env bash
# rbd-inspect and rbd-predict as users run them, on the synthetic test models:
#   cli_test.sh BIN_DIR TESTS_BIN_DIR SCHEMA
set -u
BIN="$1"; TBIN="$2"; SCHEMA="$3"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

"$TBIN/make_test_models" "$work" >/dev/null || fail "make_test_models"
for m in test.f32.rbdm test.int8.rbdm; do
  out=$("$BIN/rbd-inspect" "$work/$m") || fail "inspect $m: $out"
  echo "$out" | grep -q "valid rbd model" || fail "inspect $m: $out"
  echo "$out" | grep -q "arena:" || fail "inspect $m prints no arena"
  "$BIN/rbd-inspect" --json "$work/$m" | grep -q '"arena_bytes"' || fail "inspect --json $m"
  # flatc decodes every exported model with the schema.
  flatc --json --strict-json --raw-binary -o "$work/json" "$SCHEMA" -- "$work/$m" || fail "flatc --json $m"
  grep -q '"format_version": 1' "$work/json/${m%.rbdm}.json" || fail "flatc output of $m"
done
# A broken file: non-zero exit and the reason.
head -c 1000 "$work/test.f32.rbdm" > "$work/cut.rbdm"
out=$("$BIN/rbd-inspect" "$work/cut.rbdm" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "model_malformed" || fail "truncated file: rc=$rc: $out"
printf 'XXXXXXXXXXXXXXXX' > "$work/junk.rbdm"
out=$("$BIN/rbd-inspect" "$work/junk.rbdm" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "model_identifier" || fail "wrong identifier: rc=$rc: $out"

# predict from PNG frames; --dump is deterministic.
"$BIN/rbd-predict" --model "$work/test.int8.rbdm" --frames "$work/frame0.png" "$work/frame1.png" --steps 5 \
  --out "$work/pred" >/dev/null || fail "predict --frames"
for f in states.jsonl strip.png summary.json; do [ -s "$work/pred/$f" ] || fail "predict wrote no $f"; done
[ "$(wc -l < "$work/pred/states.jsonl")" -eq 7 ] || fail "states.jsonl should hold t = 0..6"
a=$("$BIN/rbd-predict" --model "$work/test.f32.rbdm" --frames "$work/frame0.png" "$work/frame1.png" --steps 3 --dump)
b=$("$BIN/rbd-predict" --model "$work/test.f32.rbdm" --frames "$work/frame0.png" "$work/frame1.png" --steps 3 --dump)
[ "$a" = "$b" ] || fail "--dump differs between runs"
echo "$a" | grep -q "^state 4 " && echo "$a" | grep -q "^image 4 " || fail "--dump lacks states or images"
# predict on a dataset trajectory reports the pixel error.
"$BIN/rbd-datagen" --body prism --n 2 --steps 10 --out "$work/ds" >/dev/null 2>&1 || fail "datagen"
out=$("$BIN/rbd-predict" --model "$work/test.f32.rbdm" --dataset "$work/ds" --traj 1 --steps 8) || fail "predict --dataset: $out"
echo "$out" | grep -q "pixel MSE" || fail "no pixel MSE: $out"
out=$("$BIN/rbd-predict" --model "$work/test.f32.rbdm" --dataset "$work/ds" --traj 5 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "outside" || fail "bad --traj: rc=$rc: $out"
echo "inspect/predict CLI checks passed"
