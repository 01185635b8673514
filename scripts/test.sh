#!/usr/bin/env bash
# The whole test suite, as CI runs it: install, make sure Redis answers, lint, test.
# Usage: bash scripts/test.sh [pytest args...]
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip "setuptools>=77" wheel
# The SDK is its own distribution and a dependency of the server: both from the checkout.
.venv/bin/python -m pip install --quiet -e ./clients -e ".[test]"

REDIS_HOST=127.0.0.1
REDIS_PORT=${DRIFTFLEET_TEST_REDIS_PORT:-6379}
redis_up() { .venv/bin/python -c "import redis,sys; redis.Redis(host='$REDIS_HOST', port=$REDIS_PORT, socket_connect_timeout=1).ping()" >/dev/null 2>&1; }
if ! redis_up; then
  if ! command -v redis-server >/dev/null 2>&1; then
    echo "redis-server missing: installing it with apt-get"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq redis-server
  fi
  echo "starting redis-server on $REDIS_HOST:$REDIS_PORT"
  redis-server --daemonize yes --bind "$REDIS_HOST" --port "$REDIS_PORT" --save "" --appendonly no \
    --dir /tmp --logfile /tmp/driftfleet-test-redis.log
  for _ in $(seq 1 50); do redis_up && break; sleep 0.1; done
  redis_up || { echo "redis-server did not start"; exit 1; }
fi
# The map page's and the offline docs' tests render in headless Chromium (Debian's package).
if ! command -v chromium >/dev/null 2>&1 && ! command -v chromium-browser >/dev/null 2>&1; then
  echo "chromium missing: installing it with apt-get"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium
fi
export DRIFTFLEET_TEST_REDIS_URL="redis://$REDIS_HOST:$REDIS_PORT/15"

bash scripts/check.sh
# Compile every numba kernel into the cache once (about 35 s on an empty cache, 1 s after), as
# the Docker build does, so that no test's worker or job pays it within its timeout.
.venv/bin/python -m driftfleet warm-up
.venv/bin/python -m pytest "$@"
