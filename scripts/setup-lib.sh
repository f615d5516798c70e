# Sourced by the scripts that run a CI step on tools of their own (contract,
# contract-validate, the README test, the browser, the Python client, the proxy) and by
# scripts/setup.sh, which sets them all up at once (.ci/run starts it in the background
# while cargo compiles). Each function leaves what is already in place as it is, so a
# script run alone sets up what it needs, and a second run sets up nothing.
#
#   python_venv DIR REQUIREMENTS...  # a venv at DIR with these pinned requirements,
#                                    # made anew when they change
#   client_into DIR                  # this checkout's clients/python into the venv at DIR,
#                                    # again whenever its files change
#   npm_ci DIR                       # `npm ci` in DIR, again when its package-lock.json changes
#   apt_install ARGS...              # `apt-get install -y -qq ARGS` (one `apt-get update` a shell)

export PIP_DISABLE_PIP_VERSION_CHECK=1 PYTHONDONTWRITEBYTECODE=1

# The venv the README test, the Python client's tests and the proxy test share: their
# pins agree (httpx, pytest and what they pull), so one install serves all three.
PYTHON_VENV=.venv-python
PYTHON_REQUIREMENTS=(scripts/python-client-requirements.txt scripts/proxy-requirements.txt)

python_venv() {
  local venv=$1
  shift
  local wanted
  wanted=$(cat "$@")
  if [ "$(cat "$venv/requirements.txt" 2>/dev/null)" != "$wanted" ]; then
    rm -rf "$venv"
    python3 -m venv "$venv"
    local file args=()
    for file in "$@"; do args+=(-r "$file"); done
    "$venv/bin/pip" install --quiet "${args[@]}"
    # Written last: an install that failed half-way is made anew next time.
    printf '%s\n' "$wanted" >"$venv/requirements.txt"
  fi
}

# The package as this checkout has it, installed as a user would (`pip install
# ./clients/python`); its version does not change with its code, so what says whether
# the installed one is this checkout's is a hash of its files. Its dependencies are the
# venv's pinned ones.
client_into() {
  local venv=$1 sum
  sum=$(find clients/python/pyproject.toml clients/python/README.md clients/python/src \
    -type f ! -path '*/__pycache__/*' -print0 | LC_ALL=C sort -z | xargs -0 sha256sum | sha256sum)
  if [ "$(cat "$venv/client.sha256" 2>/dev/null)" != "$sum" ]; then
    "$venv/bin/pip" install --quiet --force-reinstall --no-deps ./clients/python
    printf '%s\n' "$sum" >"$venv/client.sha256"
  fi
}

npm_ci() {
  local dir=$1
  if ! cmp -s "$dir/package-lock.json" "$dir/node_modules/.ci-package-lock.json"; then
    (cd "$dir" && PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --no-audit --no-fund)
    cp "$dir/package-lock.json" "$dir/node_modules/.ci-package-lock.json"
  fi
}

apt_updated=
apt_install() {
  if [ -z "$apt_updated" ]; then
    apt-get update -qq
    apt_updated=1
  fi
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >/dev/null
}
