#!/bin/sh
# Fuzzes grainflow's input readers (fuzz/fuzz_input.cpp) with libFuzzer for SECONDS seconds:
#   tools/fuzz.sh SECONDS
# Builds the harness with clang (ASan + UBSan + libFuzzer) in $GRAINFLOW_FUZZ_BUILD (default
# /tmp/build-fuzz), seeds it with fuzz/corpus/ (read only: new inputs go to BUILD/corpus) and the
# dictionary fuzz/grainflow.dict. Exits non-zero on a crash, a leak, a sanitizer report or a
# hang; the input that did it is saved as BUILD/artifacts/crash-* (or leak-, timeout-, oom-) and
# can be replayed with: BUILD/fuzz/grainflow_fuzz_input BUILD/artifacts/crash-...
set -eu
secs=${1:?usage: tools/fuzz.sh SECONDS}
case $secs in *[!0-9]*|'') echo "tools/fuzz.sh: SECONDS must be a whole number, not '$secs'" >&2; exit 2 ;; esac
src=$(cd "$(dirname "$0")/.." && pwd)
build=${GRAINFLOW_FUZZ_BUILD:-/tmp/build-fuzz}

# The project's build dependencies, then clang with its fuzzer/sanitizer runtimes and OpenMP.
"$src/tools/setup.sh"
missing=""
for p in clang-14 libclang-rt-14-dev libomp-14-dev; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "fuzz: installing$missing"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing >/dev/null
fi
cxx=$(command -v clang++-14 || command -v clang++)

cmake -S "$src" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER="$cxx" \
  -DGRAINFLOW_WITH_FUZZ=ON -DGRAINFLOW_WITH_TESTS=OFF >/dev/null
cmake --build "$build" --target grainflow_fuzz_input -j2

mkdir -p "$build/corpus" "$build/artifacts"
echo "fuzz: running for $secs s (corpus $build/corpus + $src/fuzz/corpus)"
# One process, inputs up to 8 KiB, 10 s per input at most; leaks are reported too.
"$build/fuzz/grainflow_fuzz_input" -max_total_time="$secs" -max_len=8192 -timeout=10 -rss_limit_mb=2048 \
  -dict="$src/fuzz/grainflow.dict" -artifact_prefix="$build/artifacts/" -print_final_stats=1 \
  "$build/corpus" "$src/fuzz/corpus"
