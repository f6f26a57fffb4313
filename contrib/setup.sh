#!/bin/bash
# Sable's setup on a fresh Debian 12 machine: installs what is missing (apt),
# builds Sable in Release with ccache, then
#   setup.sh run    runs the default case (prm/rotating_drum), or
#   setup.sh test   runs the fast test suite (ctest -L fast).
# The build goes to build/ in the clone; SABLE_BUILD_DIR moves it.
set -euo pipefail
mode=${1:-run}
case "$mode" in run|test|build) ;; *)
  echo "usage: $0 [run|test|build]" >&2; exit 2;;
esac
top=$(cd "$(dirname "$0")/.." && pwd)
build=${SABLE_BUILD_DIR:-$top/build}

packages="libdeal.ii-dev coinor-libipopt-dev numdiff python3-matplotlib ccache
          cmake g++ make pkg-config"
missing=""
for p in $packages; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" ||
    missing="$missing $p"
done
if [ -n "$missing" ]; then
  echo "Sable setup: installing$missing"
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq \
    --no-install-recommends $missing
fi

# mpirun refuses root unless told; ccache hits across clones with a base dir
# and without hashing the build directory (deal.II's release flags carry -g,
# and with -g ccache hashes the working directory by default).
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export CCACHE_BASEDIR="$top"
export CCACHE_NOHASHDIR=1
export OMPI_MCA_rmaps_base_oversubscribe=1

cmake -S "$top" -B "$build" -DCMAKE_BUILD_TYPE=Release > "$build.cmake.log" 2>&1 ||
  { cat "$build.cmake.log"; exit 1; }
cmake --build "$build" -j2

case "$mode" in
  run)
    mkdir -p "$top/runs"
    cd "$top/runs"
    "$build/sable" "$top/prm/rotating_drum/rotating_drum.prm"
    echo "Sable setup: results in $top/runs/output-rotating-drum"
    ;;
  test)
    cd "$build"
    ctest -L fast -j2 --output-on-failure
    ;;
esac
