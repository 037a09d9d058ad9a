#!/usr/bin/env bash
# Static analysis of the flight runtime (runtime/): clang-tidy-14 with the
# repository's .clang-tidy and cppcheck with scripts/cppcheck-suppressions.txt.
#
#   scripts/static-analysis.sh                    analyse runtime/, print a summary
#   scripts/static-analysis.sh -j 4               run 4 clang-tidy processes (default: 2)
#   scripts/static-analysis.sh --build-dir DIR    compile database folder (default: build/static-analysis)
#   scripts/static-analysis.sh --help             print this text
#
# The compile database comes from a runtime-only clang-14 configuration that
# the script makes itself (nothing is compiled). Exit status: 0 no finding,
# 1 findings, 2 a tool is missing or failed. Debian packages: clang-tidy-14,
# cppcheck, clang-14, cmake, ninja-build, libflatbuffers-dev.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
jobs=2
build_dir="$root/build/static-analysis"

usage() { sed -n '2,13p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }

while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    -j) [ $# -ge 2 ] || { echo "static-analysis: -j needs a number" >&2; exit 2; }; jobs="$2"; shift 2 ;;
    -j*) jobs="${1#-j}"; shift ;;
    --build-dir) [ $# -ge 2 ] || { echo "static-analysis: --build-dir needs a folder" >&2; exit 2; }
                 build_dir="$2"; shift 2 ;;
    *) echo "static-analysis: unknown option '$1' (try --help)" >&2; exit 2 ;;
  esac
done
case "$jobs" in ''|*[!0-9]*|0) echo "static-analysis: -j needs a positive number, not '$jobs'" >&2; exit 2 ;; esac
case "$build_dir" in /*) ;; *) build_dir="$PWD/$build_dir" ;; esac

CLANG_TIDY="${CLANG_TIDY:-clang-tidy-14}"
CPPCHECK="${CPPCHECK:-cppcheck}"
CLANGXX="${CLANGXX:-clang++-14}"
for tool in "$CLANG_TIDY" "$CPPCHECK" "$CLANGXX" cmake ninja; do
  if ! command -v "$tool" >/dev/null 2>&1; then
    echo "static-analysis: '$tool' not found (Debian: clang-tidy-14 cppcheck clang-14 cmake ninja-build)" >&2
    exit 2
  fi
done

start=$(date +%s)
cd "$root"

# 1. Compile database of the runtime alone, built with clang-14 and the flight flags.
mkdir -p "$build_dir"
if ! cmake -S "$root" -B "$build_dir" -G Ninja -DCMAKE_CXX_COMPILER="$CLANGXX" -DCMAKE_BUILD_TYPE=Release \
     -DCMAKE_EXPORT_COMPILE_COMMANDS=ON -DRBD_BUILD_TESTS=OFF -DRBD_BUILD_HOST_TOOLS=OFF -DRBD_WITH_TORCH=OFF \
     >"$build_dir/static-analysis-configure.log" 2>&1; then
  cat "$build_dir/static-analysis-configure.log" >&2
  echo "static-analysis: configuring $build_dir failed" >&2
  exit 2
fi
db="$build_dir/compile_commands.json"

mapfile -t sources < <(find runtime/src -name '*.cpp' | LC_ALL=C sort)
mapfile -t headers < <(find runtime/include runtime/src -name '*.h' | LC_ALL=C sort)
if [ "${#sources[@]}" -eq 0 ]; then
  echo "static-analysis: no sources under runtime/src" >&2
  exit 2
fi

logs="$build_dir/static-analysis-logs"
rm -rf "$logs"
mkdir -p "$logs/tidy"

# 2. clang-tidy, one process per translation unit; headers are reported
#    through the translation units that include them (HeaderFilterRegex).
t0=$(date +%s)
printf '%s\n' "${sources[@]}" |
  xargs -P "$jobs" -I{} sh -c 'out="$1/tidy/$(echo "$2" | tr / _).log"
    if ! "$0" -p "$3" --quiet "$2" >"$out" 2>&1; then echo "$2" >>"$1/tidy-failed"; fi' \
    "$CLANG_TIDY" "$logs" {} "$build_dir" || true
t1=$(date +%s)
cat "$logs"/tidy/*.log >"$logs/clang-tidy.log"
# A finding in a header appears once per including translation unit: count it once.
grep -E '^[^ ]+:[0-9]+:[0-9]+: (warning|error): .*\[[^]]+\]$' "$logs/clang-tidy.log" |
  sed "s|^$root/||; s|,-warnings-as-errors\]$|]|" | LC_ALL=C sort -u >"$logs/clang-tidy.findings" || true
tidy_findings=$(wc -l <"$logs/clang-tidy.findings")
# A failing run without a parsed finding (crash, missing database entry) is a tool failure.
tidy_failed=0
if [ -s "$logs/tidy-failed" ] && [ "$tidy_findings" -eq 0 ]; then
  tidy_failed=1
fi

# 3. cppcheck on the same translation units (compile database), runtime/ only.
cppcheck_status=0
"$CPPCHECK" --project="$db" --file-filter="$root/runtime/*" -j "$jobs" --quiet \
  --enable=warning,style,performance,portability --inline-suppr \
  --suppressions-list="$root/scripts/cppcheck-suppressions.txt" --error-exitcode=1 \
  --template='{file}:{line}:{column}: {severity}: {message} [{id}]' >"$logs/cppcheck.log" 2>&1 || cppcheck_status=$?
t2=$(date +%s)
grep -E '^[^ ]+:[0-9]+:[0-9]+: [a-z]+: .*\[[^]]+\]$' "$logs/cppcheck.log" |
  sed "s|^$root/||" | LC_ALL=C sort -u >"$logs/cppcheck.findings" || true
cppcheck_findings=$(wc -l <"$logs/cppcheck.findings")
cppcheck_failed=0
if [ "$cppcheck_status" -ne 0 ] && [ "$cppcheck_findings" -eq 0 ]; then
  cppcheck_failed=1
fi

# 4. Report.
if [ "$tidy_findings" -gt 0 ]; then
  echo "== clang-tidy findings"
  cat "$logs/clang-tidy.findings"
fi
if [ "$cppcheck_findings" -gt 0 ]; then
  echo "== cppcheck findings"
  cat "$logs/cppcheck.findings"
fi
if [ "$tidy_failed" -ne 0 ]; then
  echo "== clang-tidy failed without a finding:"
  cat "$logs/clang-tidy.log"
fi
if [ "$cppcheck_failed" -ne 0 ]; then
  echo "== cppcheck failed without a finding:"
  cat "$logs/cppcheck.log"
fi
end=$(date +%s)
echo "== static analysis of runtime/: ${#sources[@]} sources + ${#headers[@]} headers checked"
printf '   clang-tidy  %3d findings  %4d s  (%s, %d jobs)\n' "$tidy_findings" $((t1 - t0)) "$("$CLANG_TIDY" --version | grep -o 'version [0-9.]*')" "$jobs"
printf '   cppcheck    %3d findings  %4d s  (%s)\n' "$cppcheck_findings" $((t2 - t1)) "$("$CPPCHECK" --version)"
printf '   total       %3d findings  %4d s  (logs: %s)\n' $((tidy_findings + cppcheck_findings)) $((end - start)) "${logs#"$root"/}"

if [ "$tidy_failed" -ne 0 ] || [ "$cppcheck_failed" -ne 0 ]; then
  exit 2
fi
if [ $((tidy_findings + cppcheck_findings)) -ne 0 ]; then
  exit 1
fi
exit 0
