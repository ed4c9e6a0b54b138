#!/bin/sh
# CI stage: the clang sanitizer tree (preset `fuzz`: ASan + UBSan, every library instrumented for
# libFuzzer). Builds the harnesses of tests/fuzz and the threaded, socket-facing test suites in it,
# runs each harness FUZZ_SECONDS (default 60) from its seed corpus and its regressions, then
# test_cell and test_drivers under the same sanitizers. Fails on the first crash, leak or
# sanitizer report.
#
# A crash leaves its input in build-fuzz/fuzz/<harness>/findings/ (and prints it in base64 at the
# end of the log, for a CI run whose tree is gone): copy it into
# tests/fuzz/regressions/<harness>/ (a test case kept forever; fuzz.<harness>.Replay replays it in
# every build) and fix the code. New inputs the fuzzer finds go to build-fuzz/fuzz/<harness>/corpus,
# never into the repository.
#
# FUZZ_SECONDS=10 sh tests/fuzz/ci-fuzz.sh   a quick local run; FUZZ_TESTS=0 skips the test suites;
# FUZZ_HARNESSES="modbus" picks harnesses; FUZZ_ARGS adds libFuzzer options (FUZZ_ARGS=
# -rss_limit_mb=1 makes a harness "crash" out of memory, to see the failure path).
set -eu
cd "$(dirname "$0")/../.."
seconds=${FUZZ_SECONDS:-60}
run_tests=${FUZZ_TESTS:-1}
harnesses=${FUZZ_HARNESSES:-modbus dataset config}
extra=${FUZZ_ARGS:-}

targets=""
for h in $harnesses; do targets="$targets fuzz_$h"; done
[ "$run_tests" = 1 ] && targets="$targets test_cell test_drivers"

cmake --preset fuzz >/dev/null
# shellcheck disable=SC2086
cmake --build --preset fuzz --target $targets >/dev/null

export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0
export UBSAN_OPTIONS=print_stacktrace=1
for h in $harnesses; do
  work=build-fuzz/fuzz/$h
  rm -rf "$work"
  mkdir -p "$work/corpus" "$work/findings"
  echo "fuzz_$h: ${seconds} s"
  # The first directory receives new inputs; the repository's are only read.
  # shellcheck disable=SC2086
  if ! build-fuzz/bin/fuzz_"$h" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
      -print_final_stats=1 -artifact_prefix="$work/findings/" $extra \
      "$work/corpus" "tests/fuzz/corpus/$h" "tests/fuzz/regressions/$h" \
      >"$work/log.txt" 2>&1; then
    tail -n 60 "$work/log.txt"
    echo "fuzz_$h found a crash: $(ls "$work/findings")" >&2
    echo "keep it: cp $work/findings/* tests/fuzz/regressions/$h/" >&2
    # The CI log alone must carry the reproducer (the build tree may be gone): each input, base64.
    for f in "$work/findings"/*; do
      [ -f "$f" ] || continue
      echo "--- $f ($(wc -c <"$f") bytes), base64; restore with: base64 -d >tests/fuzz/regressions/$h/$(basename "$f")" >&2
      head -c 65536 "$f" | base64 >&2
    done
    exit 1
  fi
  grep -E "^(stat::number_of_executed_units|stat::average_exec_per_sec|stat::new_units_added)" \
    "$work/log.txt" | sed "s/^/  fuzz_$h /"
done

if [ "$run_tests" = 1 ]; then
  build-fuzz/bin/test_cell --gtest_brief=1
  build-fuzz/bin/test_drivers --gtest_brief=1
fi
