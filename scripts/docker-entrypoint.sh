#!/bin/sh
# The image's entry point: "api" (default), "worker", or any driftfleet sub-command.
set -e
case "${1:-api}" in
  api) [ $# -gt 0 ] && shift; exec driftfleet serve --host 0.0.0.0 --port "${PORT:-8000}" "$@" ;;
  worker) shift; exec driftfleet worker "$@" ;;
  *) exec driftfleet "$@" ;;
esac
