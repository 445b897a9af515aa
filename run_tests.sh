#!/usr/bin/env bash
# The project's test command: pytest over every package's test/ and tests/ (see pytest.ini).
# On first use (or when the set-up's inputs changed) it sets the workspace up itself
# (`./setup.sh --if-needed`, a fast no-op otherwise; its output goes to stderr).
# Extra arguments go to pytest, e.g. `./run_tests.sh -q` or `./run_tests.sh tests -x`.
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$ROOT"
./setup.sh --if-needed >&2
. ./env.sh
exec python -m pytest "$@"
