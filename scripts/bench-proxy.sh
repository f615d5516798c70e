#!/usr/bin/env bash
# Solves through the proxy (BENCHMARKS.md, "Through the proxy"): POST /v1/solve (exact,
# paper-ex1-iso) with wrk, directly to one replica and through nginx (deploy/nginx, as
# the CI test runs it) in front of 1, 2 and 3 replicas on loopback; then the proxy's
# added latency at one connection. Then capacity figures for the README: batch
# candidates/s, and the memory of a job and of a watcher (RSS deltas).
#
#   scripts/bench-proxy.sh [BINARY]     # DURATION=10s CONNECTIONS=32 by default
#
# All processes share the machine's cores (wrk, nginx's one worker, the replicas, each
# with --workers 1 unless WORKERS is set): with 2 cores the cores are the ceiling, not
# the replicas. PIN=1 pins replica i to core i mod ncores and wrk and nginx to the
# last core (taskset). Needs wrk and nginx (apt-get install -y wrk nginx-light).
set -euo pipefail
export RUST_LOG=warn
cd "$(dirname "$0")/.."
BIN=$(realpath "${1:-./target/release/grasp-force}")
DURATION=${DURATION:-10s}
CONNECTIONS=${CONNECTIONS:-32}
WORKERS=${WORKERS:-1}
NCPU=$(nproc)
NGINX=$(command -v nginx || echo /usr/sbin/nginx)
command -v wrk >/dev/null || { echo "wrk is missing: apt-get install -y wrk" >&2; exit 1; }
[ -x "$NGINX" ] || { echo "nginx is missing: apt-get install -y nginx-light" >&2; exit 1; }
WORK=$(mktemp -d)
PIDS=()
cleanup() { for pid in "${PIDS[@]}"; do kill "$pid" 2>/dev/null || true; done; wait 2>/dev/null || true; rm -rf "$WORK"; }
trap cleanup EXIT

scripts/wrk-solve-lua.sh "$WORK"
pin() { # pin CORE CMD...: under taskset when PIN=1 (exec: `pin ... &` leaves $! the command's pid)
  local core=$1; shift
  if [ "${PIN:-0}" = 1 ]; then exec taskset -c "$core" "$@"; else exec "$@"; fi
}
last=$((NCPU - 1))

start_replicas() { # start_replicas N: replicas on ports 18301.., node ids r0..
  local fleet=()
  for i in $(seq 0 $(($1 - 1))); do
    pin $((i % NCPU)) "$BIN" serve --addr 127.0.0.1:$((18301 + i)) --node-id "r$i" \
      --workers "$WORKERS" --queue 256 &
    PIDS+=($!)
    fleet+=("r$i=127.0.0.1:$((18301 + i))")
  done
  for i in $(seq 0 $(($1 - 1))); do
    for _ in $(seq 100); do curl -sf "http://127.0.0.1:$((18301 + i))/readyz" >/dev/null && break; sleep 0.05; done
  done
  rm -rf "$WORK/nginx"; mkdir -p "$WORK/nginx/conf" "$WORK/nginx/logs" "$WORK/nginx/temp"
  cp deploy/nginx/nginx.conf "$WORK/nginx/conf/"
  sed 's/listen 8080;/listen 127.0.0.1:18300;/' deploy/nginx/grasp-force.conf > "$WORK/nginx/conf/grasp-force.conf"
  # No access log while measuring (the file write is not the proxy's routing).
  sed -i 's#access_log logs/access.log;#access_log off;#' "$WORK/nginx/conf/nginx.conf"
  deploy/nginx/fleet-conf.sh "${fleet[@]}" > "$WORK/nginx/conf/fleet.conf"
  local user=""; [ "$(id -u)" = 0 ] && user=" user root;"
  pin "$last" "$NGINX" -p "$WORK/nginx" -c "$WORK/nginx/conf/nginx.conf" -g "daemon off;$user" &
  PIDS+=($!)
  for _ in $(seq 100); do curl -sf http://127.0.0.1:18300/readyz >/dev/null && break; sleep 0.05; done
}
stop_all() { for pid in "${PIDS[@]}"; do kill "$pid" 2>/dev/null || true; done; wait 2>/dev/null || true; PIDS=(); }

run() { # run LABEL URL CONNECTIONS
  local threads=$(( $3 < 2 ? 1 : 2 ))
  local out; out=$(pin "$last" wrk -t"$threads" -c"$3" -d"$DURATION" --latency -s "$WORK/post.lua" "$2/v1/solve")
  printf '| %s | %s | %s | %s | %s | %s |\n' "$1" "$3" "$(awk '/^Requests\/sec:/ {print $2}' <<<"$out")" \
    "$(awk '$1 == "50%" {print $2}' <<<"$out")" "$(awk '$1 == "99%" {print $2}' <<<"$out")" \
    "$(awk '/Non-2xx/ {print $NF}' <<<"$out" | grep . || echo 0)"
}

echo "## /v1/solve exact, paper-ex1-iso: $DURATION per run, --workers $WORKERS per replica, PIN=${PIN:-0}, $NCPU cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "| path | connections | requests/s | p50 | p99 | non-2xx |"
echo "| --- | ---: | ---: | ---: | ---: | ---: |"
for n in 1 2 3; do
  start_replicas "$n"
  [ "$n" = 1 ] && run "direct, 1 replica" http://127.0.0.1:18301 "$CONNECTIONS"
  run "proxy, $n replica(s)" http://127.0.0.1:18300 "$CONNECTIONS"
  if [ "$n" = 1 ]; then
    run "direct, 1 replica" http://127.0.0.1:18301 1
    run "proxy, 1 replica" http://127.0.0.1:18300 1
  fi
  stop_all
done

echo
echo "## Capacity: one replica, --workers $NCPU"
"$BIN" serve --addr 127.0.0.1:18301 --node-id r0 --workers "$NCPU" --queue 1000 --max-live-jobs 2000 \
  --max-streams 4000 --streams-per-job 4000 --max-connections 8000 &
PIDS+=($!)
for _ in $(seq 100); do curl -sf http://127.0.0.1:18301/readyz >/dev/null && break; sleep 0.05; done
python3 scripts/capacity.py http://127.0.0.1:18301 "${PIDS[-1]}" "$NCPU"
stop_all
