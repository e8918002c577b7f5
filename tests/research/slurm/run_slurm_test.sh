#!/usr/bin/env bash
# `vecset bench slurm` and `bench merge` against a real Slurm on this machine: munged, slurmctld
# and slurmd started here for one node on localhost (stopped by their process ids at the end), a
# toy benchmark as a 2-task job array plus its merge job, compared figure for figure with the same
# run in one process; then a 1-task array cancelled with scancel after its first pair and
# submitted again, which must finish without redoing the finished pairs.
# Usage: bash tests/research/slurm/run_slurm_test.sh <vecset-binary> <artefact-dir>
# Needs: slurm-wlm and munge (bash scripts/setup-slurm.sh); root, as slurmd runs jobs as their
# user. Exit 77 (skipped) when either is missing.
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: $0 <vecset-binary> <artefact-dir>" >&2; exit 2; }
BIN=$(realpath "$1")
mkdir -p "$2"
ART=$(cd "$2" && pwd)
say() { echo "[slurm-test] $*"; }
skip() { say "SKIPPED: $*"; exit 77; }
for t in munged slurmctld slurmd sbatch squeue scancel sinfo; do
  command -v "$t" >/dev/null 2>&1 || skip "$t is missing (bash scripts/setup-slurm.sh)"
done
[ "$(id -u)" -eq 0 ] || skip "a one-node Slurm needs root here"

T=$(mktemp -d "${TMPDIR:-/tmp}/vecset-slurm.XXXXXX")
mkdir -p "$T/munge" "$T/state" "$T/spool" "$T/log"
cleanup() {
  for f in "$T/slurmd.pid" "$T/slurmctld.pid" "$T/munge/pid"; do
    [ -f "$f" ] && kill "$(cat "$f")" 2>/dev/null || true
  done
  sleep 1
  for f in "$T/slurmd.pid" "$T/slurmctld.pid" "$T/munge/pid"; do
    [ -f "$f" ] && kill -9 "$(cat "$f")" 2>/dev/null || true
  done
  cp -r "$T/log" "$ART/" 2>/dev/null || true
  for w in w1 w2; do [ -d "$T/$w/slurm" ] && cp -r "$T/$w/slurm" "$ART/$w-slurm" 2>/dev/null; done
  rm -rf "$T"
}
trap cleanup EXIT

