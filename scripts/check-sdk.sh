#!/usr/bin/env bash
# SDK check (CI, after the tests): install a build into a fresh temporary prefix, build the example
# plugin (examples/custom_detector) and the template (sdk/template) out of tree against it, run
# their tests, install the example into the prefix, check that the installed `safeland plugins`
# lists it, run the installed contract suite (`safeland contract`) on it, and run the example
# pipeline (beside canny_plz, on the simulator) with the installed `safeland run`.
#
#   scripts/check-sdk.sh [build-dir]    build-dir: default build/ (made by scripts/setup.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
build_dir=$(cd "${1:-build}" 2>/dev/null && pwd) || { echo "check-sdk: no build folder ${1:-build} (run scripts/setup.sh)" >&2; exit 2; }
[ -f "$build_dir/CMakeCache.txt" ] || { echo "check-sdk: $build_dir is not a CMake build folder" >&2; exit 2; }
jobs=$(nproc)
work=$(mktemp -d "${TMPDIR:-/tmp}/safeland-sdk.XXXXXX")
trap 'rm -rf "$work"' EXIT
prefix=$work/prefix
start=$SECONDS
step() { echo "check-sdk [$((SECONDS - start)) s]: $*"; }
fail() { echo "check-sdk: FAILED: $*" >&2; exit 1; }
# Show a step's log only when it fails.
quiet() {
  local log=$1; shift
  "$@" > "$log" 2>&1 || { cat "$log" >&2; fail "$*"; }
}
# Only what the prefix holds: no plugin folder from the environment.
unset SAFELAND_PLUGIN_PATH
export CCACHE_BASEDIR="$root" CCACHE_NOHASHDIR=1
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=0:abort_on_error=1}"

step "install $build_dir into $prefix"
quiet "$work/install.log" cmake --install "$build_dir" --prefix "$prefix"
for f in bin/safeland lib/libsafeland_framework.so lib/libsafeland_testing.a include/safeland/plugin.hpp \
         lib/cmake/safeland/safelandConfig.cmake lib/cmake/safeland/safelandConfigVersion.cmake \
         lib/cmake/safeland/SafelandPlugin.cmake; do
  [ -e "$prefix/$f" ] || fail "the install has no $f"
done

launcher=()
if command -v ccache > /dev/null; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
for project in examples/custom_detector sdk/template; do
  name=$(basename "$project")
  step "configure, build and test $project out of tree"
  quiet "$work/$name.configure.log" cmake -S "$project" -B "$work/$name" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_PREFIX_PATH="$prefix" "${launcher[@]}"
  quiet "$work/$name.build.log" cmake --build "$work/$name" -j"$jobs"
  ctest --test-dir "$work/$name" --output-on-failure -j"$jobs" --timeout 120 > "$work/$name.test.log" 2>&1 \
    || { cat "$work/$name.test.log" >&2; fail "tests of $project"; }
  grep -E "tests passed" "$work/$name.test.log"
done

step "install the example plugin into the prefix"
quiet "$work/example.install.log" cmake --install "$work/custom_detector" --prefix "$prefix"
"$prefix/bin/safeland" plugins > "$work/plugins.txt" 2> "$work/plugins.err" || { cat "$work/plugins.err" >&2; fail "safeland plugins"; }
grep -q '^safeland.detector.texture_zones ' "$work/plugins.txt" || { cat "$work/plugins.txt" >&2; fail "safeland plugins does not list safeland.detector.texture_zones"; }
grep -q "library: $prefix/.*/libsafeland_plugin_texture_zones.so" "$work/plugins.txt" \
  || fail "texture_zones is not loaded from the prefix"
# safeland_add_plugin wrote the manifest out of tree too, and the install put it beside the library.
manifest=$(find "$prefix" -name libsafeland_plugin_texture_zones.so.manifest.json | head -1)
[ -n "$manifest" ] || fail "the example plugin was installed without its manifest"
grep -q '"type_id": "safeland.detector.texture_zones"' "$manifest" || { cat "$manifest" >&2; fail "the manifest does not list texture_zones"; }
grep -q "manifest libsafeland_plugin_texture_zones.so.manifest.json" "$work/plugins.txt" \
  || fail "safeland plugins does not show the example plugin's manifest"
if grep -q "^warning:" "$work/plugins.err"; then cat "$work/plugins.err" >&2; fail "safeland plugins warned about the install"; fi
for needed in safeland.source.sim_scene safeland.detector.canny_plz safeland.sink.jsonl; do
  grep -q "^$needed " "$work/plugins.txt" || fail "the install has no $needed (needed by the example pipeline)"
done

if [ -x "$prefix/bin/safeland-contract" ]; then  # installed when safeland was built with its tests
  step "installed contract suite (safeland contract) on the example plugin"
  "$prefix/bin/safeland" contract --gtest_filter='*texture_zones*' > "$work/contract.log" 2>&1 \
    || { cat "$work/contract.log" >&2; fail "contract suite on texture_zones"; }
  grep -E "^\[  PASSED  \]" "$work/contract.log"
  grep -q "texture_zones" "$work/contract.log" || fail "the contract suite did not see texture_zones"
fi

step "run the example pipeline with the installed safeland"
out=$work/run
(cd "$work" && "$prefix/bin/safeland" run "$root/examples/custom_detector/pipeline.yaml" --max-frames 5 --out "$out" -q) \
  || fail "safeland run examples/custom_detector/pipeline.yaml exited with $?"
frames=$(wc -l < "$out/frames.jsonl")
[ "$frames" -eq 5 ] || fail "frames.jsonl has $frames lines, expected 5"
with_zones=$(grep -c '"texture.zones":{"error":"","type":"zones","valid":true' "$out/frames.jsonl" || true)
[ "$with_zones" -eq "$frames" ] || fail "texture.zones is valid in $with_zones of $frames frames"
grep -q '"canny.zones":{' "$out/frames.jsonl" || fail "no canny.zones stream beside it"
step "ok: example plugin built out of tree, listed, and run in a pipeline ($frames frames with texture.zones)"
