#!/usr/bin/env bash
# Times xpdcs-dynamics against Pinocchio 4.1 (PyPI's libpinocchio, with its headers) in one
# process: ./tools/pinocchio-pair/run.sh [ROBOT.urdf...]. Not part of CI; needs g++ and pip.
# Pinocchio is compiled -O3 -march=native; xpdcs as the workspace's release profile builds it
# (generic x86-64), unless RUSTFLAGS says otherwise.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$here/../.."
work="${PAIR_DIR:-$root/target/pinocchio-pair}"
mkdir -p "$work"

if [ ! -x "$work/venv/bin/python" ]; then
  python3 -m venv "$work/venv"
  "$work/venv/bin/pip" install --quiet --disable-pip-version-check libpinocchio==4.1.0 cmeel-eigen cmeel-urdfdom-headers
fi
prefix="$(ls -d "$work"/venv/lib/python3*/site-packages/cmeel.prefix)"

cargo build --release --quiet --manifest-path "$here/Cargo.toml" --target-dir "$work/cargo"
flags=(-std=c++17 -DNDEBUG -w -DPINOCCHIO_WITH_URDFDOM -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3
  -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0 -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0
  -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30
  -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12
  -I"$prefix/include" -I"$prefix/include/eigen3" -I"$prefix/include/urdfdom_headers")
libs=(-L"$prefix/lib" -Wl,-rpath,"$prefix/lib" -lboost_serialization)
# Pinocchio's URDF parser is a library built for generic x86-64: the program that calls it is
# built the same way, and hands the model over as text to the timed program, which is built
# for this CPU (Eigen objects of the two builds differ in alignment and cannot be shared).
[ "$work/urdf_to_text" -nt "$here/urdf_to_text.cpp" ] ||
  g++ -O2 "${flags[@]}" "$here/urdf_to_text.cpp" "${libs[@]}" -lpinocchio_parsers \
    -lpinocchio_default -lurdfdom_model -o "$work/urdf_to_text"
[ "$work/pair.o" -nt "$here/pair.cpp" ] ||
  g++ -O3 -march=native "${flags[@]}" -c "$here/pair.cpp" -o "$work/pair.o"
g++ "$work/pair.o" "$work/cargo/release/libxpdcs_pinocchio_pair.a" "${libs[@]}" -lpthread -ldl -lm \
  -o "$work/pair"

if [ $# -eq 0 ]; then
  set -- "$root/configs/robots/planar3.urdf" "$root/configs/robots/puma560.urdf"
fi
pairs=()
for urdf in "$@"; do
  [ -f "$urdf" ] || { echo "run.sh: no such URDF file: $urdf" >&2; exit 2; }
  text="$work/$(basename "$urdf" .urdf).pinocchio.txt"
  "$work/urdf_to_text" "$urdf" "$text"
  pairs+=("$urdf" "$text")
done
"$work/pair" "${pairs[@]}"
