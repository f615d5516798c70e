#!/usr/bin/env bash
# The Python client's tests (clients/python/tests, pytest) against a release binary. The
# tests start their own servers on free loopback ports (an open one and one with a
# token) and stop them at the end.
#
#   scripts/python-client.sh [BINARY]      # default ./target/release/grasp-force
#   PYTEST_ARGS='-k score' scripts/python-client.sh BINARY
#
# A venv of its own, .venv-python-client (rebuilt when the pinned requirements change),
# gets the pinned tools and this checkout's package, installed as a user would:
# `pip install ./clients/python`.
set -euo pipefail
cd "$(dirname "$0")/.."

binary=$(realpath -m "${1:-./target/release/grasp-force}")
[ -x "$binary" ] || { echo "no grasp-force binary at $binary" >&2; exit 1; }
venv=$(realpath -m "${PYTHON_CLIENT_VENV:-.venv-python-client}")
requirements=scripts/python-client-requirements.txt
export PIP_DISABLE_PIP_VERSION_CHECK=1 PYTHONDONTWRITEBYTECODE=1

if ! cmp -s "$requirements" "$venv/requirements.txt" 2>/dev/null; then
  rm -rf "$venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet -r "$requirements"
  cp "$requirements" "$venv/requirements.txt"
fi
# The package as this checkout has it, every run (its version does not change with its
# code, so pip would keep an older build); its dependencies are the pinned ones above.
"$venv/bin/pip" install --quiet --force-reinstall --no-deps ./clients/python
"$venv/bin/pip" check
"$venv/bin/python" -c 'import grasp_force_client, httpx; print("grasp-force-client", grasp_force_client.__version__, "on httpx", httpx.__version__)'

cd clients/python
# shellcheck disable=SC2086
GRASP_FORCE_BIN="$binary" "$venv/bin/python" -m pytest -p no:cacheprovider -ra ${PYTEST_ARGS:-} tests
