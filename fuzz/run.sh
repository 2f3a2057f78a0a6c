#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, ASan + UBSan) and fuzzes each: `fuzz/run.sh [RUNS] [TARGET...]`
# (default 1000000 runs of every target; the two OpenVDB targets run for FUZZ_SECONDS, default 3600). New inputs go to build-fuzz/corpus/TARGET, crashes to
# build-fuzz/crashes/; copy a crasher into fuzz/crashers/TARGET/ once it is fixed.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-1000000}
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(scene set frames points_csv points_vdb volume)

if ! command -v clang++ >/dev/null 2>&1 || ! ls /usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a >/dev/null 2>&1; then
  sudo=(); [ "$(id -u)" -eq 0 ] || sudo=(sudo)
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends clang libclang-rt-14-dev
fi
scripts/install-deps.sh
cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
  -DPYROCLAST_FUZZ=ON -DPYROCLAST_SANITIZE=address,undefined \
  -DPYROCLAST_TESTS=OFF -DPYROCLAST_BENCH=OFF -DPYROCLAST_CLI=OFF >/dev/null
cmake --build build-fuzz

mkdir -p build-fuzz/crashes
for t in "${targets[@]}"; do
  mkdir -p "build-fuzz/corpus/$t"
  args=(-runs="$runs" -timeout=10 -rss_limit_mb=3000 -print_final_stats=1
        -artifact_prefix="build-fuzz/crashes/$t-")
  case $t in
    scene|set) args+=(-dict=fuzz/scene.dict -max_len=8192) ;;
    frames) args+=(-max_len=256) ;;
    points_csv) args+=(-max_len=4096) ;;
    # OpenVDB leaks what it read before a damaged file throws (lsan.supp), so these run in
    # child processes (-fork) that end before the leaks add up, out-of-memory ones skipped: a
    # 20 kB file can describe gigabytes of nodes, which OpenVDB allocates before it checks.
    points_vdb|volume) args=(-fork=1 -ignore_ooms=1 -max_total_time="${FUZZ_SECONDS:-3600}" -timeout=10
                             -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="build-fuzz/crashes/$t-"
                             -max_len=32768) ;;
  esac
  echo "fuzz/run.sh: fuzz_$t, $runs runs" >&2
  UBSAN_OPTIONS=print_stacktrace=1 LSAN_OPTIONS=suppressions=fuzz/lsan.supp ASAN_OPTIONS=allocator_may_return_null=1 \
    "build-fuzz/fuzz/fuzz_$t" "${args[@]}" "build-fuzz/corpus/$t" "fuzz/corpus/$t"
done
