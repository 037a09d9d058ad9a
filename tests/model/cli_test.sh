#!/usr/bin/env bash
# rbd-inspect, rbd-predict, rbd-score and rbd-relabel as users run them, on the synthetic test models:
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
  grep -q '"format_version": 2' "$work/json/${m%.rbdm}.json" || fail "flatc output of $m"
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

# rbd-score: its pixel MSE is the mean over trajectories of what rbd-predict
# reports for each, over the same frames 2 .. horizon + 1.
for t in 0 1; do
  "$BIN/rbd-predict" --model "$work/test.int8.rbdm" --dataset "$work/ds" --traj $t --steps 8 --out "$work/p$t" >/dev/null \
    || fail "predict traj $t"
done
mse_of() { sed -n 's/.*"pixel_mse_x1e3": \([-0-9.eE+]*\).*/\1/p' "$1"; }
m0=$(mse_of "$work/p0/summary.json"); m1=$(mse_of "$work/p1/summary.json")
"$BIN/rbd-score" --model "$work/test.int8.rbdm" --dataset "$work/ds" --horizon 8 --json "$work/score.json" \
  --strip "$work/strip/s.png" --strip-traj 1 >/dev/null || fail "score"
[ -s "$work/strip/s.png" ] || fail "score --strip wrote nothing"
mean=$(tr -d ' \n' < "$work/score.json" | sed -n 's/.*"pixel_mse_x1e3":{"mean":\([-0-9.eE+]*\).*/\1/p')
awk -v a="$m0" -v b="$m1" -v m="$mean" 'BEGIN { d = (a + b) / 2 - m; exit !(m > 0 && d < 1e-9 * m && d > -1e-9 * m) }' \
  || fail "score mean $mean is not the mean of predict's $m0 and $m1"
