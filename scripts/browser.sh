#!/usr/bin/env bash
# The viewer page's real-browser test: Debian's chromium, driven by playwright-core
# (pinned in tests/browser/package-lock.json), against a live binary. Two servers: one
# open, one with --token on PORT+1. Screenshots go to target/browser/.
#
#   scripts/browser.sh [BINARY [PORT]]      # default ./target/release/grasp-force, 18091
#   UPDATE_SCREENSHOT=1 scripts/browser.sh  # also refreshes docs/viewer.png
#   WEB_DIR=web scripts/browser.sh BINARY   # serves the page from web/ on disk (--web-dir)
#
# Installs chromium (apt) when /usr/bin/chromium is missing and runs `npm ci` in
# tests/browser; playwright's own browser download is never used.
set -euo pipefail
cd "$(dirname "$0")/.."

binary=${1:-./target/release/grasp-force}
port=${2:-18091}
token_port=$((port + 1))

if [ ! -x /usr/bin/chromium ]; then
  apt-get update
  DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends chromium
fi
/usr/bin/chromium --version

(cd tests/browser && PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --no-audit --no-fund)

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

RUST_LOG=${RUST_LOG:-warn} "$binary" serve --addr "127.0.0.1:$port" ${WEB_DIR:+--web-dir "$WEB_DIR"} >"$logs/open.log" 2>&1 &
servers+=($!)
RUST_LOG=${RUST_LOG:-warn} GRASP_FORCE_TOKEN="$token" "$binary" serve --addr "127.0.0.1:$token_port" ${WEB_DIR:+--web-dir "$WEB_DIR"} >"$logs/token.log" 2>&1 &
servers+=($!)

for p in "$port" "$token_port"; do
  for _ in $(seq 100); do
    # A server that could not bind has exited: do not test whatever holds the port.
    for pid in "${servers[@]}"; do
      kill -0 "$pid" 2>/dev/null || { echo "a server exited:" >&2; cat "$logs"/*.log >&2; exit 1; }
    done
    curl -fsS "http://127.0.0.1:$p/readyz" >/dev/null 2>&1 && break
    sleep 0.2
  done
  curl -fsS "http://127.0.0.1:$p/readyz" >/dev/null
done

cd tests/browser
GF_URL="http://127.0.0.1:$port" GF_TOKEN_URL="http://127.0.0.1:$token_port" GF_TOKEN="$token" \
  node --test --test-concurrency=1 --test-timeout=600000 unit.test.mjs viewer.test.mjs
