#!/usr/bin/env bash
# Build the libFuzzer target fuzz/api_fuzz.c against target/release/libdlsm.a (the C side with
# -fsanitize=fuzzer,address,undefined) and run it for <seconds> (default 60) over a copy of the
# seed corpus fuzz/corpus/. Exits non-zero on any finding (crash, abort, sanitizer report,
# leak, a thread left after every handle is freed, an input over FUZZ_TIMEOUT seconds (default
# 1), an allocation over 2 GB); the reproducer is written to fuzz/crashes/ (crash-*, timeout-*,
# oom-*, leak-*). The last line of the log is libFuzzer's
# final "stat" summary; the log is fuzz/out/fuzz.log.
#   fuzz/run.sh 600                 # ten minutes
#   FUZZ_JOBS=2 fuzz/run.sh 60      # two processes
#   FUZZ_RUST_COVERAGE=1 fuzz/run.sh 600   # the library's own branches guide the fuzzer
#   fuzz/run.sh repro fuzz/crashes/crash-...   # run one input
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-60}"
CC="${FUZZ_CC:-clang}"
command -v "$CC" >/dev/null || { echo "fuzz: $CC not found (apt-get install clang libclang-rt-14-dev)" >&2; exit 1; }
mkdir -p fuzz/out fuzz/crashes
lib=target/release/libdlsm.a
if [ "${FUZZ_RUST_COVERAGE:-0}" = 1 ]; then
  # The library itself instrumented for libFuzzer's coverage (SanitizerCoverage through rustc's
  # LLVM, as cargo-fuzz does): the fuzzer then steers by the library's branches, not only the
  # harness's. A second release build in target/fuzz/ (host tools stay uninstrumented: --target).
  host=$(rustc -vV | sed -n 's/^host: //p')
  RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=3 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares" \
    CARGO_TARGET_DIR=target/fuzz cargo build --release --lib -q --target "$host"
  lib=target/fuzz/$host/release/libdlsm.a
elif [ "${FUZZ_SKIP_CARGO:-0}" != 1 ]; then
  cargo build --release --lib -q
fi
exe=fuzz/out/api_fuzz
"$CC" -g -O1 -fno-omit-frame-pointer -fsanitize=fuzzer,address,undefined \
  -fno-sanitize-recover=undefined ${FUZZ_CFLAGS:-} \
  -Iinclude fuzz/api_fuzz.c "$lib" -lpthread -ldl -lm -o "$exe"
# Rust's own leak-free teardown of thread-locals; libFuzzer's -detect_leaks checks the rest.
export ASAN_OPTIONS="${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1:allocator_may_return_null=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
if [ "$secs" = repro ]; then
  shift
  exec "$exe" -timeout="${FUZZ_TIMEOUT:-1}" -rss_limit_mb=2048 "$@"
fi
work=fuzz/out/corpus
mkdir -p "$work"
cp -n fuzz/corpus/* "$work"/ 2>/dev/null || true
set +e
"$exe" -max_total_time="$secs" -timeout="${FUZZ_TIMEOUT:-1}" -rss_limit_mb=2048 -malloc_limit_mb=2048 \
  -max_len=4096 -print_final_stats=1 -artifact_prefix=fuzz/crashes/ \
  ${FUZZ_JOBS:+-jobs=$FUZZ_JOBS -workers=$FUZZ_JOBS} "$work" fuzz/corpus >fuzz/out/fuzz.log 2>&1
rc=$?
set -e
grep -E "^#[0-9]+.*(DONE|cov:)" fuzz/out/fuzz.log | tail -1 || true
grep -E "^stat::" fuzz/out/fuzz.log || true
if [ $rc -ne 0 ]; then
  echo "fuzz: libFuzzer exited with $rc: a finding; see fuzz/out/fuzz.log and fuzz/crashes/" >&2
  grep -E "ERROR|SUMMARY|panicked|Test unit written" fuzz/out/fuzz.log | head -20 >&2 || true
fi
exit $rc
