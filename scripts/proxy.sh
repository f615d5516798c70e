#!/usr/bin/env bash
# Several replicas behind a real load balancer: three replicas of a release binary on
# loopback ports behind nginx (Debian's package, installed with apt when missing),
# configured from deploy/nginx as it is (tests/proxy/test_proxy.py: spread, a job
# through the proxy, SIGKILL and SIGTERM of a replica); then the Kubernetes manifests of
# deploy/kubernetes against the Kubernetes schemas (kubernetes-validate, offline).
#
#   scripts/proxy.sh [BINARY]      # default ./target/release/grasp-force
#   PYTEST_ARGS='-k drain' scripts/proxy.sh BINARY
#
# The venv .venv-python, shared with the README test and the Python client's tests (made
# anew when their pinned requirements change: scripts/setup-lib.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup-lib.sh

binary=$(realpath -m "${1:-./target/release/grasp-force}")
[ -x "$binary" ] || { echo "no grasp-force binary at $binary" >&2; exit 1; }
venv=$(realpath -m "${PROXY_VENV:-$PYTHON_VENV}")

nginx=$(command -v nginx || echo /usr/sbin/nginx)
if [ ! -x "$nginx" ]; then
  # Debian's nginx; its package starts no service where policy-rc.d forbids it, and one
  # that starts listens on port 80, which the test does not use.
  apt_install nginx-light
  nginx=$(command -v nginx || echo /usr/sbin/nginx)
fi
"$nginx" -v

python_venv "$venv" "${PYTHON_REQUIREMENTS[@]}"

# shellcheck disable=SC2086
GRASP_FORCE_BIN="$binary" NGINX_BIN="$nginx" "$venv/bin/python" -m pytest -p no:cacheprovider \
  -ra -s ${PYTEST_ARGS:-} tests/proxy

# The manifests: well-formed against the schemas, with the fields the README relies on.
NGINX_BIN="$nginx" "$venv/bin/python" tests/proxy/check_kubernetes.py deploy
