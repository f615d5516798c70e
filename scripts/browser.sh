#!/usr/bin/env bash
# The viewer page's real-browser test: Debian's chromium, driven by playwright-core
# (pinned in tests/browser/package-lock.json), against a live binary. Two servers: one
# open, one with --token on PORT+1 (each on a free port when PORT is not given).
# Screenshots go to target/browser/.
#
#   scripts/browser.sh [BINARY [PORT]]      # default ./target/release/grasp-force
#   UPDATE_SCREENSHOT=1 scripts/browser.sh  # also refreshes docs/viewer.png
#   WEB_DIR=web scripts/browser.sh BINARY   # serves the page from web/ on disk (--web-dir)
#
# Installs chromium (apt) when /usr/bin/chromium is missing and runs `npm ci` in
# tests/browser when its package-lock.json changed (scripts/setup-lib.sh); playwright's
# own browser download is never used.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/server-lib.sh
source scripts/setup-lib.sh

binary=${1:-./target/release/grasp-force}
port=${2:-}

[ -x /usr/bin/chromium ] || apt_install --no-install-recommends chromium
/usr/bin/chromium --version

npm_ci tests/browser

logs=$(mktemp -d)
token=$(head -c 18 /dev/urandom | base64 | tr -d '/+=')
servers=()
stop_servers() {
  for pid in "${servers[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${servers[@]}"; do wait "$pid" 2>/dev/null || true; done
  for log in "$logs"/*.log; do
    if [ -s "$log" ]; then
      echo "server log $(basename "$log") (warnings and errors):"
      cat "$log"
    fi
  done
  rm -rf "$logs"
}
trap stop_servers EXIT

export RUST_LOG=${RUST_LOG:-warn}
web_dir=(${WEB_DIR:+--web-dir "$WEB_DIR"})
if [ -n "$port" ]; then
  token_port=$((port + 1))
  start_server_on "$port" "$logs/open.log" "$binary" "${web_dir[@]}" \
    || { echo "the open server exited:" >&2; cat "$logs/open.log" >&2; exit 1; }
  servers+=("$SERVER_PID")
  export GRASP_FORCE_TOKEN="$token"
  start_server_on "$token_port" "$logs/token.log" "$binary" "${web_dir[@]}" \
    || { echo "the token server exited:" >&2; cat "$logs/token.log" >&2; exit 1; }
  servers+=("$SERVER_PID")
  unset GRASP_FORCE_TOKEN
else
  start_server "$logs/open.log" "$binary" "${web_dir[@]}"
  servers+=("$SERVER_PID")
  port=$SERVER_PORT
  export GRASP_FORCE_TOKEN="$token"
  start_server "$logs/token.log" "$binary" "${web_dir[@]}"
  servers+=("$SERVER_PID")
  token_port=$SERVER_PORT
  unset GRASP_FORCE_TOKEN
fi

cd tests/browser
GF_URL="http://127.0.0.1:$port" GF_TOKEN_URL="http://127.0.0.1:$token_port" GF_TOKEN="$token" \
  node --test --test-concurrency=1 --test-timeout=600000 unit.test.mjs viewer.test.mjs
