#!/usr/bin/env bash
# Configures SRC in BUILD_DIR with AddressSanitizer and UndefinedBehaviorSanitizer
# (WARPCUBES_SANITIZE, RelWithDebInfo), builds it and runs the whole ctest suite, halting on the
# first error. Leak detection is on where LeakSanitizer works (it needs ptrace, which some
# containers forbid); the script says when it had to turn it off. JOBS (default 2) sets the
# parallelism of the build and the tests.
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "usage: $0 SRC BUILD_DIR" >&2
  exit 2
fi
src=$1
build=$2
jobs=${JOBS:-2}
start=$(date +%s)
# The Python module is left out: /usr/bin/python3 cannot load a sanitized extension unless the
# sanitizer runtime is preloaded into the interpreter.
cmake -S "$src" -B "$build" -DWARPCUBES_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo -DWARPCUBES_BUILD_PYTHON=OFF
cmake --build "$build" -j"$jobs"

leaks=1
probe=$(ASAN_OPTIONS=detect_leaks=1 "$build/warpcubes" --version 2>&1 || true)
if printf '%s' "$probe" | grep -q 'LeakSanitizer has encountered a fatal error'; then
  echo "$0: LeakSanitizer does not work here (no ptrace?); running without leak detection" >&2
  leaks=0
fi
export ASAN_OPTIONS="halt_on_error=1:abort_on_error=1:detect_leaks=$leaks:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1"
export LSAN_OPTIONS="suppressions=$(cd "$src" && pwd)/tests/scripts/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="halt_on_error=1:abort_on_error=1:print_stacktrace=1"
export WARPCUBES_SANITIZED=1
ctest --test-dir "$build" --output-on-failure -j"$jobs" --timeout 1800
echo "$0: sanitized suite passed in $(( $(date +%s) - start )) s"
