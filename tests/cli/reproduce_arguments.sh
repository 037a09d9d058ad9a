#!/usr/bin/env bash
# ./rbd reproduce checks its arguments before it installs or builds anything,
# and names the runs of each relabel round (round 1 keeps the names that
# earlier runs and docs use). Usage: reproduce_arguments.sh PATH/TO/rbd
set -uo pipefail
rbd="$1"
failures=0
fail() { echo "FAIL: $*" >&2; failures=$((failures + 1)); }

# expect_refusal MESSAGE ARGS...: exit status 2 and MESSAGE on stderr.
expect_refusal() {
  local message="$1" err rc
  shift
  err=$("$rbd" reproduce "$@" 2>&1 >/dev/null)
  rc=$?
  [ "$rc" = 2 ] || fail "reproduce $*: exit status $rc, expected 2"
  grep -qF -- "$message" <<<"$err" || fail "reproduce $*: stderr lacks '$message': $err"
}
expect_refusal "--relabel-rounds must be a number of rounds from 0 to 9 (got 'x')" --body prism --relabel-rounds x
expect_refusal "--relabel-rounds must be a number of rounds from 0 to 9 (got '10')" --body prism --relabel-rounds 10
expect_refusal "--relabel-rounds needs a value" --body prism --relabel-rounds
expect_refusal "--body must be one of" --body nope --relabel-rounds 2
expect_refusal "unknown argument '--relabel-round'" --body prism --relabel-round 2
expect_refusal "--lr-inertia must be a learning rate >= 0 (got '-1')" --body prism --lr-inertia -1
expect_refusal "--seed must be a whole number (got 'one')" --body prism --seed one
expect_refusal "--baseline-minutes must be a number of minutes > 0 (got '0')" --body prism --baseline-minutes 0
expect_refusal "--baseline-seeds must be seeds separated by commas" --body prism --table1 --baseline-seeds 0,,1

"$rbd" reproduce --help | grep -q -- "--relabel-rounds N" || fail "reproduce --help does not list --relabel-rounds"
"$rbd" reproduce --help | grep -q -- "--table1" || fail "reproduce --help does not list --table1"

# The naming and the defaults, from the script's own definitions.
eval "$(sed -n -e '/^relabel_round_suffix()/p' -e '/^relabel_round_name()/p' -e '/^relabel_rounds_default()/p' \
  -e '/^shipped_lr_inertia()/p' -e '/^baseline_lr()/p' "$rbd")"
declare -F relabel_round_name >/dev/null || fail "no relabel_round_name in $rbd"
RECIPE_SUFFIX=""
[ "$(relabel_round_name prism 1)" = prism-relabel ] || fail "round 1 of prism is not prism-relabel"
[ "$(relabel_round_name cube-nonuniform 3)" = cube-nonuniform-relabel3 ] ||
  fail "round 3 of cube-nonuniform is not cube-nonuniform-relabel3"
# A seed other than 0 (--seed 1) appends -s1 to every run and file name.
RECIPE_SUFFIX="-s1"
[ "$(relabel_round_name prism 2)" = prism-relabel2-s1 ] || fail "round 2 of seed 1 is not prism-relabel2-s1"
RECIPE_SUFFIX=""
for b in cube prism cube-nonuniform prism-nonuniform calipso cloudsat; do
  [[ "$(relabel_rounds_default "$b")" =~ ^[0-9]$ ]] || fail "relabel_rounds_default $b is not a number of rounds"
done

# J's rate in the first round is each shipped model's: the prism's was the stages' (0).
[ "$(shipped_lr_inertia prism)" = 0 ] || fail "the prism's first round does not default to --lr-inertia 0"
[ "$(shipped_lr_inertia cube)" = 1e-3 ] || fail "the cube's first round does not default to --lr-inertia 1e-3"
# The baselines on the learned encoder use E86's rates (the node diverged at 1e-3).
[ "$(baseline_lr node)" = 2e-4 ] && [ "$(baseline_lr lstm)" = 1e-3 ] || fail "the baselines' rates are not E86's"

# A run that --minutes stopped before its epochs is not exported.
eval "$(sed -n '/^run_finished() {/,/^}/p' "$rbd")"
declare -F run_finished >/dev/null || fail "no run_finished in $rbd"
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
ROOT="$scratch"
mkdir -p "$scratch/runs/r"
printf '{"epoch":4}\n{"epoch":5}\n' >"$scratch/runs/r/metrics.jsonl"
run_finished "$scratch/runs/r" 5 2>/dev/null || fail "a run at epoch 5 of 5 is not finished"
msg=$(run_finished "$scratch/runs/r" 83 2>&1) && fail "a run at epoch 5 of 83 is finished"
grep -qF "runs/r stopped at epoch 5 of 83" <<<"$msg" || fail "run_finished does not say where the run stopped: $msg"
run_finished "$scratch/runs/none" 1 2>/dev/null && fail "a run without metrics is finished"

[ "$failures" = 0 ] && echo "reproduce arguments: all checks passed"
exit "$((failures > 0))"
