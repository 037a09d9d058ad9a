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
echo "rbd-plot CLI checks passed"
