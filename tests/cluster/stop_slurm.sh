#!/usr/bin/env bash
# Stop the one-node SLURM started by start_slurm.sh (only the daemons it recorded).
exec "$(dirname "$0")/start_slurm.sh" stop
