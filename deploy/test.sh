#!/usr/bin/env bash
# The whole test suite: install the packages, build with the ci preset (optimised, asserts
# on, warnings are errors), run every Catch2 test through CTest and the Python tool tests.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install-deps.sh
# Real scenes live outside the repository; tests that need them find them here.
if [ -z "${LUMENFARM_ASSETS:-}" ] && [ -d ../shared/scenes ]; then
  export LUMENFARM_ASSETS="$(cd ../shared/scenes && pwd)"
fi
# Dependencies run one way (README.md, "Layout"); checked before anything is compiled.
python3 tools/check_layers.py
cmake --preset ci > /dev/null
cmake --build --preset ci
# Debian's python3 has the python3-numpy that install-deps.sh installs; a python3 earlier in
# PATH (pyenv, a virtual environment) may lack it and would skip the numpy tests.
py=python3
if [ -x /usr/bin/python3 ]; then py=/usr/bin/python3; fi
for t in tests/tools/test_*.py; do
  [ -e "$t" ] || continue
  echo "== $t"
  "$py" "$t"
done
ctest --preset ci -j "$(nproc)"
