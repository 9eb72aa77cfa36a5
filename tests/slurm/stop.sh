#!/bin/bash
# Stop what tests/slurm/start.sh started.
pkill -x slurmd; pkill -x slurmctld; pkill -x munged
exit 0
