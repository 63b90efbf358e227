#!/usr/bin/env bash
# The whole test suite: install the packages, build with the ci preset (optimised, asserts
# on, warnings are errors), run every test through CTest: the Catch2 tests and the Python tool
# tests (tests/tools/test_*.py, one CTest test each, with the python3 that tests/tools/CMakeLists.txt
# chooses: Debian's, which has python3-numpy).
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install-deps.sh
# Real scenes live outside the repository; tests that need them find them here.
if [ -z "${LUMENFARM_ASSETS:-}" ] && [ -d ../shared/scenes ]; then
  export LUMENFARM_ASSETS="$(cd ../shared/scenes && pwd)"
fi
# Dependencies run one way (README.md, "Layout"); checked before anything is compiled.
python3 tools/check_layers.py
# Every C++ file as .clang-format says.
bash tools/check_format.sh
cmake --preset ci > /dev/null
cmake --build --preset ci
ctest --preset ci -j "$(nproc)"
