#!/usr/bin/env bash
# Install what safeland needs (Debian 12 packages) and build it.
#   scripts/setup.sh              release build in build/
#   scripts/setup.sh --sanitize   AddressSanitizer + UndefinedBehaviorSanitizer build in build-asan/
#   scripts/setup.sh --fuzz       libFuzzer targets (clang, ASan + UBSan) in build-fuzz/ (scripts/fuzz.sh runs them)
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(build-essential cmake ninja-build ccache pkg-config
  libopencv-dev libeigen3-dev libpcl-dev liboctomap-dev libyaml-cpp-dev
  libboost-dev libboost-filesystem-dev libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev libspdlog-dev libfmt-dev nlohmann-json3-dev
  libssl-dev  # SHA-256 for MAVLink message signing
  libjpeg62-turbo-dev libpng-dev libexif-dev  # framework/src/image_io.cpp decodes JPEG and PNG itself
  ffmpeg chromium python3-jsonschema
  python3-distributed procps  # scripts/study-dask.py and its test: a Dask scheduler and workers
  gstreamer1.0-plugins-base gstreamer1.0-plugins-good)  # the live source's camera test: videotestsrc, appsink
# The fuzz build: clang and its runtimes (libFuzzer, ASan, UBSan: libclang_rt.fuzzer-x86_64.a).
if [ "${1:-}" = "--fuzz" ]; then PACKAGES+=(clang-14 libclang-rt-14-dev); fi

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# Slurm for the cluster-study test (a throwaway single-node cluster); optional: where it cannot be
# installed the test skips with a message.
if ! dpkg-query -W -f='${Status}' slurm-wlm 2>/dev/null | grep -q "install ok installed" ||
   ! dpkg-query -W -f='${Status}' munge 2>/dev/null | grep -q "install ok installed"; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null 2>&1 ||
    echo "setup: slurm-wlm could not be installed; the Slurm study test will skip"
fi

# The independent MAVLink peer of the codec tests: node-mavlink, pinned by
# tests/mavlink_peer/package-lock.json, installed into that folder. Without it those tests skip.
peer=tests/mavlink_peer
if command -v node >/dev/null 2>&1 && command -v npm >/dev/null 2>&1; then
  if [ ! -f "$peer/node_modules/node-mavlink/package.json" ] ||
     [ "$peer/package-lock.json" -nt "$peer/node_modules/.package-lock.json" ]; then
    if ! (cd "$peer" && npm ci --no-audit --no-fund --loglevel=error --fetch-retries=1 \
            --fetch-timeout=30000 >/dev/null 2>&1); then
      echo "setup: npm could not install $peer (is the npm registry reachable?); the MAVLink peer tests will skip"
    fi
  fi
else
  echo "setup: node and npm not found; the MAVLink peer tests (node-mavlink) will skip"
fi

build_dir=build
cmake_args=(-G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo)
if [ "${1:-}" = "--sanitize" ]; then
  build_dir=build-asan
  cmake_args+=(-DSAFELAND_SANITIZE=ON -DSAFELAND_BUILD_BENCHMARKS=OFF)
elif [ "${1:-}" = "--fuzz" ]; then
  # Only what the fuzz targets read: the framework, the MAVLink codec, the plugins of configs/paper.yaml
  # (their schemas are what the pipeline loader validates against), and replay.
  build_dir=build-fuzz
  cmake_args+=(-DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 -DSAFELAND_FUZZ=ON
    -DSAFELAND_BUILD_TESTS=OFF -DSAFELAND_BUILD_BENCHMARKS=OFF
    "-DSAFELAND_ONLY_PLUGINS=sim_scene;canny_plz;terrain;motion_tracker;quadrant_grid;decision;jsonl_sink;overlay_video;replay")
fi
# ccache keyed on paths relative to the checkout, so a fresh clone elsewhere reuses the cache.
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
cmake -S . -B "$build_dir" "${cmake_args[@]}" >/dev/null
build_target=(); [ "$build_dir" = build-fuzz ] && build_target=(--target safeland_fuzz_all)
cmake --build "$build_dir" -j"$(nproc)" "${build_target[@]}"
echo "setup: built in $build_dir/"
