#!/usr/bin/env bash
# The test command (what CI runs): installs missing packages, builds (Release), runs the whole suite.
# Usage: scripts/test.sh [ctest args...]     e.g. scripts/test.sh -R test_core
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
"$ROOT/scripts/install_deps.sh"
"$ROOT/scripts/build.sh"
cd "${SW_BUILD_DIR:-$ROOT/build}"
ctest --output-on-failure -j "${SW_TEST_JOBS:-2}" "$@"