ports=($(python3 -c 'import socket
ss=[socket.socket() for _ in range(2)]
[s.bind(("127.0.0.1",0)) for s in ss]
print(*[s.getsockname()[1] for s in ss])'))
head -c 1024 /dev/urandom > "$T/munge/key"
chmod 600 "$T/munge/key"
munged --socket="$T/munge/sock" --key-file="$T/munge/key" --pid-file="$T/munge/pid" \
       --log-file="$T/log/munge.log" --seed-file="$T/munge/seed" --force
HOST=$(hostname -s)
MEM=$(( $(awk '/MemTotal/ {print int($2 / 1024)}' /proc/meminfo) * 9 / 10 ))
cat > "$T/slurm.conf" <<EOF
ClusterName=vecsettest
SlurmctldHost=$HOST
SlurmctldPort=${ports[0]}
SlurmdPort=${ports[1]}
AuthType=auth/munge
AuthInfo=socket=$T/munge/sock
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/log/slurmctld.log
SlurmdLogFile=$T/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
NodeName=$HOST CPUs=$(nproc) RealMemory=$MEM State=UNKNOWN
PartitionName=test Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$T/slurm.conf"
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 1 60); do
  sinfo -h -o %t 2>/dev/null | grep -q idle && break
  sleep 1
done
sinfo -h -o %t | grep -q idle || { say "FAIL: the node did not come up"; exit 1; }
say "slurm up on $HOST (ports ${ports[*]})"

# Waits until job $1 has left the queue (ended), at most $2 seconds.
wait_job() {
  for _ in $(seq 1 "$2"); do
    [ -z "$(squeue -h -j "$1" 2>/dev/null)" ] && return 0
    sleep 1
  done
  say "FAIL: job $1 still queued or running after $2 s"
  squeue
  exit 1
}
pairs_done() { find "$1" -mindepth 2 -maxdepth 2 -name '*.json' 2>/dev/null | wc -l; }

"$BIN" --quiet bench make-toy --count 2 --size 128 --resolution 48 -o "$T/cases"
OPTS=(--cases "$T/cases" --methods roundtrip,full-official --resolution 48 --surface-points 8192
      --steps 12)
TOTAL=4

# 1. Two array tasks and the merge job.
t0=$(date +%s)
out=$("$BIN" --quiet bench slurm "${OPTS[@]}" --work "$T/w1" --array 2 --json "$T/merged.json" \
      --report "$T/report" --submit)
echo "$out"
array=$(echo "$out" | awk '/^array job/ {print $3}')
merge=$(echo "$out" | awk '/^merge job/ {print $3}')
wait_job "$array" 900
wait_job "$merge" 300
t_array=$(( $(date +%s) - t0 ))
[ -f "$T/merged.json" ] || { say "FAIL: no merged summary"; cat "$T/w1/slurm/merge.log"; exit 1; }
[ -f "$T/report/report.md" ] || { say "FAIL: no merged report"; exit 1; }

# 2. The same benchmark in one process, one thread (what each task had).
t0=$(date +%s)
"$BIN" --threads 1 --quiet bench run "${OPTS[@]}" --work "$T/w0" --json "$T/single.json" > /dev/null
t_single=$(( $(date +%s) - t0 ))

compare() {
  python3 - "$1" "$2" <<'EOF'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
# Figures, not timings or memory: those differ between any two runs.
skip = lambda k: "seconds" in k or "rss" in k
bad = []
for m, figs in a["methods"].items():
    for k, v in figs.items():
        if not skip(k) and b["methods"].get(m, {}).get(k) != v:
            bad.append(f"methods.{m}.{k}: {v} != {b['methods'].get(m, {}).get(k)}")
for c, ms in a["cases"].items():
    for m, r in ms.items():
        for k in ("unedited_chamfer", "edited_chamfer_to_target", "selection_precision",
                  "selection_recall", "selected_tokens", "relevant_tokens", "error"):
            if r.get(k) != b["cases"].get(c, {}).get(m, {}).get(k):
                bad.append(f"cases.{c}.{m}.{k}: {r.get(k)} != {b['cases'][c][m].get(k)}")
if a["missing"] or b["missing"]:
    bad.append(f"missing pairs: {a['missing']} / {b['missing']}")
n = sum(len(ms) for ms in a["cases"].values())
print(f"{n} pairs compared, {len(bad)} differences")
for x in bad:
    print("  " + x)
sys.exit(1 if bad or n == 0 else 0)
EOF
}
compare "$T/merged.json" "$T/single.json" || { say "FAIL: merged != single-process"; exit 1; }
cp "$T/merged.json" "$T/single.json" "$ART/"

# 3. A task cancelled halfway and submitted again.
out=$("$BIN" --quiet bench slurm "${OPTS[@]}" --work "$T/w2" --array 1 --json "$T/merged2.json" \
      --submit)
array=$(echo "$out" | awk '/^array job/ {print $3}')
merge=$(echo "$out" | awk '/^merge job/ {print $3}')
for _ in $(seq 1 1800); do
  [ "$(pairs_done "$T/w2")" -ge 1 ] && break
  sleep 0.5
done
scancel "$array"
wait_job "$array" 120
wait_job "$merge" 300  # afterany: it runs, finds pairs missing and fails
before=$(pairs_done "$T/w2")
say "cancelled after $before of $TOTAL pairs"
[ "$before" -ge 1 ] && [ "$before" -lt "$TOTAL" ] || { say "FAIL: cancel did not land halfway"; exit 1; }
find "$T/w2" -mindepth 2 -maxdepth 2 -name '*.json' -printf '%p %T@\n' | sort > "$T/before.txt"
out=$("$BIN" --quiet bench slurm "${OPTS[@]}" --work "$T/w2" --array 1 --json "$T/merged2.json" \
      --submit)
array=$(echo "$out" | awk '/^array job/ {print $3}')
merge=$(echo "$out" | awk '/^merge job/ {print $3}')
wait_job "$array" 900
wait_job "$merge" 300
[ "$(pairs_done "$T/w2")" -eq "$TOTAL" ] || { say "FAIL: the resubmitted run did not finish"; exit 1; }
find "$T/w2" -mindepth 2 -maxdepth 2 -name '*.json' -printf '%p %T@\n' | sort > "$T/after.txt"
# Every pair finished before the cancel is untouched (same file, same time).
if ! python3 -c 'import sys
b = dict(l.split() for l in open(sys.argv[1])); a = dict(l.split() for l in open(sys.argv[2]))
sys.exit(0 if all(a.get(p) == t for p, t in b.items()) else 1)' "$T/before.txt" "$T/after.txt"; then
  say "FAIL: finished pairs were redone"
  diff "$T/before.txt" "$T/after.txt" || true
  exit 1
fi
compare "$T/merged2.json" "$T/single.json" || { say "FAIL: resumed merge != single-process"; exit 1; }
say "PASS: 2-task array + merge in ${t_array} s, one process in ${t_single} s; the cancelled run kept its $before finished pairs"
