#!/usr/bin/env bash
# Contract test: schemathesis generates requests from api/openapi.yaml, sends them to a
# live server, and checks every answer against the spec. Its stateful phase follows the
# spec's links from a created job to that job's GET, PUT load, DELETE and event stream.
#
#   scripts/contract.sh [BINARY [PORT]]     # default ./target/release/grasp-force, a free port
#
# The server runs with small limits so that every EP solve and every job (hence every
# event stream) ends within about a second; a stream that outlived its job would hang
# until --request-timeout and fail the run.
#
# One schemathesis worker: with two, its threads parse lambdas' source at once, and
# CPython 3.11's AST constructor is not thread-safe (gh-106905: "AST constructor
# recursion depth mismatch", which schemathesis reported as an internal error and
# "Inconsistent results" in one CI run, no code of ours involved). One worker runs
# every check on the same examples (the seed fixes them), in about the same time on
# this server's two workers.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/server-lib.sh
source scripts/setup-lib.sh

binary=${1:-./target/release/grasp-force}
port=${2:-}
venv=${CONTRACT_VENV:-.venv-contract}

# A venv of its own, made anew when the pinned requirements change.
python_venv "$venv" scripts/contract-requirements.txt

log=$(mktemp)
stop_server() {
  [ -n "${SERVER_PID:-}" ] || return 0
  kill "$SERVER_PID" 2>/dev/null || true
  wait "$SERVER_PID" 2>/dev/null || true
  if [ -s "$log" ]; then
    echo "server log (warnings and errors):"
    cat "$log"
  fi
  rm -f "$log"
}
trap stop_server EXIT
flags=(--workers 2 --queue 16
  --solve-time-limit-ms 300 --job-time-limit-ms 1000 --max-generations 300
  --online-idle-secs 1 --max-population 256 --max-contacts 32
  --keep-alive-secs 1 --shutdown-grace-secs 2)
export RUST_LOG=${RUST_LOG:-warn}
if [ -n "$port" ]; then
  start_server_on "$port" "$log" "$binary" "${flags[@]}" \
    || { echo "the server exited:" >&2; cat "$log" >&2; exit 1; }
else
  start_server "$log" "$binary" "${flags[@]}"
fi
port=$SERVER_PORT

# Every check but two.
# - positive_data_acceptance expects every schema-valid body to be accepted, and a grasp
#   can be schema-valid yet refused by its physics (a tangent parallel to its normal,
#   torque_min above torque_max, a load whose moment overflows) or by relations JSON
#   Schema cannot state (max_population >= 2 x population, a Jacobian's rows of equal
#   length, the dual encoding with `fitness` step sizes) or by this server's caps. Those
#   answers are 422s naming the field, which the other checks hold to the spec.
# - use_after_free expects a DELETEd resource to be gone, but DELETE cancels a job, and a
#   cancelled job stays readable (its final state, its replayed `done`) for
#   --retention-secs, as the spec says.
"$venv/bin/schemathesis" run api/openapi.yaml \
  --url "http://127.0.0.1:$port" \
  --checks all --exclude-checks positive_data_acceptance,use_after_free \
  --max-examples "${CONTRACT_EXAMPLES:-300}" --seed "${CONTRACT_SEED:-20240601}" \
  --generation-database none \
  --request-timeout 60 \
  --workers 1 \
  --no-color
