#!/usr/bin/env bash
# The whole test suite from a fresh clone: set-up, lint, type check, generated-code checks,
# then pytest (core, nodes over DDS, command line, bag replay). Extra arguments go to pytest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
cd "$root"
bin="$root/.venv/bin"
echo "== ruff" && "$bin/ruff" check src tests tools benchmarks
echo "== mypy" && "$bin/mypy"
echo "== pytest" && "$bin/python" -m pytest "$@"
