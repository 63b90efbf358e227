#!/usr/bin/env bash
# Fails (exit 1, naming the files) when a C++ file tracked by git is not formatted as
# .clang-format says. Run `clang-format -i FILE` (or `git clang-format` on a change) to fix.
# clang-format comes from Debian's clang-format package (14 on Debian 12; deploy/install-deps.sh).
#
#   tools/check_format.sh [REPO_ROOT]
set -euo pipefail
root="${1:-$(cd "$(dirname "$0")/.." && pwd)}"
cd "$root"
command -v clang-format > /dev/null || { echo "check_format: clang-format not found" >&2; exit 2; }
if git rev-parse --is-inside-work-tree > /dev/null 2>&1; then
  mapfile -t files < <(git ls-files '*.cpp' '*.h' '*.inl')
else  # a tree without its .git: the source folders
  mapfile -t files < <(find util core proto net worker coordinator app tests bench \
                         \( -name '*.cpp' -o -name '*.h' -o -name '*.inl' \) -type f | sort)
fi
bad=()
for f in "${files[@]}"; do
  clang-format --dry-run --Werror "$f" > /dev/null 2>&1 || bad+=("$f")
done
if [ ${#bad[@]} -gt 0 ]; then
  echo "check_format: ${#bad[@]} of ${#files[@]} files differ from .clang-format ($(clang-format --version)):"
  printf '  %s\n' "${bad[@]}"
  echo "  fix with: clang-format -i FILE"
  exit 1
fi
echo "check_format: OK (${#files[@]} files)"
