#!/usr/bin/env bash
# The test command: set-up, configure (warnings are errors), build, and the whole CTest suite.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
"$root/scripts/build.sh" -DCPO_BUILD_TESTS=ON -DCPO_WERROR=ON
cd "${CPO_BUILD_DIR:-$root/build}"
ctest --output-on-failure -j "$(nproc)" "$@"
