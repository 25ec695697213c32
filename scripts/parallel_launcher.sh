#!/usr/bin/env bash
# A CPO_LAUNCHER for GNU parallel (Debian package `parallel`): runs the one command it is given
# (a cpo-train or cpo-eval process of scripts/shift.sh / scripts/reproduce.sh) on one of the
# machines of --sshlogin, with its stdout, stderr and exit status passed back. The run cache must
# be on a filesystem every machine mounts at the same path, and the build there too.
#
#   CPO_LAUNCHER=scripts/parallel_launcher.sh scripts/reproduce.sh figure3 --quick
#   PARALLEL_SSHLOGIN="2/node1,2/node2" CPO_LAUNCHER=... scripts/reproduce.sh table4
#
# Env: PARALLEL_SSHLOGIN (parallel's --sshlogin list; default ":", the local machine without ssh).
# Exit status: 0 when the command succeeded, non-zero (parallel's count of failed jobs: 1) when not.
set -euo pipefail
[[ $# -ge 1 ]] || { echo "parallel_launcher: usage: $0 COMMAND [ARG...]" >&2; exit 2; }
command -v parallel >/dev/null || { echo "parallel_launcher: GNU parallel is needed (scripts/setup.sh installs it)" >&2; exit 2; }
# -N0: the command takes none of the ":::" arguments (one job); --quote: the command's arguments
# pass through the remote shell unchanged; --halt now,fail=1: its failure is the job's.
exec parallel --will-cite --sshlogin "${PARALLEL_SSHLOGIN:-:}" -N0 --quote --halt now,fail=1 "$@" ::: 1
