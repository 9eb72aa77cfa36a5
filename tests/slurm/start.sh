#!/bin/bash
# Start munged, slurmctld and slurmd for a one-node cluster on this host
# (as root; Debian's slurm-wlm and munge). State and logs in $1 (default
# /tmp/twin-slurm). tests/slurm/stop.sh stops them.
set -e
STATE=${1:-/tmp/twin-slurm}
HOST=$(hostname -s)
CPUS=$(nproc)
mkdir -p "$STATE/ctld" "$STATE/d" /etc/slurm /run/munge /var/log/munge /var/lib/munge /etc/munge
[ -s /etc/munge/munge.key ] || { dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null; }
chown -R munge:munge /etc/munge /run/munge /var/log/munge /var/lib/munge 2>/dev/null || true
chmod 0700 /etc/munge; chmod 0400 /etc/munge/munge.key
pgrep -x munged >/dev/null || su -s /bin/sh munge -c munged 2>/dev/null || munged --force
sed -e "s#@HOST@#$HOST#g" -e "s#@STATE@#$STATE#g" -e "s#@CPUS@#$CPUS#g" \
    "$(dirname "$0")/slurm.conf" > /etc/slurm/slurm.conf
slurmctld
slurmd
for i in $(seq 1 30); do
    sinfo -h -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)' && { sinfo; exit 0; }
    sleep 1
done
echo "slurm did not come up; logs in $STATE" >&2
tail -5 "$STATE/slurmctld.log" "$STATE/slurmd.log" >&2
exit 1
