#!/usr/bin/env bash
# rbd-import as a user runs it: a trained run exported to a float32 file,
# the file imported into a new run directory, and rbd-eval of the imported
# run gives the original run's figures; a second import into the same
# directory, an int8 file and a dataset of other images are refused.
#   import_cli.sh BIN_DIR
set -u
BIN="$1"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

"$BIN/rbd-datagen" --body prism --n 12 --steps 12 --out "$work/data" >/dev/null 2>&1 || fail "datagen"
"$BIN/rbd-train" --data "$work/data" --model so3 --out "$work/run" --epochs 1 --batch 8 --threads 1 --quiet \
  >/dev/null 2>&1 || fail "train"
"$BIN/rbd-export" --run "$work/run" --checkpoint last --out "$work/m" --calib-frames 8 --report-trajectories 2 \
  --horizon 4 --threads 1 --range-search none >/dev/null 2>&1 || fail "export"
out=$("$BIN/rbd-import" --model "$work/m.f32.rbdm" --data "$work/data" --out "$work/imported" --split-file \
  "$work/run/split.json" 2>&1) || fail "import: $out"
echo "$out" | grep -q "max |R| difference" || fail "import printed no check: $out"
for r in run imported; do
  "$BIN/rbd-eval" --run "$work/$r" --checkpoint last --split test --horizon 4 --threads 1 --json "$work/$r.json" \
    >/dev/null 2>&1 || fail "eval $r"
done
python3 - "$work/run.json" "$work/imported.json" "$work/imported/config.json" <<'P' || fail "imported run's figures"
import json, sys
a, b, c = (json.load(open(p)) for p in sys.argv[1:4])
for key in ["pixel_mse_x1e3", "autoencoder_pixel_mse_x1e3"]:
    x = a[key]["mean"] if isinstance(a[key], dict) else a[key]
    y = b[key]["mean"] if isinstance(b[key], dict) else b[key]
    assert abs(x - y) <= 1e-3 * max(1.0, abs(x)), (key, x, y)
assert a["principal_moments"]["learned"] == b["principal_moments"]["learned"] or \
    max(abs(p - q) for p, q in zip(a["principal_moments"]["learned"], b["principal_moments"]["learned"])) < 1e-5
assert c["imported_from"]["bytes"] > 0 and c["diagnostic"] == "" and c["import_check"]["max_R_difference"] < 1e-4, c
P

# No ground truth enters the import: the same frames with other stored
# states (quat, pi, omega) and another J in meta.json give the same checkpoint,
# bit for bit.
"$BIN/rbd-datagen" --body prism --n 12 --steps 12 --seed 3 --out "$work/other" >/dev/null 2>&1 || fail "datagen other"
cp -r "$work/data" "$work/swapped"
for f in quat.npy pi.npy omega.npy; do cp "$work/other/$f" "$work/swapped/$f"; done
python3 - "$work/swapped/meta.json" <<'P' || fail "meta.json"
import json, sys
m = json.load(open(sys.argv[1]))
m["J"] = [[2.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 5.0]]
json.dump(m, open(sys.argv[1], "w"))
P
"$BIN/rbd-import" --model "$work/m.f32.rbdm" --data "$work/swapped" --out "$work/imported-swapped" --split-file \
  "$work/run/split.json" >/dev/null 2>&1 || fail "import on swapped states"
cmp -s "$work/imported/checkpoint_last.pt" "$work/imported-swapped/checkpoint_last.pt" ||
  fail "the import's checkpoint depends on the stored states or J"

# rbd-eval on a dataset no training used (other n and steps): --split all
# scores every trajectory; a split of the run's, or another body, is refused.
"$BIN/rbd-datagen" --body prism --n 3 --steps 16 --seed 9 --out "$work/fresh" >/dev/null 2>&1 || fail "datagen fresh"
"$BIN/rbd-datagen" --body cube --n 3 --steps 16 --seed 9 --out "$work/cube" >/dev/null 2>&1 || fail "datagen cube"
"$BIN/rbd-eval" --run "$work/imported" --data "$work/fresh" --split all --horizon 10 --threads 1 --json "$work/all.json" \
  >/dev/null 2>&1 || fail "eval --split all on fresh data"
python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); assert r["trajectories"] == 3 and r["horizon"] == 10, r' \
  "$work/all.json" || fail "eval --split all: not every trajectory of the fresh data"
out=$("$BIN/rbd-eval" --run "$work/imported" --data "$work/fresh" --split test --horizon 10 --threads 1 2>&1); rc=$?
[ $rc -ne 0 ] && echo "$out" | grep -q -- "--split all" || fail "eval --split test on other data: rc=$rc: $out"
out=$("$BIN/rbd-eval" --run "$work/imported" --data "$work/cube" --split all --horizon 10 --threads 1 2>&1); rc=$?
[ $rc -ne 0 ] && echo "$out" | grep -q "another body" || fail "eval on another body's data: rc=$rc: $out"

out=$("$BIN/rbd-import" --model "$work/m.f32.rbdm" --data "$work/data" --out "$work/imported" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "holds a run already" || fail "second import into a run: rc=$rc: $out"
out=$("$BIN/rbd-import" --model "$work/m.int8.rbdm" --data "$work/data" --out "$work/x" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "not float32" || fail "int8 file: rc=$rc: $out"
out=$("$BIN/rbd-train" --data "$work/data" --model so3 --out "$work/imported" --epochs 2 --batch 8 --threads 1 --quiet \
  --resume 2>&1); rc=$?
[ $rc -ne 0 ] && echo "$out" | grep -q "no optimiser state" || fail "rbd-train --resume of an imported run: rc=$rc: $out"
[ ! -e "$work/x/config.json" ] || fail "a refused import wrote a run"
echo "rbd-import: ok"
