# Sourced by .ci/run and the scripts that test a live binary (contract, browser): start
# `grasp-force serve` on a free loopback port and wait until it is ready, without luck.
#
# - The port is the kernel's choice (a bind to port 0, released at once), not a fixed
#   number another program or another CI run on the same machine may hold. Should
#   anything take it between the choice and the server's bind, the server exits with
#   "address in use" and another port is tried (up to 5).
# - Readiness is polled until a deadline of READY_SECS (120 s by default: a loaded
#   machine starts a process slowly, an idle one in milliseconds), not a fixed number of
#   tries; a server that exited is said at once, with its log.
# - A 200 from /readyz counts only while the server we started still runs, and only as
#   grasp-force's own answer (`"status":"ready"`), so whatever else may listen on a port
#   is never taken for it.
#
#   start_server LOG BINARY [SERVE FLAGS...]   # sets SERVER_PID and SERVER_PORT
#   start_server_on PORT LOG BINARY [FLAGS...] # the same on a given port, no retry

free_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1]); s.close()'
}

# wait_ready PID PORT LOG: 0 once the server answers ready; 1 when it exited (its log
# tells why); the run fails when it is not ready by the deadline.
wait_ready() {
  local pid=$1 port=$2 log=$3
  local deadline=$((SECONDS + ${READY_SECS:-120}))
  while ((SECONDS < deadline)); do
    kill -0 "$pid" 2>/dev/null || return 1
    if curl -fsS --max-time 5 "http://127.0.0.1:$port/readyz" 2>/dev/null | grep -q '"status":"ready"' \
      && kill -0 "$pid" 2>/dev/null; then
      return 0
    fi
    sleep 0.2
  done
  echo "the server on port $port was not ready after ${READY_SECS:-120} s; its log:" >&2
  cat "$log" >&2
  kill "$pid" 2>/dev/null || true
  exit 1
}

start_server_on() {
  local port=$1 log=$2 binary=$3
  shift 3
  "$binary" serve --addr "127.0.0.1:$port" "$@" >"$log" 2>&1 &
  SERVER_PID=$!
  SERVER_PORT=$port
  if ! wait_ready "$SERVER_PID" "$port" "$log"; then
    wait "$SERVER_PID" 2>/dev/null || true
    return 1
  fi
}

start_server() {
  local log=$1 binary=$2
  shift 2
  local attempt
  for attempt in 1 2 3 4 5; do
    if start_server_on "$(free_port)" "$log" "$binary" "$@"; then
      return 0
    fi
    # Taken between the choice and the bind: another port. Any other exit is a failure.
    grep -qi 'address already in use' "$log" || break
    echo "port taken before the server bound it (attempt $attempt); another one" >&2
  done
  echo "the server exited:" >&2
  cat "$log" >&2
  exit 1
}
