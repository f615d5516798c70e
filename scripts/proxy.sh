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
# A venv of its own, .venv-proxy (rebuilt when the pinned requirements change).
set -euo pipefail
cd "$(dirname "$0")/.."

binary=$(realpath -m "${1:-./target/release/grasp-force}")
[ -x "$binary" ] || { echo "no grasp-force binary at $binary" >&2; exit 1; }
venv=$(realpath -m "${PROXY_VENV:-.venv-proxy}")
requirements=scripts/proxy-requirements.txt
export PIP_DISABLE_PIP_VERSION_CHECK=1 PYTHONDONTWRITEBYTECODE=1

nginx=$(command -v nginx || echo /usr/sbin/nginx)
if [ ! -x "$nginx" ]; then
  # Debian's nginx; its package starts no service where policy-rc.d forbids it, and one
  # that starts listens on port 80, which the test does not use.
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nginx-light >/dev/null
  nginx=$(command -v nginx || echo /usr/sbin/nginx)
fi
"$nginx" -v

if ! cmp -s "$requirements" "$venv/requirements.txt" 2>/dev/null; then
  rm -rf "$venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet -r "$requirements"
  cp "$requirements" "$venv/requirements.txt"
fi

# shellcheck disable=SC2086
GRASP_FORCE_BIN="$binary" NGINX_BIN="$nginx" "$venv/bin/python" -m pytest -p no:cacheprovider \
  -ra -s ${PYTEST_ARGS:-} tests/proxy

# The manifests: well-formed against the schemas, with the fields the README relies on.
NGINX_BIN="$nginx" "$venv/bin/python" tests/proxy/check_kubernetes.py deploy
