#!/usr/bin/env bash
# The WeatherShift table of the driving tier: scripts/shift.sh --env driving (see its --help).
exec "$(dirname "${BASH_SOURCE[0]}")/shift.sh" --env driving "$@"
