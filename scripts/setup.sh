#!/usr/bin/env bash
# Sets up every tool the steps of .ci/run after the build run on, all at once: the venvs
# (schemathesis's, the contract validation's, and the one the README test, the Python
# client's tests and the proxy test share, with this checkout's client), Debian's
# chromium, nginx and jq, and the browser test's npm packages. Each script sets up the
# same for itself when run alone (scripts/setup-lib.sh); .ci/run starts this in the
# background while cargo compiles, and waits for it before the steps that need it.
#
#   scripts/setup.sh
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup-lib.sh

python_venv "${CONTRACT_VENV:-.venv-contract}" scripts/contract-requirements.txt
python_venv "${CONTRACT_VALIDATE_VENV:-.venv-contract-validate}" scripts/contract-validate-requirements.txt
python_venv "$PYTHON_VENV" "${PYTHON_REQUIREMENTS[@]}"
client_into "$PYTHON_VENV"
[ -x /usr/bin/chromium ] || apt_install --no-install-recommends chromium
command -v nginx >/dev/null || [ -x /usr/sbin/nginx ] || apt_install nginx-light
command -v jq >/dev/null || apt_install jq
npm_ci tests/browser
echo "setup: venvs, chromium, nginx, jq and the browser test's packages in place"
