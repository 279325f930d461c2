#!/usr/bin/env bash
# Tries deploy/slurm on this machine: starts a single-node Slurm (munge, slurmctld, slurmd; as root,
# after `apt-get install slurm-wlm`), submits a 4-shard campaign through submit.sh (sbatch job array
# + merge), waits, and checks that the merged samples.csv, series.csv and envelope.csv equal a single
# run's. Usage: deploy/slurm/local-test.sh [CAYLEY_BINARY]  (default target/release/cayley)
set -e
h=$(hostname)
mkdir -p /etc/munge /var/log/munge /run/munge /var/lib/munge /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
[ -f /etc/munge/munge.key ] || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null
chown -R munge:munge /etc/munge /var/log/munge /run/munge /var/lib/munge 2>/dev/null || true
chmod 400 /etc/munge/munge.key
pgrep -x munged >/dev/null || su -s /bin/sh munge -c /usr/sbin/munged 2>/dev/null || /usr/sbin/munged --force
cat > /etc/slurm/slurm.conf <<CONF
ClusterName=local
SlurmctldHost=$h
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ReturnToService=2
NodeName=$h CPUs=$(nproc) State=UNKNOWN
PartitionName=main Nodes=$h Default=YES MaxTime=INFINITE State=UP
CONF
pgrep -x slurmctld >/dev/null || /usr/sbin/slurmctld -i
pgrep -x slurmd >/dev/null || /usr/sbin/slurmd
for _ in $(seq 30); do sinfo -h -o %t | grep -q idle && break; sleep 1; done
here=$(cd "$(dirname "$0")" && pwd)
export CAYLEY=${1:-$PWD/target/release/cayley}
work=$(mktemp -d)
printf 'model = "spacecraft"\nduration = 600.0\n[campaign]\nsamples = 16\noutput_points = 11\n[dispersions]\nrate_lvlh = { sigma = 1e-4 }\nattitude_mrp = { rotation_sigma = 2.0 }\n' > "$work/c.toml"
"$here/submit.sh" "$work/c.toml" 4 "$work/out"
for _ in $(seq 300); do [ -z "$(squeue -h)" ] && break; sleep 1; done
"$CAYLEY" campaign "$work/c.toml" --out "$work/single" > /dev/null
for f in samples.csv series.csv envelope.csv; do
    cmp "$work/single/$f" "$work/out/merged/$f"
done
echo "slurm: 4 shards merged = single run ($work)"
