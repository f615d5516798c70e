#!/usr/bin/env bash
# The README's walkthrough against a release binary: every block marked
# `<!-- readme-test -->` is run and its output compared with what the README shows
# (scripts/readme_test.py says how: numbers to 1e-6 relative, job ids and `…` masked).
#
#   scripts/readme-test.sh [BINARY]        # default ./target/release/grasp-force
#
# Needs curl and jq (the walkthrough's tools; jq is installed with apt when missing). A venv of its own, .venv-readme (the
# Python client's pinned requirements, scripts/python-client-requirements.txt, and this
# checkout's client, for the planner's Python block).
set -euo pipefail
cd "$(dirname "$0")/.."

binary=$(realpath -m "${1:-./target/release/grasp-force}")
[ -x "$binary" ] || { echo "no grasp-force binary at $binary" >&2; exit 1; }
if ! command -v jq >/dev/null; then
  # Debian's jq, as scripts/proxy.sh installs nginx.
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq jq >/dev/null
fi
for tool in curl jq; do
  command -v "$tool" >/dev/null || { echo "the README's walkthrough needs $tool" >&2; exit 1; }
done
venv=$(realpath -m "${README_VENV:-.venv-readme}")
requirements=scripts/python-client-requirements.txt
export PIP_DISABLE_PIP_VERSION_CHECK=1 PYTHONDONTWRITEBYTECODE=1

if ! cmp -s "$requirements" "$venv/requirements.txt" 2>/dev/null; then
  rm -rf "$venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet -r "$requirements"
  cp "$requirements" "$venv/requirements.txt"
fi
"$venv/bin/pip" install --quiet --force-reinstall --no-deps ./clients/python

"$venv/bin/python" scripts/readme_test.py "$binary" README.md
