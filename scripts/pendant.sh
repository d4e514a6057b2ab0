#!/usr/bin/env bash
# Set up (first run) and start the pendant on the simulated arm. Extra args go to `armpendant serve`.
. "$(dirname "$0")/setup-env.sh" ""
exec .venv/bin/armpendant serve "$@"
