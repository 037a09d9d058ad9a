#!/usr/bin/env bash
# End-to-end checks of rbd-datagen as a user runs it:
#   cli_test.sh <rbd-datagen> <check_with_numpy.py>
set -u
DATAGEN="$1"
NUMPY_CHECK="$2"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

"$DATAGEN" --help | grep -q -- "--image-size" || fail "--help does not list the options"
"$DATAGEN" --list | grep -q "prism-nonuniform" || fail "--list does not list the bodies"

out=$("$DATAGEN" --body sphere --out "$work/x" 2>&1); rc=$?
[ $rc -eq 2 ] && echo "$out" | grep -q "unknown body 'sphere'" || fail "unknown body: rc=$rc: $out"
out=$("$DATAGEN" --body cube --n 0 --out "$work/x" 2>&1); rc=$?
[ $rc -eq 2 ] && echo "$out" | grep -q -- "--n must be" || fail "--n 0: rc=$rc: $out"
out=$("$DATAGEN" --body cube --dt -1 --out "$work/x" 2>&1); rc=$?
[ $rc -eq 2 ] && echo "$out" | grep -q -- "--dt must be" || fail "--dt -1: rc=$rc: $out"

"$DATAGEN" --body prism --n 5 --steps 20 --seed 3 --out "$work/p" >/dev/null 2>&1 || fail "small dataset"
/usr/bin/python3 "$NUMPY_CHECK" "$work/p" || fail "numpy cannot read the dataset"

# Refuses to overwrite; --force replaces, byte-identically for the same seed.
cp "$work/p/images.npy" "$work/images.before"
out=$("$DATAGEN" --body prism --n 5 --steps 20 --seed 3 --out "$work/p" 2>&1); rc=$?
[ $rc -ne 0 ] && echo "$out" | grep -q "already exists" || fail "overwrote without --force: rc=$rc: $out"
"$DATAGEN" --body prism --n 5 --steps 20 --seed 3 --out "$work/p" --force >/dev/null 2>&1 || fail "--force"
cmp -s "$work/p/images.npy" "$work/images.before" || fail "same seed gave different images"

# A run killed with SIGKILL while it writes its files leaves no dataset
# under the final name: kill it as soon as its staging directory appears.
"$DATAGEN" --body cube --n 1500 --threads 2 --out "$work/killed" >/dev/null 2>&1 &
pid=$!
for _ in $(seq 1 3000); do  # up to 150 s: the sanitizer build simulates slowly
  compgen -G "$work/killed.partial-*" >/dev/null && break
  sleep 0.05
done
kill -9 $pid 2>/dev/null
wait $pid 2>/dev/null
compgen -G "$work/killed.partial-*" >/dev/null || fail "the run was not killed while writing"
[ ! -e "$work/killed" ] || fail "a killed run left $work/killed behind"
out=$("$DATAGEN" --body cube --n 2 --steps 2 --out "$work/killed" 2>&1) || fail "rerun after a kill: $out"
echo "$out" | grep -q "interrupted run" || fail "no note about the stale staging directory: $out"
echo "rbd-datagen CLI checks passed"
