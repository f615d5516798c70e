#!/usr/bin/env bash
# The Python client's tests (clients/python/tests, pytest) against a release binary. The
# tests start their own servers on free loopback ports (an open one and one with a
# token) and stop them at the end.
#
#   scripts/python-client.sh [BINARY]      # default ./target/release/grasp-force
#   PYTEST_ARGS='-k score' scripts/python-client.sh BINARY
#
# The venv .venv-python, shared with the README test and the proxy test (made anew when
# their pinned requirements change: scripts/setup-lib.sh), gets the pinned tools and
# this checkout's package, installed as a user would: `pip install ./clients/python`.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup-lib.sh

binary=$(realpath -m "${1:-./target/release/grasp-force}")
[ -x "$binary" ] || { echo "no grasp-force binary at $binary" >&2; exit 1; }
venv=$(realpath -m "${PYTHON_CLIENT_VENV:-$PYTHON_VENV}")

python_venv "$venv" "${PYTHON_REQUIREMENTS[@]}"
# The package as this checkout has it (installed again whenever its files change: its
# version does not change with its code); its dependencies are the pinned ones above.
client_into "$venv"
"$venv/bin/pip" check
"$venv/bin/python" -c 'import grasp_force_client, httpx; print("grasp-force-client", grasp_force_client.__version__, "on httpx", httpx.__version__)'

cd clients/python
# shellcheck disable=SC2086
GRASP_FORCE_BIN="$binary" "$venv/bin/python" -m pytest -p no:cacheprovider -ra ${PYTEST_ARGS:-} tests
