#!/usr/bin/env bash
# rbd-plot as docs/RESULTS.md uses it:  plot_cli_test.sh RBD_PLOT
set -u
PLOT="$1"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
printf 't,pixel_mse_x1e3_mean,pixel_mse_x1e3_std\n2,1.0,0.5\n3,2.0,0.5\n4,4.0,1.0\n' > "$work/a.csv"
printf 't,pixel_mse_x1e3_mean,pixel_mse_x1e3_std\n2,3.0,0.1\n3,nan,0.1\n4,3.5,0.2\n' > "$work/b.csv"
printf 't,pixel_mse_x1e3_mean,pixel_mse_x1e3_std\n2,3.0,0.1\n3,3.0,0.1\n' > "$work/short.csv"
"$PLOT" --out "$work/f.png" --title test --band-column pixel_mse_x1e3_std "A=$work/a.csv" "B b=$work/b.csv" \
  >/dev/null || fail "two curves"
[ "$(head -c 8 "$work/f.png" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] || fail "not a PNG"
out=$("$PLOT" --out "$work/g.png" "A=$work/a.csv" "S=$work/short.csv" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "other frames" || fail "frames differ: rc=$rc: $out"
out=$("$PLOT" --out "$work/g.png" --column nope "A=$work/a.csv" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "no column" || fail "missing column: rc=$rc: $out"
out=$("$PLOT" --out "$work/g.png" "$work/a.csv" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "LABEL=CSV" || fail "no label: rc=$rc: $out"
[ ! -e "$work/g.png" ] || fail "a failed plot left a file"

# --curves: learning_curve.jsonl of rbd-train, runs sampled at other minutes.
is_png() { [ -s "$1" ] && [ "$(head -c 8 "$1" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ]; }
cat > "$work/a.jsonl" <<'EOF_A'
{"minutes":0.5,"windows_seen":1600,"epoch":0,"att_enc_median_deg":93.1,"J_m0":0.9,"J_m1":0.95,"stage":"warmup"}

{"minutes":1.5,"windows_seen":4800,"epoch":0,"att_enc_median_deg":null,"J_m0":0.8,"J_m1":0.9,"stage":"main"}
{"minutes":2.5,"windows_seen":8000,"epoch":1,"att_enc_median_deg":40.5,"J_m0":0.7,"J_m1":0.85,"stage":"main"}
{"minutes":3.5,"windows_seen":11200,"epoch":1,"att_enc_median_deg":12.0,"J_m0":0.65,"J_m1":0.8,"stage":"main"}
EOF_A
printf '%s\n' '{"minutes":1.0,"windows_seen":3200,"att_enc_median_deg":80.0,"J_m0":0.5}' \
  '{"minutes":2.0,"windows_seen":6400,"att_enc_median_deg":60.0,"J_m0":0.6}' > "$work/b.jsonl"
printf '%s' '{"minutes":3.0,"windows_seen":96' >> "$work/b.jsonl"  # torn last line, no newline
printf '%s\n' '{"minutes":1.0,"att_enc_median_deg":80.0}' '{"minutes":2.0,"att_enc_med' \
  '{"minutes":3.0,"att_enc_median_deg":70.0}' > "$work/torn_middle.jsonl"
out=$("$PLOT" --curves --out "$work/c.png" --metric att_enc_median_deg --title "test" "A=$work/a.jsonl" \
  "B=$work/b.jsonl" 2>&1); rc=$?
[ $rc -eq 0 ] && echo "$out" | grep -q "wrote $work/c.png" || fail "curves: rc=$rc: $out"
is_png "$work/c.png" || fail "curves: not a PNG"
echo "$out" | grep -q "b.jsonl:3: ignoring a torn last line" || fail "torn last line not reported: $out"
"$PLOT" --curves --out "$work/w.png" --x windows_seen --x-label "windows seen" --metric att_enc_median_deg \
  "A=$work/a.jsonl" "B=$work/b.jsonl" >/dev/null 2>&1 || fail "--x windows_seen"
is_png "$work/w.png" || fail "--x windows_seen: not a PNG"
cmp -s "$work/c.png" "$work/w.png" && fail "--x windows_seen drew the same figure as minutes"
"$PLOT" --curves --out "$work/l.png" --log-y --metric att_enc_median_deg "A=$work/a.jsonl" >/dev/null 2>&1 \
  || fail "--log-y"
is_png "$work/l.png" || fail "--log-y: not a PNG"
"$PLOT" --curves --out "$work/lin.png" --metric att_enc_median_deg "A=$work/a.jsonl" >/dev/null 2>&1 || fail "linear"
cmp -s "$work/l.png" "$work/lin.png" && fail "--log-y drew the same figure as a linear axis"
# Several metrics of one file, LABEL= optional; more curves than the old palette.
"$PLOT" --curves --out "$work/j.png" --metric J_m0,J_m1 "$work/a.jsonl" >/dev/null 2>&1 || fail "two metrics"
is_png "$work/j.png" || fail "two metrics: not a PNG"
"$PLOT" --curves --out "$work/m.png" --metric minutes,windows_seen,epoch,att_enc_median_deg,J_m0,J_m1 \
  "run=$work/a.jsonl" >/dev/null 2>&1 || fail "six metrics"
is_png "$work/m.png" || fail "six metrics: not a PNG"
# Errors: exit status 1, a message that names the cause, no file left.
out=$("$PLOT" --curves --out "$work/e.png" --metric att_enc_mean_deg "A=$work/a.jsonl" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "'att_enc_mean_deg'" || fail "missing metric: rc=$rc: $out"
echo "$out" | grep -q "minutes, windows_seen, epoch, att_enc_median_deg, J_m0, J_m1" \
  || fail "missing metric: numeric keys not listed: $out"
echo "$out" | grep -q "stage" && fail "missing metric: a non-numeric key listed: $out"
out=$("$PLOT" --curves --out "$work/e.png" --metric att_enc_median_deg "T=$work/torn_middle.jsonl" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "torn_middle.jsonl:2: not JSON" || fail "torn middle line: rc=$rc: $out"
out=$("$PLOT" --curves --out "$work/e.png" --metric stage "A=$work/a.jsonl" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "a.jsonl:1: 'stage' is not a number" || fail "string metric: rc=$rc: $out"
out=$("$PLOT" --curves --out "$work/e.png" --x nope --metric J_m0 "A=$work/a.jsonl" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "'nope'" || fail "missing x key: rc=$rc: $out"
out=$("$PLOT" --curves --out "$work/e.png" --metric J_m0 "A=$work/none.jsonl" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "none.jsonl: cannot open" || fail "missing file: rc=$rc: $out"
out=$("$PLOT" --curves --out "$work/e.png" "A=$work/a.jsonl" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q -- "--metric" || fail "no --metric: rc=$rc: $out"
out=$("$PLOT" --curves --out "$work/e.png" --metric J_m0 "$work/a.jsonl" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "LABEL=JSONL" || fail "one metric, no label: rc=$rc: $out"
out=$("$PLOT" --curves --out "$work/e.png" --metric J_m0,J_m1 "A=$work/a.jsonl" "B=$work/b.jsonl" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "exactly one JSONL" || fail "several metrics, two files: rc=$rc: $out"
out=$("$PLOT" --out "$work/e.png" --metric J_m0 "A=$work/a.jsonl" 2>&1); rc=$?
[ $rc -eq 1 ] || fail "--metric without --curves: rc=$rc: $out"
[ ! -e "$work/e.png" ] || fail "a failed curves plot left a file"
"$PLOT" --help | grep -q -- "--curves mode" || fail "--help does not describe --curves"
echo "rbd-plot CLI checks passed"
