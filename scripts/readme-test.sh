#!/usr/bin/env bash
# The README's walkthrough against a release binary: every block marked
# `<!-- readme-test -->` is run and its output compared with what the README shows
# (scripts/readme_test.py says how: numbers to 1e-6 relative, job ids and `…` masked).
#
#   scripts/readme-test.sh [BINARY]        # default ./target/release/grasp-force
#
# Needs curl and jq (the walkthrough's tools; jq is installed with apt when missing).
# The venv .venv-python, shared with the Python client's tests and the proxy test (their
# pinned requirements and this checkout's client, for the planner's Python block;
# scripts/setup-lib.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup-lib.sh

binary=$(realpath -m "${1:-./target/release/grasp-force}")
[ -x "$binary" ] || { echo "no grasp-force binary at $binary" >&2; exit 1; }
if ! command -v jq >/dev/null; then
  # Debian's jq, as scripts/proxy.sh installs nginx.
  apt_install jq
fi
for tool in curl jq; do
  command -v "$tool" >/dev/null || { echo "the README's walkthrough needs $tool" >&2; exit 1; }
done
venv=$(realpath -m "${README_VENV:-$PYTHON_VENV}")

python_venv "$venv" "${PYTHON_REQUIREMENTS[@]}"
client_into "$venv"

"$venv/bin/python" scripts/readme_test.py "$binary" README.md
