#!/usr/bin/env bash
# Fuzzing campaigns of the flight runtime's libFuzzer harnesses (./rbd fuzz;
# tests/fuzz/README.md). Not part of ./rbd test, which replays the corpus and
# fuzzes a bounded time through ctest --preset fuzz.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
FUZZ_SRC="$ROOT/tests/fuzz"
BUILD="$ROOT/build/fuzz"
COV_BUILD="$ROOT/build/fuzz-coverage"
CAMPAIGN="$BUILD/campaign"
HARNESSES=(fuzz_model_load fuzz_model_run fuzz_predict)
NICE=(nice -n 19)
PROGRESS_SECONDS=30

usage() {
  cat <<'TXT'
Usage: ./rbd fuzz [--minutes N] [--runs N] [--harness NAME]... [--merge] [--coverage]

Fuzzes the runtime's libFuzzer harnesses one after the other, one worker,
under nice -n 19, with AddressSanitizer and UndefinedBehaviorSanitizer
(preset fuzz, built first):
  fuzz_model_load   model verification: bytes -> rbd::load_model, nothing run
  fuzz_model_run    a model that verifies runs init, estimate_state, rollout, decode
  fuzz_predict      tiny fixed models, fuzzed frames, states and rotations
Each starts from its committed corpus (tests/fuzz/corpus/NAME/), the
regression inputs and the seeds, with its dictionary (tests/fuzz/*.dict);
new inputs go to build/fuzz/campaign/NAME/ (kept between campaigns), crash
inputs to build/fuzz/campaign/artifacts/NAME/. A progress line every 30 s,
a table of executions, exec/s and crashes at the end; the exit status is
non-zero if any harness crashed.

Options:
  --minutes N     fuzz each harness for N minutes (N may be a decimal)
  --runs N        stop each harness after N executions (with --minutes:
                  whichever comes first)
  --harness NAME  only this harness (repeatable; default all three)
  --merge         minimise the committed corpus and the campaign's new inputs
                  into tests/fuzz/corpus/NAME/ (libFuzzer -merge=1; inputs
                  that add nothing beyond the seeds and regressions are left out)
  --coverage      build preset fuzz-coverage (clang source-based coverage),
                  run every corpus entry, regression input and seed once, and
                  report the coverage of runtime/ (llvm-cov-14) and the
                  branches of the verifier (runtime/src/model.cpp) that no
                  input reaches; written to build/fuzz-coverage/report/
Without --minutes or --runs nothing is fuzzed: --merge and --coverage alone
work on what is there.

Environment: RBD_JOBS (build jobs, default 1).

Examples:
  ./rbd fuzz --minutes 10                      # 10 minutes per harness
  ./rbd fuzz --runs 1000000 --merge --coverage # a million inputs each, then
                                               # the corpus and its coverage
TXT
}

die() { echo "rbd fuzz: $*" >&2; exit 2; }

# Folders each harness starts from (its committed corpus first), its
# dictionary and its largest input (as in tests/fuzz/CMakeLists.txt).
start_inputs() {
  case "$1" in
    fuzz_model_load)
      echo "$FUZZ_SRC/corpus/$1 $FUZZ_SRC/regressions/fuzz_model_load $FUZZ_SRC/regressions/fuzz_model_run" \
           "$2/tests/fuzz/seeds/models" ;;
    # The run corpus holds what adds to the load corpus, which it starts from too.
    fuzz_model_run)
      echo "$FUZZ_SRC/corpus/$1 $FUZZ_SRC/corpus/fuzz_model_load $FUZZ_SRC/regressions/fuzz_model_load" \
           "$FUZZ_SRC/regressions/fuzz_model_run $2/tests/fuzz/seeds/models" ;;
    fuzz_predict) echo "$FUZZ_SRC/corpus/$1 $FUZZ_SRC/regressions/$1 $FUZZ_SRC/seeds/$1" ;;
  esac
}
dictionary() { case "$1" in fuzz_predict) echo "$FUZZ_SRC/predict.dict" ;; *) echo "$FUZZ_SRC/model.dict" ;; esac; }
max_len() { case "$1" in fuzz_predict) echo 1024 ;; *) echo 16384 ;; esac; }

build_preset() {
  local log="$ROOT/build/$1.build.log"
  echo "rbd fuzz: building preset $1 (nice -n 19, -j ${RBD_JOBS:-1}; log build/$1.build.log)"
  mkdir -p "$ROOT/build"
  if ! (cd "$ROOT" && "${NICE[@]}" cmake --preset "$1" && "${NICE[@]}" cmake --build --preset "$1" -j "${RBD_JOBS:-1}") \
      > "$log" 2>&1; then
    tail -n 30 "$log" >&2
    die "the build of preset $1 failed (log $log)"
  fi
}

# The last status line libFuzzer wrote ("#N pulse|NEW|REDUCE ... exec/s: E ...").
last_status() { grep -a -E '^#[0-9]+' "$1" | tail -n 1 || true; }

# fuzz_one NAME SECONDS RUNS: one campaign of one harness; prints a table row into $CAMPAIGN/NAME.row.
fuzz_one() {
  local name="$1" seconds="$2" runs="$3"
  local corpus="$CAMPAIGN/$name" artifacts="$CAMPAIGN/artifacts/$name" log="$CAMPAIGN/logs/$name.log"
  mkdir -p "$corpus" "$artifacts" "$(dirname "$log")"
  touch "$log.start"
  local limits=()
  [ -n "$seconds" ] && limits+=("-max_total_time=$seconds")
  [ -n "$runs" ] && limits+=("-runs=$runs")
  local inputs=()
  read -r -a inputs <<<"$(start_inputs "$name" "$BUILD")"
  local cmd=("$BUILD/tests/$name" "$corpus" "${inputs[@]}" "-dict=$(dictionary "$name")"
             "-max_len=$(max_len "$name")" -timeout=30 -rss_limit_mb=2048 -print_final_stats=1
             "-artifact_prefix=$artifacts/" "${limits[@]}")
  echo "rbd fuzz: $name: ${seconds:+$seconds s}${seconds:+${runs:+ or }}${runs:+$runs executions}; log $log"
  echo "  nice -n 19 ${cmd[*]}" | sed "s|$ROOT/||g"
  local t0=$SECONDS
  "${NICE[@]}" "${cmd[@]}" >"$log" 2>&1 &
  local pid=$!
  trap 'kill "$pid" 2>/dev/null; exit 130' INT TERM
  while kill -0 "$pid" 2>/dev/null; do
    local waited=0
    while [ "$waited" -lt "$PROGRESS_SECONDS" ] && kill -0 "$pid" 2>/dev/null; do sleep 1; waited=$((waited + 1)); done
    kill -0 "$pid" 2>/dev/null && echo "  $name $((SECONDS - t0)) s: $(last_status "$log")"
  done
  local rc=0
  wait "$pid" || rc=$?
  trap - INT TERM
  local execs rate crashes
  execs="$(grep -a -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || true)"
  rate="$(grep -a -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || true)"
  crashes="$(find "$artifacts" -type f -newer "$log.start" 2>/dev/null | wc -l)"
  if [ "$rc" -ne 0 ] && [ "$crashes" -eq 0 ]; then crashes=1; fi
  printf '%-16s %12s %9s %8s %10s\n' "$name" "${execs:-?}" "${rate:-?}" "$crashes" "$(find "$corpus" -type f | wc -l)" \
    > "$CAMPAIGN/$name.row"
  echo "  $name done in $((SECONDS - t0)) s: $(last_status "$log")"
  if [ "$rc" -ne 0 ]; then
    echo "rbd fuzz: $name stopped with exit status $rc; its report:" >&2
    grep -a -E 'ERROR|SUMMARY|property failed|Test unit written' "$log" | head -n 20 >&2 || true
  fi
  return "$rc"
}

run_campaign() {
  local seconds="$1" runs="$2"
  shift 2
  build_preset fuzz
  local name failed=0
  for name in "$@"; do
    fuzz_one "$name" "$seconds" "$runs" || failed=1
  done
  echo
  echo "rbd fuzz: campaign on $(lscpu | sed -n 's/^Model name: *//p' | head -n 1), $(nproc) CPUs, one worker, nice -n 19"
  printf '%-16s %12s %9s %8s %10s\n' harness executions exec/s crashes "new inputs"
  for name in "$@"; do cat "$CAMPAIGN/$name.row"; done
  [ "$failed" -eq 0 ] || echo "rbd fuzz: crash inputs are in $CAMPAIGN/artifacts/ (reproduce: build/fuzz/tests/NAME FILE)" >&2
  return "$failed"
}

# merge_one NAME: tests/fuzz/corpus/NAME := the inputs of the committed corpus
# and of the campaign that add coverage beyond the seeds and regressions.
merge_one() {
  local name="$1"
  local out="$FUZZ_SRC/corpus/$name"
  local work
  work="$(mktemp -d "$BUILD/merge-$name.XXXXXX")"
  mkdir -p "$work/base" "$out" "$CAMPAIGN/$name"
  local dir inputs=()
  read -r -a inputs <<<"$(start_inputs "$name" "$BUILD")"
  for dir in "${inputs[@]:1}"; do
    [ -d "$dir" ] && find "$dir" -maxdepth 1 -type f ! -name '*.md' -exec cp {} "$work/base/" \;
  done
  ls "$work/base" > "$work/base.list"
  "${NICE[@]}" "$BUILD/tests/$name" -merge=1 -use_counters=0 "-max_len=$(max_len "$name")" -timeout=30 -rss_limit_mb=2048 \
    "$work/base" "$out" "$CAMPAIGN/$name" > "$work/merge.log" 2>&1 ||
    { tail -n 20 "$work/merge.log" >&2; die "merge of $name failed (log $work/merge.log)"; }
  (cd "$work/base" && xargs rm -f < "$work/base.list")
  local before
  before="$(find "$out" -type f | wc -l)"
  find "$out" -type f -delete
  find "$work/base" -type f -exec mv {} "$out/" \;
  echo "rbd fuzz: $name corpus: $before -> $(find "$out" -type f | wc -l) inputs, $(( $(cat "$out"/* 2>/dev/null | wc -c) / 1024 )) kB" \
       "($(grep -a -o 'MERGE-OUTER: [0-9]* new files' "$work/merge.log" || true))"
  rm -rf "$work"
}

run_merge() {
  [ -x "$BUILD/tests/fuzz_predict" ] || build_preset fuzz
  local name
  for name in "$@"; do merge_one "$name"; done
}

# Lists the branches of one source file that no input took one way or the
# other, from llvm-cov show -show-branches=count.
unreached_branches() {
  awk -v file="$1" '
    /^ *[0-9]+\|/ { src = $0; sub(/^ *[0-9]+\|[^|]*\|/, "", src); sub(/^ +/, "", src) }
    /Branch \(/ {
      t = $0; sub(/.*True: /, "", t); sub(/,.*/, "", t)
      f = $0; sub(/.*False: /, "", f); sub(/\].*/, "", f)
      pos = $0; sub(/.*Branch \(/, "", pos); sub(/\).*/, "", pos)
      if (t == "0" || f == "0") {
        printf "%s:%s  never %s: %s\n", file, pos, (t == "0" && f == "0") ? "reached" : (t == "0" ? "true " : "false"), src
      }
    }' | sort -u | sort -t: -k2,2n -k3,3n
}

run_coverage() {
  build_preset fuzz-coverage
  local report="$COV_BUILD/report" name
  rm -rf "$report"
  mkdir -p "$report/profiles"
  local objects=()
  for name in "${HARNESSES[@]}"; do
    local files=() dir
    local inputs=()
    read -r -a inputs <<<"$(start_inputs "$name" "$COV_BUILD")"
    for dir in "${inputs[@]}"; do
      [ -d "$dir" ] && while IFS= read -r f; do files+=("$f"); done < <(find "$dir" -maxdepth 1 -type f ! -name '*.md' | sort)
    done
    echo "rbd fuzz: coverage of $name from ${#files[@]} inputs"
    LLVM_PROFILE_FILE="$report/profiles/$name.profraw" "${NICE[@]}" "$COV_BUILD/tests/$name" -runs=1 "${files[@]}" \
      > "$report/$name.log" 2>&1 || die "$name failed on an input in the coverage build (log $report/$name.log)"
    objects+=(-object "$COV_BUILD/tests/$name")
  done
  # The harnesses' own functions differ between the three binaries (llvm-cov
  # warns of mismatched data for them); runtime/ is the same code in all.
  llvm-profdata-14 merge -sparse "$report"/profiles/*.profraw -o "$report/corpus.profdata" 2>> "$report/llvm.log"
  local cov=(-instr-profile="$report/corpus.profdata" "${objects[@]:1}")
  llvm-cov-14 report "${cov[@]}" "$ROOT/runtime/src" "$ROOT/runtime/include" 2>> "$report/llvm.log" |
    sed "s|$ROOT/||" > "$report/runtime.txt"
  llvm-cov-14 show "${cov[@]}" -show-branches=count "$ROOT/runtime/src/model.cpp" > "$report/model.cpp.txt" \
    2>> "$report/llvm.log"
  unreached_branches runtime/src/model.cpp < "$report/model.cpp.txt" > "$report/verifier-unreached-branches.txt"
  llvm-cov-14 show "${cov[@]}" -format=html -show-branches=count -output-dir "$report/html" \
    "$ROOT/runtime/src" "$ROOT/runtime/include" >/dev/null 2>> "$report/llvm.log"
  echo
  echo "rbd fuzz: coverage of runtime/ from the corpus, regressions and seeds (llvm-cov-14 report)"
  cat "$report/runtime.txt"
  echo
  local line
  line="$(grep 'model.cpp' "$report/runtime.txt" | head -n 1)"
  echo "rbd fuzz: the verifier (runtime/src/model.cpp): branches $(echo "$line" | awk '{print $(NF-2), "total,", $(NF-1), "missed,", $NF, "covered"}')"
  echo "rbd fuzz: branches of the verifier no input takes both ways ($report/verifier-unreached-branches.txt):"
  sed 's/^/  /' "$report/verifier-unreached-branches.txt"
  echo "rbd fuzz: line-by-line report: $report/html/index.html"
}

main() {
  local minutes="" runs="" merge=0 coverage=0 selected=()
  while [ $# -gt 0 ]; do
    case "$1" in
      --minutes) minutes="${2:-}"; shift 2 || die "--minutes needs a value" ;;
      --runs) runs="${2:-}"; shift 2 || die "--runs needs a value" ;;
      --harness) selected+=("${2:-}"); shift 2 || die "--harness needs a value" ;;
      --merge) merge=1; shift ;;
      --coverage) coverage=1; shift ;;
      -h|--help) usage; return 0 ;;
      *) die "unknown argument '$1' (./rbd fuzz --help)" ;;
    esac
  done
  [ -z "$minutes" ] || [[ "$minutes" =~ ^[0-9]+([.][0-9]+)?$ ]] || die "--minutes must be a number (got '$minutes')"
  [ -z "$runs" ] || [[ "$runs" =~ ^[1-9][0-9]*$ ]] || die "--runs must be a positive integer (got '$runs')"
  [ ${#selected[@]} -gt 0 ] || selected=("${HARNESSES[@]}")
  local h
  for h in "${selected[@]}"; do
    printf '%s\n' "${HARNESSES[@]}" | grep -qx -- "$h" || die "unknown harness '$h' (${HARNESSES[*]})"
  done
  if [ -z "$minutes$runs" ] && [ "$merge" -eq 0 ] && [ "$coverage" -eq 0 ]; then
    usage >&2
    return 2
  fi
  local status=0
  if [ -n "$minutes$runs" ]; then
    local seconds=""
    [ -n "$minutes" ] && seconds="$(awk -v m="$minutes" 'BEGIN { s = int(m * 60 + 0.5); print (s < 1 ? 1 : s) }')"
    run_campaign "$seconds" "$runs" "${selected[@]}" || status=1
  fi
  [ "$merge" -eq 0 ] || run_merge "${selected[@]}"
  [ "$coverage" -eq 0 ] || run_coverage
  return "$status"
}

main "$@"
