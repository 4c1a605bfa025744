#!/usr/bin/env bash
# Runs every libFuzzer harness built in BUILD_DIR/fuzz (or those named) for SECONDS each, one after
# the other.
# Builds nothing: configure and build first, e.g.
#   CXX=clang++-14 cmake -S . -B build-fuzz -DWARPCUBES_FUZZ=ON -DWARPCUBES_BUILD_TESTS=OFF \
#       -DCMAKE_BUILD_TYPE=RelWithDebInfo && cmake --build build-fuzz --target fuzzers
# The random seed is fixed (FUZZ_SEED, default 1), so that a run repeats the inputs of an earlier one
# of the same length. Seeds come from tests/fuzz/corpus/<harness> (not modified); new inputs go to
# BUILD_DIR/fuzz-work/<harness>; crash, timeout and leak reproducers are kept in
# BUILD_DIR/fuzz-crashes/<harness>/. Exits 1 when any harness finds one.
set -uo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 BUILD_DIR SECONDS [HARNESS...]   (HARNESS e.g. read_vdb; default: all)" >&2
  exit 2
fi
build=$(cd "$1" && pwd)
seconds=$2
shift 2
src=$(cd "$(dirname "$0")/../.." && pwd)
shopt -s nullglob
harnesses=("$build"/fuzz/fuzz_*)
if [ $# -gt 0 ]; then
  harnesses=()
  for name in "$@"; do harnesses+=("$build/fuzz/fuzz_$name"); done
fi
if [ ${#harnesses[@]} -eq 0 ]; then
  echo "$0: no harnesses in $build/fuzz (configure with -DWARPCUBES_FUZZ=ON and build target fuzzers)" >&2
  exit 2
fi
# allocator_may_return_null and max_allocation_size_mb: an allocation over 2 GiB fails and the reader
# harnesses' operator new throws std::bad_alloc (tests/fuzz/throwing_new.hpp), as it would for a user
# on a smaller machine; a reader must turn one that a lying header caused into an InputError.
export ASAN_OPTIONS=${ASAN_OPTIONS:-halt_on_error=1:detect_leaks=1:allocator_may_return_null=1:max_allocation_size_mb=2048}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
# The same leak suppressions as the sanitized suite (a third-party codec's strdup).
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$src/tests/scripts/lsan.supp:print_suppressions=0}
failed=0
for exe in "${harnesses[@]}"; do
  name=$(basename "$exe")
  name=${name#fuzz_}
  seeds="$src/tests/fuzz/corpus/$name"
  work="$build/fuzz-work/$name"
  crashes="$build/fuzz-crashes/$name"
  mkdir -p "$work" "$crashes"
  log="$build/fuzz-work/$name.log"
  # Inputs up to 4 KiB; a DICOM series or a VDB file (about 10 KiB for one leaf) needs more.
  case $name in
    read_dcm | read_dcmdir) max_len=16384 ;;
    read_vdb) max_len=32768 ;;
    *) max_len=4096 ;;
  esac
  dirs=("$work")
  [ -d "$seeds" ] && dirs+=("$seeds")
  "$exe" -seed="${FUZZ_SEED:-1}" -max_total_time="$seconds" -max_len=$max_len -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$crashes/" "${dirs[@]}" >"$log" 2>&1
  rc=$?
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$')
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$')
  if [ $rc -ne 0 ]; then
    echo "FAIL $name (exit $rc): reproducers in $crashes, log $log"
    grep -m 5 -E 'ERROR|SUMMARY|extract_fuzzer:|unexpected exception' "$log" | sed 's/^/  /'
    failed=1
  else
    echo "ok   $name: ${execs:-?} runs, ${rate:-?} per second"
  fi
done
exit $failed
