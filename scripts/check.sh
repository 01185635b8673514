#!/usr/bin/env bash
# Static checks, as CI runs them: lint, format, import contracts, types.
# Usage: bash scripts/check.sh   (after scripts/test.sh has made .venv)
#
# The folders schemas/, workers/ and service/ install as driftfleet.schemas, ... (package-dir in
# pyproject.toml). Editable installs resolve that with an import hook, which neither mypy nor
# import-linter follow, so both read a regular install of the checkout in a staging folder;
# their messages are mapped back to the checkout's paths.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
PY=.venv/bin/python

.venv/bin/ruff check .
.venv/bin/ruff format --check .

STAGE=$(mktemp -d)
trap 'rm -rf "$STAGE" build clients/build' EXIT  # pip builds in the source tree
"$PY" -m pip install --quiet --no-deps --no-compile --no-build-isolation --target "$STAGE/site" \
  ./clients . 2>&1 | { grep -v "^WARNING: Location\|^$" || true; }
cp -r benchmarks tests "$STAGE/site/"
to_checkout() {
  sed -e "s#$STAGE/site/##g" \
      -e 's#^driftfleet/schemas/#schemas/#' -e 's#^driftfleet/workers/#workers/#' \
      -e 's#^driftfleet/service/#service/#' -e 's#^driftfleet_client/#clients/driftfleet_client/#'
}
(cd "$STAGE/site" && PYTHONPATH=. "$ROOT/.venv/bin/lint-imports" --no-cache "$ROOT/pyproject.toml") \
  | to_checkout
(cd "$STAGE/site" && "$ROOT/.venv/bin/mypy" --config-file "$ROOT/pyproject.toml" \
  --cache-dir "$ROOT/.mypy_cache" -p driftfleet -p driftfleet_client -p benchmarks) | to_checkout
