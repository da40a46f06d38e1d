#!/usr/bin/env bash
# Set up, build and fly the main job: the paper's pipeline on the default dynamic scenario.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
build/bin/safeland run configs/paper.yaml --out out/paper "$@"
