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
#   scripts/contract-validate.sh [BINARY [PORT]]   # default ./target/release/grasp-force, a free port
#
# A venv of its own, .venv-contract-validate (made anew when the pinned requirements change).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup-lib.sh

binary=$(realpath -m "${1:-./target/release/grasp-force}")
[ -x "$binary" ] || { echo "no grasp-force binary at $binary" >&2; exit 1; }
port=${2:-}
venv=$(realpath -m "${CONTRACT_VALIDATE_VENV:-.venv-contract-validate}")

python_venv "$venv" scripts/contract-validate-requirements.txt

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

source scripts/server-lib.sh
export RUST_LOG=${RUST_LOG:-warn}
if [ -n "$port" ]; then
  start_server_on "$port" "$log" "$binary" --workers 2 \
    || { echo "the server exited:" >&2; cat "$log" >&2; exit 1; }
else
  start_server "$log" "$binary" --workers 2
fi
server=$SERVER_PID
port=$SERVER_PORT
"$venv/bin/python" scripts/contract_client.py "$work" "http://127.0.0.1:$port"
