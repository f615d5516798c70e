#!/usr/bin/env bash
# Two server binaries side by side on the batch path: one body of COUNT exact 4-contact
# candidates (`paper-ex1-iso` with its contact positions moved by up to 0.05, seeded, so
# each candidate is a grasp of its own) POSTed to `/v1/batch` with `Accept:
# application/x-ndjson`, the binaries alternating (ROUNDS rounds; in each, one warm-up
# batch and 3 timed), the server on core 0 with one worker and curl on core 1, as
# scripts/bench-ab.sh and benches/batch.rs pin them.
#   scripts/bench-ab-batch.sh BINARY_A BINARY_B [ROUNDS] [COUNT]
# Needs curl and taskset. Prints one line per batch: binary, candidates/s.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { echo "usage: $0 BINARY_A BINARY_B [ROUNDS] [COUNT]" >&2; exit 2; }
a=$1 b=$2 rounds=${3:-3} count=${4:-10000}
port=18510
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
python3 - "$count" examples/paper-ex1-iso.json > "$scratch/body.json" <<'PY'
import copy, json, random, sys
count, path = int(sys.argv[1]), sys.argv[2]
base = json.load(open(path))
rng = random.Random(25)
candidates = []
for _ in range(count):
    candidate = copy.deepcopy(base)
    for contact in candidate["contacts"]:
        contact["position"] = [x + rng.uniform(-0.05, 0.05) for x in contact["position"]]
    candidates.append(candidate)
print(json.dumps({"candidates": candidates, "solver": {"method": "exact"}}))
PY
for _ in $(seq "$rounds"); do
  for binary in "$a" "$b"; do
    RUST_LOG="warn,grasp_force::server=info,grasp_force::server::runner=warn" \
      taskset -c 0 "$binary" serve --addr "127.0.0.1:$port" --workers 1 --log-format json \
      >"$scratch/server.log" 2>&1 &
    server=$!
    for _ in $(seq 50); do
      curl -fsS "http://127.0.0.1:$port/readyz" >/dev/null 2>&1 && break
      sleep 0.1
    done
    for run in 0 1 2 3; do
      seconds=$(taskset -c 1 curl -fsS -o "$scratch/answer.ndjson" -w '%{time_total}' \
        -H 'content-type: application/json' -H 'accept: application/x-ndjson' \
        --data-binary @"$scratch/body.json" "http://127.0.0.1:$port/v1/batch")
      scored=$(tail -1 "$scratch/answer.ndjson" | python3 -c 'import json,sys; print(json.load(sys.stdin)["summary"]["scored"])')
      [ "$scored" = "$count" ] || { echo "$binary: $scored of $count scored" >&2; exit 1; }
      [ "$run" = 0 ] || echo "$binary $(python3 -c "print(round($count / $seconds))")"
    done
    kill "$server"
    wait "$server" 2>/dev/null || true
  done
done
