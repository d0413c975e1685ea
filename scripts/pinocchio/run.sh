#!/bin/sh
# rtarm vs Pinocchio on the PUMA 560: correctness (compare.py) and speed
# (rtarm's cargo bench, then Pinocchio's C++ bench.cpp right after, in one run).
#
#   scripts/pinocchio/run.sh [ARM_FILE]      (from the workspace root)
#
# Needs: python3 with `pin` (Pinocchio 4.1; its cmeel wheels ship the
# Pinocchio and Boost headers), Eigen 3 headers (apt-get install libeigen3-dev).
# Outputs go to $CARGO_TARGET_DIR/pinocchio (default target/pinocchio).
set -eu
arm=${1:-config/arms/puma560.toml}
target=${CARGO_TARGET_DIR:-target}
out=$target/pinocchio
mkdir -p "$out"
here=$(dirname "$0")
prefix=$(python3 -c 'import pinocchio; print(pinocchio.__file__.rsplit("/lib/python", 1)[0])')
eigen=${EIGEN_INCLUDE:-/usr/include/eigen3}

# 1. Correctness: Pinocchio from Python vs the rtarm CLI; writes the model file.
cargo build --release -q -p rtarm-cli
python3 "$here/compare.py" --arm "$arm" --rtarm "$target/release/rtarm" --emit "$out/model.txt"

# 2. Build bench.cpp header-only (every algorithm compiled here, with these flags):
#    -march=native as asked, and the x86-64 baseline rtarm's release build uses.
flags="-std=c++17 -O3 -DNDEBUG -I$prefix/include -I$eigen -DBOOST_MPL_LIMIT_LIST_SIZE=30
  -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12"
#    (About 3 min each on 2 cores; skipped when the binary is newer than bench.cpp.)
[ "$out/bench-native" -nt "$here/bench.cpp" ] || g++ $flags -march=native "$here/bench.cpp" -o "$out/bench-native"
[ "$out/bench-baseline" -nt "$here/bench.cpp" ] || g++ $flags "$here/bench.cpp" -o "$out/bench-baseline"

# 3. Speed: rtarm, then Pinocchio straight after, $ROUNDS times (default 5)
#    so that a change of load hits both; the tables give median and minimum per entry.
rounds=${ROUNDS:-5}
rm -f "$out"/*.jsonl
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
for _ in $(seq "$rounds"); do
  cargo bench -q -p rtarm-tests --bench dynamics -- --json >>"$out/rtarm.jsonl"
  "$out/bench-native" "$out/model.txt" >>"$out/pinocchio-native.jsonl"
  "$out/bench-baseline" "$out/model.txt" >>"$out/pinocchio-baseline.jsonl"
done
echo "load after:  $(cut -d' ' -f1-3 /proc/loadavg)"

python3 "$here/table.py" "$out" "$arm"
