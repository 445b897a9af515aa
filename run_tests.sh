#!/usr/bin/env bash
# The project's test command: pytest over every package's test/ and tests/ (see pytest.ini),
# inside the environment made by ./setup.sh. Extra arguments go to pytest.
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$ROOT"
. ./env.sh
exec python -m pytest "$@"
