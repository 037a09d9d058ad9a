#!/usr/bin/env bash
# rbd-requantize as a user runs it: a float32 file and a dataset in, an int8
# file that verifies and rbd-export's report out; the range search lowers
# its own cost; int8 input and missing arguments are refused.
#   requantize_cli.sh BIN_DIR TESTS_BIN_DIR
set -u
BIN="$1"; TBIN="$2"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

"$TBIN/make_test_models" "$work" >/dev/null || fail "make_test_models"
"$BIN/rbd-datagen" --body prism --n 12 --steps 8 --out "$work/data" >/dev/null 2>&1 || fail "datagen"

out=$("$BIN/rbd-requantize" --model "$work/test.f32.rbdm" --data "$work/data" --out "$work/rq" \
  --calib-frames 16 --report-trajectories 3 2>&1) || fail "requantize: $out"
"$BIN/rbd-inspect" "$work/rq.int8.rbdm" | grep -q "valid rbd model, format version 2, int8" || fail "int8 file does not verify"
"$BIN/rbd-inspect" "$work/rq.int8.rbdm" | grep -q "notes: int8, requantised from test.f32.rbdm" || fail "notes"
python3 - "$work/rq.report.json" <<'P' || fail "report: $(cat "$work/rq.report.json")"
import json, sys
r = json.load(open(sys.argv[1]))
s = r["calibration"]["range_search"]
assert s["method"] == "output" and s["evaluations"] > 0, s
assert s["encoder_capped_chordal_sq"]["after"] <= s["encoder_capped_chordal_sq"]["before"], s
assert s["decoder_pixel_mse"]["after"] <= s["decoder_pixel_mse"]["before"], s
assert r["calibration"]["frames"] == 16, r["calibration"]
assert r["pixel_mse_x1e3"]["trajectories"] + r["pixel_mse_x1e3"]["refused_by_the_runtime"]["int8"] >= 1, r
assert r["int8_vs_f32_latent_attitude_deg"]["frames"] > 0, r
assert r["files"]["int8_bytes"] > 0 and "libtorch_vs_runtime_f32" not in r, r
n = r["attitude_noise"]["int8"]
assert n["stored"] and n["window"] == 9 and n["observed"] == 7, n  # 9 frames: 7 seen, 2 predicted
i = n["prediction_error_deg"].index(min(n["prediction_error_deg"]))
assert abs(n["measurement_sigma_deg"] - n["sigma_grid_deg"][i]) < 1e-4, n  # the grid's best
assert "f32" not in r["attitude_noise"], r["attitude_noise"]
P
"$BIN/rbd-inspect" "$work/rq.int8.rbdm" | grep -q "attitude noise (the filter's measurement): sigma" || fail "inspect shows no attitude noise"
"$BIN/rbd-inspect" "$work/test.f32.rbdm" | grep -q "attitude noise: none in the file" || fail "inspect: a file without noise"

# --rewrite-float: the float file again, with its own noise; its networks and J unchanged.
"$BIN/rbd-requantize" --model "$work/test.f32.rbdm" --data "$work/data" --out "$work/rewritten" --calib-frames 16 \
  --report-trajectories 3 --range-search none --rewrite-float >/dev/null 2>&1 || fail "requantize --rewrite-float"
"$BIN/rbd-inspect" "$work/rewritten.f32.rbdm" | grep -q "attitude noise (the filter's measurement)" || fail "rewritten float file has no noise"
summary='import json,sys; j=json.load(sys.stdin); print(j["encoder"], j["decoder"], j["principal_moments_normalised"], j["dt"])'
[ "$("$BIN/rbd-inspect" --json "$work/rewritten.f32.rbdm" | python3 -c "$summary")" = \
  "$("$BIN/rbd-inspect" --json "$work/test.f32.rbdm" | python3 -c "$summary")" ] || fail "rewritten float file: other networks or J"
python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); assert r["attitude_noise"]["f32"]["stored"] and r["files"]["f32"].endswith("rewritten.f32.rbdm"), r["files"]' \
  "$work/rewritten.report.json" || fail "report of --rewrite-float"

# Without the search: the same report format, no search figures.
"$BIN/rbd-requantize" --model "$work/test.f32.rbdm" --data "$work/data" --out "$work/plain" --calib-frames 16 \
  --report-trajectories 3 --range-search none >/dev/null 2>&1 || fail "requantize --range-search none"
python3 -c 'import json,sys; s=json.load(open(sys.argv[1]))["calibration"]["range_search"]; assert s == {"method": "none"}, s' \
  "$work/plain.report.json" || fail "report without the search"

# --float-report carries the earlier report's LibTorch check and run path
# over, and refuses the report of another float file.
n=$(stat -c %s "$work/test.f32.rbdm")
echo "{\"files\": {\"f32_bytes\": $n}, \"run\": \"runs/source\", \"libtorch_vs_runtime_f32\": {\"max_abs_R_entry_difference\": 1e-6}}" > "$work/earlier.json"
"$BIN/rbd-requantize" --model "$work/test.f32.rbdm" --data "$work/data" --out "$work/carried" --calib-frames 16 \
  --report-trajectories 3 --range-search none --float-report "$work/earlier.json" >/dev/null 2>&1 || fail "--float-report"
python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); assert r["run"] == "runs/source" and r["libtorch_vs_runtime_f32"]["max_abs_R_entry_difference"] == 1e-6, r' \
  "$work/carried.report.json" || fail "carried fields"
echo "{\"files\": {\"f32_bytes\": $((n + 4))}, \"libtorch_vs_runtime_f32\": {}}" > "$work/other.json"
out=$("$BIN/rbd-requantize" --model "$work/test.f32.rbdm" --data "$work/data" --out "$work/x" --float-report "$work/other.json" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "another float file" || fail "another file's report: rc=$rc: $out"

# An int8 file is refused with the reason; so are missing arguments.
out=$("$BIN/rbd-requantize" --model "$work/test.int8.rbdm" --data "$work/data" --out "$work/x" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "not float32" || fail "int8 input: rc=$rc: $out"
head -c 5000 "$work/test.f32.rbdm" > "$work/cut.f32.rbdm"
out=$("$BIN/rbd-requantize" --model "$work/cut.f32.rbdm" --data "$work/data" --out "$work/x" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "does not verify" || fail "truncated float file: rc=$rc: $out"
out=$("$BIN/rbd-requantize" --model "$work/test.f32.rbdm" --out "$work/x" 2>&1); rc=$?
[ $rc -ne 0 ] && echo "$out" | grep -q -- "--data" || fail "missing --data: rc=$rc: $out"
[ ! -e "$work/x.int8.rbdm" ] || fail "a refused run wrote a file"
echo "rbd-requantize: ok"
