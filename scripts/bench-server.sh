#!/usr/bin/env bash
# Measures the HTTP service on loopback and prints the figures BENCHMARKS.md records:
#  1. POST /v1/solve (exact, paper-ex1-iso) throughput and p50/p99 latency with wrk at
#     1, 16 and 64 connections;
#  2. the in-process rate of the same work (parse, validate, solve, serialise), from the
#     criterion bench `server`, so the HTTP overhead shows as a ratio;
#  3. the per-generation event rate one SSE stream sustains (scripts/sse_rate.py).
# Needs wrk (Debian: apt-get install -y wrk) and python3. Loopback only; stops by itself.
set -euo pipefail
cd "$(dirname "$0")/.."
PORT=${PORT:-18080}
DURATION=${DURATION:-10s}
WORKERS=${WORKERS:-$(nproc)}
command -v wrk >/dev/null || { echo "wrk is missing: apt-get install -y wrk" >&2; exit 1; }

cargo build --release --quiet --bin grasp-force
BIN=${CARGO_TARGET_DIR:-target}/release/grasp-force

WORK=$(mktemp -d)
trap 'rm -rf "$WORK"; [ -n "${SERVER:-}" ] && kill "$SERVER" 2>/dev/null || true' EXIT
scripts/wrk-solve-lua.sh "$WORK"
LUA=$WORK/post.lua

RUST_LOG=warn "$BIN" serve --addr 127.0.0.1:$PORT --workers "$WORKERS" --queue 256 \
  --max-generations 1000000000 --job-time-limit-ms 60000 &
SERVER=$!
for _ in $(seq 50); do curl -sf "http://127.0.0.1:$PORT/readyz" >/dev/null && break; sleep 0.1; done

echo "## /v1/solve exact, paper-ex1-iso, $WORKERS workers, $DURATION per run"
echo "| connections | requests/s | p50 | p99 | non-2xx |"
echo "| ---: | ---: | ---: | ---: | ---: |"
for CONNECTIONS in 1 16 64; do
  THREADS=$(( CONNECTIONS < 2 ? 1 : 2 ))
  OUT=$(wrk -t"$THREADS" -c"$CONNECTIONS" -d"$DURATION" --latency -s "$LUA" "http://127.0.0.1:$PORT/v1/solve")
  RATE=$(awk '/^Requests\/sec:/ {print $2}' <<<"$OUT")
  P50=$(awk '$1 == "50%" {print $2}' <<<"$OUT")
  P99=$(awk '$1 == "99%" {print $2}' <<<"$OUT")
  BAD=$(awk '/Non-2xx/ {print $NF}' <<<"$OUT")
  echo "| $CONNECTIONS | $RATE | $P50 | $P99 | ${BAD:-0} |"
done

echo
echo "## One SSE stream"
python3 scripts/sse_rate.py "http://127.0.0.1:$PORT" examples/paper-ex1-iso.json 5

kill -TERM "$SERVER"; wait "$SERVER" || true; SERVER=

echo
echo "## In-process (criterion bench \`server\`)"
cargo bench --quiet --bench server -- --warm-up-time 1 --measurement-time 5 2>/dev/null | grep -E "time:|^[a-z_/]+" || true
