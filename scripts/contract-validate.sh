#!/usr/bin/env bash
# The contract validates, and a client generated from it is whole and works:
# 1. openapi-spec-validator checks api/openapi.yaml against the OpenAPI 3.1 schema;
# 2. openapi-python-client generates a Python client from it, failing on any warning
#    (a schema it cannot read is dropped with only a warning, and everything that refers
#    to it with it);
# 3. scripts/contract_client.py checks that every object schema became a model, and that
#    the client's solve, batch, job and contract calls parse the real answers of a
#    release binary (compared field by field with the raw JSON).
#
#   scripts/contract-validate.sh [BINARY [PORT]]   # default ./target/release/grasp-force, 18085
#
# A venv of its own, .venv-contract-validate (rebuilt when the pinned requirements change).
set -euo pipefail
cd "$(dirname "$0")/.."

binary=$(realpath -m "${1:-./target/release/grasp-force}")
[ -x "$binary" ] || { echo "no grasp-force binary at $binary" >&2; exit 1; }
port=${2:-18085}
venv=$(realpath -m "${CONTRACT_VALIDATE_VENV:-.venv-contract-validate}")
requirements=scripts/contract-validate-requirements.txt
export PIP_DISABLE_PIP_VERSION_CHECK=1 PYTHONDONTWRITEBYTECODE=1

if ! cmp -s "$requirements" "$venv/requirements.txt" 2>/dev/null; then
  rm -rf "$venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet -r "$requirements"
  cp "$requirements" "$venv/requirements.txt"
fi

"$venv/bin/openapi-spec-validator" api/openapi.yaml

work=$(mktemp -d)
log=$(mktemp)
server=
stop() {
  [ -n "$server" ] && { kill "$server" 2>/dev/null || true; wait "$server" 2>/dev/null || true; }
  rm -rf "$work" "$log"
}
trap stop EXIT

# --fail-on-warning: a warning (a schema dropped, a response omitted) fails the step;
# its output is shown either way.
(cd "$work" && "$venv/bin/openapi-python-client" generate --path "$OLDPWD/api/openapi.yaml" \
  --config "$OLDPWD/scripts/openapi-client-config.yaml" --meta none --fail-on-warning) 2>&1 |
  tee "$work/generate.log"
status=${PIPESTATUS[0]}
if [ "$status" -ne 0 ] || grep -qi 'warning' "$work/generate.log"; then
  echo "openapi-python-client did not generate the whole client (status $status)" >&2
  exit 1
fi

RUST_LOG=${RUST_LOG:-warn} "$binary" serve --addr "127.0.0.1:$port" --workers 2 >"$log" 2>&1 &
server=$!
for _ in $(seq 50); do
  kill -0 "$server" 2>/dev/null || { echo "the server exited:" >&2; cat "$log" >&2; exit 1; }
  curl -fsS "http://127.0.0.1:$port/readyz" >/dev/null 2>&1 && break
  sleep 0.2
done
"$venv/bin/python" scripts/contract_client.py "$work" "http://127.0.0.1:$port"
