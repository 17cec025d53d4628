#!/bin/sh
# The image's entrypoint (docker/Dockerfile): `SERVICE [ARGS...]` runs one octcal service by its
# name in docker/compose.yaml (robot, acquisition, tip-detection, distortion, estimation, bridge,
# recorder), `octcal ARGS...` the command line, anything else as given. SIGINT/SIGTERM reach
# the service itself (exec), which stops cleanly on either.
set -e
case "${1:-}" in
  robot | acquisition | tip-detection | distortion | estimation | bridge | recorder)
    service="$1"
    shift
    exec "octcal-$service" "$@"
    ;;
  "") exec octcal --help ;;
  *) exec "$@" ;;
esac