grep -q '"predicted_mean"' "$work/score.json" || fail "score --json has no attitude error"
# Per trajectory: one entry per scored trajectory, each with one encoder error per observed frame,
# and the mean of the trajectories' predicted means is the overall mean (every trajectory has
# the same horizon).
python3 - "$work/score.json" <<'PY' || fail "score --json per_trajectory does not match its totals"
import json, sys
d = json.load(open(sys.argv[1]))
a = d["attitude_error_deg"]
per = a["per_trajectory"]
assert len(per) == d["trajectories"], (len(per), d["trajectories"])
assert all(len(t["encoder"]) == d["observed_frames"] for t in per)
mean = sum(t["predicted_mean"] for t in per) / len(per)
assert abs(mean - a["predicted_mean"]) <= 1e-9 * max(1.0, abs(mean)), (mean, a["predicted_mean"])
means = sorted(t["predicted_mean"] for t in per)
assert a["predicted_trajectory_median"] == means[len(means) // 2]
PY
# A split file picks the trajectories: {"test": [1]} scores trajectory 1 alone.
echo '{"test": [1]}' > "$work/split.json"
"$BIN/rbd-score" --model "$work/test.int8.rbdm" --dataset "$work/ds" --horizon 8 --split-file "$work/split.json" \
  --json "$work/score1.json" >/dev/null || fail "score --split-file"
mean1=$(tr -d ' \n' < "$work/score1.json" | sed -n 's/.*"pixel_mse_x1e3":{"mean":\([-0-9.eE+]*\).*/\1/p')
awk -v b="$m1" -v m="$mean1" 'BEGIN { d = b - m; exit !(d < 1e-9 * m && d > -1e-9 * m) }' \
  || fail "score of split [1] is $mean1, predict says $m1"
out=$("$BIN/rbd-score" --model "$work/test.int8.rbdm" --dataset "$work/ds" --horizon 30 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "needs 32" || fail "too long a horizon: rc=$rc: $out"
# --observe N fits the state to frames 0 .. N-1 and scores frames N .. N+horizon-1.
"$BIN/rbd-score" --model "$work/test.int8.rbdm" --dataset "$work/ds" --horizon 6 --observe 5 --json "$work/score5.json" \
  >/dev/null || fail "score --observe 5"
tr -d ' \n' < "$work/score5.json" | grep -q '"observed_frames":5' || fail "score --observe 5: no observed_frames 5"
hold_of() { tr -d ' \n' < "$1" | sed -n 's/.*"hold_last_seen_pixel_mse_x1e3":{"mean":\([-0-9.eE+]*\).*/\1/p'; }
"$BIN/rbd-score" --model "$work/test.int8.rbdm" --dataset "$work/ds" --horizon 6 --json "$work/score2.json" >/dev/null \
  || fail "score --horizon 6"
[ -n "$(hold_of "$work/score5.json")" ] && [ "$(hold_of "$work/score5.json")" != "$(hold_of "$work/score2.json")" ] \
  || fail "score --observe 5 holds the same frame as --observe 2"
out=$("$BIN/rbd-score" --model "$work/test.int8.rbdm" --dataset "$work/ds" --horizon 8 --observe 1 2>&1); rc=$?
[ $rc -ne 0 ] || fail "--observe 1 accepted: $out"
# --estimator filter: acquired by the fit of the whole window it is the fit,
# to the bit; over more frames it tracks, and reports the rate error.
"$BIN/rbd-score" --model "$work/test.int8.rbdm" --dataset "$work/ds" --horizon 6 --observe 5 --estimator filter \
  --acquire-frames 5 --json "$work/filter5.json" >/dev/null || fail "score --estimator filter --observe 5"
score_mse() { tr -d ' \n' < "$1" | sed -n 's/.*"pixel_mse_x1e3":{"mean":\([-0-9.eE+]*\).*/\1/p'; }
[ -n "$(score_mse "$work/filter5.json")" ] && [ "$(score_mse "$work/filter5.json")" = "$(score_mse "$work/score5.json")" ] \
  || fail "the filter acquired over the whole window differs from the fit"
"$BIN/rbd-score" --model "$work/test.int8.rbdm" --dataset "$work/ds" --horizon 3 --observe 8 --estimator filter \
  --acquire-frames 3 --drop-every 4 --json "$work/filter8.json" >/dev/null || fail "score --estimator filter --observe 8"
python3 - "$work/filter8.json" <<'PY' || fail "score --estimator filter: json"
import json, sys
d = json.load(open(sys.argv[1]))
assert d["estimator"] == "filter" and d["filter"]["drop_every"] == 4 and d["filter"]["acquire_frames"] == 3, d.get("filter")
assert d["rate_error"]["at_frame"] == 7 and d["rate_error"]["relative_mean"] >= 0.0
PY
# --image-noise: 0 is no noise; a level is seeded (two runs agree) and moves
# the encodings; the held frame (the clean truth) does not move.
"$BIN/rbd-score" --model "$work/test.int8.rbdm" --dataset "$work/ds" --horizon 6 --observe 5 --image-noise 0 \
  --json "$work/noise0.json" >/dev/null || fail "score --image-noise 0"
[ "$(score_mse "$work/noise0.json")" = "$(score_mse "$work/score5.json")" ] || fail "--image-noise 0 changes the scores"
for run in a b; do
  "$BIN/rbd-score" --model "$work/test.int8.rbdm" --dataset "$work/ds" --horizon 6 --observe 5 --image-noise 20 \
    --json "$work/noise20$run.json" >/dev/null || fail "score --image-noise 20"
done
cmp -s "$work/noise20a.json" "$work/noise20b.json" || fail "--image-noise is not reproducible"
python3 - "$work/noise20a.json" "$work/score5.json" <<'PY' || fail "score --image-noise: json"
import json, sys
n, c = (json.load(open(p)) for p in sys.argv[1:3])
assert n["image_noise"] == 20 and c["image_noise"] == 0, (n["image_noise"], c["image_noise"])
assert n["attitude_error_deg"]["per_trajectory"] != c["attitude_error_deg"]["per_trajectory"], "noise moved no encoding"
assert n["hold_last_seen_pixel_mse_x1e3"] == c["hold_last_seen_pixel_mse_x1e3"], "the held clean frame moved"
PY
for bad in "--observe 2 --estimator filter" "--observe 5 --drop-every 3" "--observe 5 --estimator filter --acquire-frames 6" "--image-noise -1"; do
  out=$("$BIN/rbd-score" --model "$work/test.int8.rbdm" --dataset "$work/ds" --horizon 3 $bad 2>&1); rc=$?
  [ $rc -ne 0 ] || fail "score $bad accepted: $out"
done
echo '{"test": [7]}' > "$work/bad_split.json"
out=$("$BIN/rbd-score" --model "$work/test.int8.rbdm" --dataset "$work/ds" --horizon 8 --split-file "$work/bad_split.json" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "outside" || fail "split outside the dataset: rc=$rc: $out"

# rbd-relabel: one fitted attitude per frame in rbd-chart's format, the same
# bytes at any thread count, the truth opened only with --score.
"$BIN/rbd-relabel" --model "$work/test.f32.rbdm" --dataset "$work/ds" --out "$work/rl1" --threads 1 >/dev/null 2>&1 \
  || fail "relabel"
head -c 128 "$work/rl1/chart.npy" | grep -q "'descr': '<f8'.*'shape': (2, 11, 4)" || fail "relabel: chart.npy is not float64 (2, 11, 4)"
"$BIN/rbd-relabel" --model "$work/test.f32.rbdm" --dataset "$work/ds" --out "$work/rl2" --threads 2 --window 5 --hop 3 \
  >/dev/null 2>&1 || fail "relabel --threads 2 --window 5"
"$BIN/rbd-relabel" --model "$work/test.f32.rbdm" --dataset "$work/ds" --out "$work/rl3" --threads 1 --window 5 --hop 3 \
  >/dev/null 2>&1 || fail "relabel --window 5"
cmp -s "$work/rl2/chart.npy" "$work/rl3/chart.npy" || fail "relabel: the chart depends on --threads"
! cmp -s "$work/rl1/chart.npy" "$work/rl3/chart.npy" || fail "relabel: --window changes nothing"
grep -q '"score"' "$work/rl1/chart.json" && fail "relabel: a score without --score"
rm "$work/ds/quat.npy.bak" 2>/dev/null; mv "$work/ds/quat.npy" "$work/ds/quat.npy.bak"
"$BIN/rbd-relabel" --model "$work/test.f32.rbdm" --dataset "$work/ds" --out "$work/rl4" >/dev/null 2>&1 \
  || fail "relabel reads the truth without --score"
cmp -s "$work/rl1/chart.npy" "$work/rl4/chart.npy" || fail "relabel: the chart depends on the truth"
out=$("$BIN/rbd-relabel" --model "$work/test.f32.rbdm" --dataset "$work/ds" --out "$work/rl5" --score 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "quat.npy" || fail "relabel --score without quat.npy: rc=$rc: $out"
mv "$work/ds/quat.npy.bak" "$work/ds/quat.npy"
"$BIN/rbd-relabel" --model "$work/test.f32.rbdm" --dataset "$work/ds" --out "$work/rl6" --score >/dev/null 2>&1 \
  || fail "relabel --score"
tr -d ' \n' < "$work/rl6/chart.json" | grep -q '"fitted":{"mean_deg"' || fail "relabel --score: no fitted score"
out=$("$BIN/rbd-relabel" --model "$work/test.f32.rbdm" --dataset "$work/ds" --out "$work/rl7" --window 12 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "fewer than --window" || fail "relabel --window 12 on 11 frames: rc=$rc: $out"
echo "inspect/predict/score/relabel CLI checks passed"
