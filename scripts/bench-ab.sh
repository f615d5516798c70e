#!/usr/bin/env bash
# Two server binaries side by side on the single-request path: `paper-ex1-iso` exact by
# wrk, the binaries alternating (3 rounds of 5 s each), the server on core 0 with one
# worker and wrk on core 1 with 4 connections, as benches/batch.rs pins them.
#   scripts/bench-ab.sh BINARY_A BINARY_B [ROUNDS]
# Needs wrk and taskset. Prints one line per run: binary, requests/s.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { echo "usage: $0 BINARY_A BINARY_B [ROUNDS]" >&2; exit 2; }
a=$1 b=$2 rounds=${3:-3}
port=18500
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
scripts/wrk-solve-lua.sh "$scratch"
for _ in $(seq "$rounds"); do
  for binary in "$a" "$b"; do
    # The per-request access log off, as the benches run the server.
    RUST_LOG="warn,grasp_force::server=info,grasp_force::server::runner=warn" \
      taskset -c 0 "$binary" serve --addr "127.0.0.1:$port" --workers 1 --log-format json \
      >"$scratch/server.log" 2>&1 &
    server=$!
    for _ in $(seq 50); do
      curl -fsS "http://127.0.0.1:$port/readyz" >/dev/null 2>&1 && break
      sleep 0.1
    done
    taskset -c 1 wrk -t1 -c4 -d1s -s "$scratch/post.lua" "http://127.0.0.1:$port/v1/solve" >/dev/null
    rate=$(taskset -c 1 wrk -t1 -c4 -d5s -s "$scratch/post.lua" "http://127.0.0.1:$port/v1/solve" |
      awk '/Requests\/sec/ { print $2 }')
    echo "$binary $rate"
    kill "$server"
    wait "$server" 2>/dev/null || true
  done
done
