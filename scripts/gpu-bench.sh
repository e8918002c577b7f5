#!/usr/bin/env bash
# Runs the model-free measurements of vecset on a GPU machine in one go and writes them to one
# JSON file: the parity check of this build against the bundled TripoSG reference data
# (`vecset selftest golden tests/data/golden/triposg`) and the runtime benchmark
# (`vecset bench runtime`: SGEMM yardstick, released-size DiT forward per dtype, VAE encoder and
# decoder, peak memory; random weights, no model download).
#
# Usage: scripts/gpu-bench.sh [--build-dir DIR] [--out FILE] [--cpu-smoke] [--dtypes LIST]
#   --build-dir DIR  the build holding vecset (default: build-cuda, or build with --cpu-smoke)
#   --out FILE       the JSON written (default: gpu-bench.json)
#   --cpu-smoke      run the same measurements at reduced sizes (--quick) on a machine without
#                    a GPU, to try this script
#   --dtypes LIST    DiT dtypes, comma-separated (default: fp32,bf16); ignored, and recorded so,
#                    by a vecset whose `bench runtime` has no --dtypes
#
# The JSON: host, gpu (nvidia-smi's name and memory, or null), cuda (the driver's CUDA version,
# or null), the dtypes, whether the runtime benchmark ran on the GPU or on the CPU only, and
# runs: [{name, command, seconds (wall), peak_rss_mb, exit, result (the command's own JSON)}].
# It is written to a temporary file and renamed, so no half-written file is left. Any command
# that fails is named and makes the script exit 1, after the JSON with everything measured is
# written; exit 2 when the script cannot start (no vecset, no GPU without --cpu-smoke).
set -euo pipefail

src="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build_dir=""
out="gpu-bench.json"
cpu_smoke=0
dtypes="fp32,bf16"

usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//'; }
die_usage() { echo "gpu-bench.sh: $*" >&2; echo "run scripts/gpu-bench.sh --help for the usage" >&2; exit 64; }
die() { echo "gpu-bench.sh: $*" >&2; exit 2; }

while [ $# -gt 0 ]; do
  case "$1" in
    --build-dir) [ $# -ge 2 ] || die_usage "--build-dir needs a folder"; build_dir="$2"; shift 2 ;;
    --build-dir=*) build_dir="${1#*=}"; shift ;;
    --out) [ $# -ge 2 ] || die_usage "--out needs a file name"; out="$2"; shift 2 ;;
    --out=*) out="${1#*=}"; shift ;;
    --cpu-smoke) cpu_smoke=1; shift ;;
    --dtypes) [ $# -ge 2 ] || die_usage "--dtypes needs a list such as fp32,bf16"; dtypes="$2"; shift 2 ;;
    --dtypes=*) dtypes="${1#*=}"; shift ;;
    -h|--help) usage; exit 0 ;;
    *) die_usage "unknown argument '$1'" ;;
  esac
done
case "$dtypes" in
  ''|,*|*,|*,,*|*[!a-z0-9,]*) die_usage "--dtypes wants names separated by commas, e.g. fp32,bf16, not '$dtypes'" ;;
esac
if [ -z "$build_dir" ]; then
  if [ "$cpu_smoke" = 1 ]; then build_dir="$src/build"; else build_dir="$src/build-cuda"; fi
fi
vecset="$build_dir/vecset"
[ -x "$vecset" ] || die "no vecset program at $vecset (build it with scripts/build-cuda.sh, or pass --build-dir)"
case "$out" in */*) out_dir="$(dirname "$out")" ;; *) out_dir="." ;; esac
[ -d "$out_dir" ] || die "the folder of --out $out does not exist"
[ -w "$out_dir" ] || die "cannot write to the folder of --out $out"

python=""
for cand in python3 /usr/bin/python3; do
  if command -v "$cand" > /dev/null 2>&1 && "$cand" -c 'import json, os' > /dev/null 2>&1; then
    python="$(command -v "$cand")"; break
  fi
done
[ -n "$python" ] || die "python3 is needed to write the JSON (apt-get install python3)"

work="$(mktemp -d "${TMPDIR:-/tmp}/vecset-gpu-bench.XXXXXX")"
trap 'rm -rf "$work"' EXIT

# --- The GPU ------------------------------------------------------------------------------------
gpu_present=0
if command -v nvidia-smi > /dev/null 2>&1 && nvidia-smi > "$work/nvidia-smi.txt" 2>&1; then
  nvidia-smi --query-gpu=name,memory.total,driver_version,compute_cap --format=csv,noheader,nounits \
    > "$work/gpus.csv" 2> /dev/null ||
    nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader,nounits \
      > "$work/gpus.csv" 2> /dev/null || true
  [ -s "$work/gpus.csv" ] && gpu_present=1
fi
if [ "$gpu_present" = 1 ]; then
  echo "GPU: $(head -n 1 "$work/gpus.csv")"
elif [ "$cpu_smoke" = 1 ]; then
  echo "No GPU (nvidia-smi): a CPU smoke run at reduced sizes"
  : > "$work/gpus.csv"
else
  die "no NVIDIA GPU here (nvidia-smi is missing or fails); on a machine without one, try the script with --cpu-smoke"
fi

# --- What this vecset supports ------------------------------------------------------------------
if ! "$vecset" version > "$work/version.txt" 2> "$work/version.err"; then
  die "$vecset version fails: $(tail -n 1 "$work/version.err")"
fi
cat "$work/version.txt"
if ! "$vecset" bench runtime --help > "$work/runtime-help.txt" 2>&1; then
  die "$vecset has no 'bench runtime' command"
fi
has_dtypes=0
has_device=0
grep -q -- '--dtypes' "$work/runtime-help.txt" && has_dtypes=1
grep -q -- '--device' "$work/runtime-help.txt" && has_device=1
if [ "$gpu_present" = 1 ] && ! grep -q 'CUDA available' "$work/version.txt"; then
  echo "warning: $vecset reports CUDA not available: it is a CPU build (build one with scripts/build-cuda.sh)" >&2
fi

runtime_args=(bench runtime --json "$work/runtime.json")
[ "$cpu_smoke" = 0 ] || runtime_args+=(--quick)
if [ "$has_dtypes" = 1 ]; then
  runtime_args+=(--dtypes "$dtypes")
else
  echo "note: this vecset's bench runtime has no --dtypes; it measures its default dtype only"
fi
runtime_device=cpu
if [ "$has_device" = 1 ] && [ "$gpu_present" = 1 ] && [ "$cpu_smoke" = 0 ]; then
  runtime_args+=(--device cuda)
  runtime_device=cuda
elif [ "$has_device" = 0 ]; then
  echo "note: this vecset's bench runtime has no --device option; it measures the CPU only"
fi

# --- The runs -----------------------------------------------------------------------------------
# Each run leaves run-N/ in the work folder: name, argv (NUL-separated), exit, start/end times,
# stdout, stderr, /usr/bin/time's report, and the path of its own JSON result, if any.
time_bin=""
if [ -x /usr/bin/time ] && /usr/bin/time -v true > /dev/null 2>&1; then time_bin=/usr/bin/time; fi
nruns=0
total_runs=2

run_step() {  # run_step NAME RESULT_JSON_OR_EMPTY -- COMMAND...
  local name="$1" result="$2" dir rc start end
  shift 3
  nruns=$((nruns + 1))
  dir="$work/run-$nruns"
  mkdir -p "$dir"
  printf '%s' "$name" > "$dir/name"
  printf '%s\0' "$@" > "$dir/argv"
  printf '%s' "$result" > "$dir/result_path"
  echo "[$nruns/$total_runs] $name: $*"
  start="$(date +%s.%N)"
  if [ -n "$time_bin" ]; then
    if "$time_bin" -v -o "$dir/time" "$@" > "$dir/stdout" 2> "$dir/stderr"; then rc=0; else rc=$?; fi
  else
    if "$@" > "$dir/stdout" 2> "$dir/stderr"; then rc=0; else rc=$?; fi
  fi
  end="$(date +%s.%N)"
  printf '%s\n' "$start" > "$dir/start"
  printf '%s\n' "$end" > "$dir/end"
  printf '%s\n' "$rc" > "$dir/exit"
  if [ "$rc" = 0 ]; then
    echo "      done in $(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.1f", b - a }') s"
  else
    echo "      FAILED with exit $rc: $(tail -n 1 "$dir/stderr")"
  fi
}

golden="$src/tests/data/golden/triposg"
if [ -d "$golden" ]; then
  run_step selftest-golden-triposg "" -- "$vecset" selftest golden "$golden"
else
  echo "note: no $golden; the parity check is left out"
  total_runs=1
fi
run_step bench-runtime "$work/runtime.json" -- "$vecset" "${runtime_args[@]}"

# --- The JSON -----------------------------------------------------------------------------------
mode=gpu
[ "$cpu_smoke" = 0 ] || mode=cpu-smoke
set +e
"$python" - "$work" "$out" "$mode" "$dtypes" "$has_dtypes" "$has_device" "$runtime_device" \
  "$vecset" "$([ -n "$time_bin" ] && echo 1 || echo 0)" <<'EOF'
import datetime, json, os, platform, re, shlex, socket, sys

work, out, mode, dtypes, has_dtypes, has_device, runtime_device, vecset, have_time = sys.argv[1:]
dtypes = dtypes.split(",")

def read(path, default=""):
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            return f.read()
    except OSError:
        return default

def host():
    info = {"hostname": socket.gethostname(), "kernel": platform.release(),
            "machine": platform.machine(), "cpu_count": os.cpu_count()}
    m = re.search(r'^PRETTY_NAME="?([^"\n]*)"?', read("/etc/os-release"), re.M)
    info["os"] = m.group(1) if m else platform.platform()
    m = re.search(r"^model name\s*:\s*(.*)$", read("/proc/cpuinfo"), re.M)
    info["cpu"] = m.group(1).strip() if m else platform.processor() or None
    m = re.search(r"^MemTotal:\s*(\d+) kB", read("/proc/meminfo"), re.M)
    info["memory_gib"] = round(int(m.group(1)) / 1048576, 1) if m else None
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "CUDA_VISIBLE_DEVICES"):
        if var in os.environ:
            info.setdefault("environment", {})[var] = os.environ[var]
    return info

def gpu():
    gpus = []
    for line in read(os.path.join(work, "gpus.csv")).splitlines():
        f = [x.strip() for x in line.split(",")]
        if not f or not f[0]:
            continue
        g = {"name": f[0]}
        try:
            g["memory_mib"] = int(float(f[1]))
        except (IndexError, ValueError):
            g["memory_mib"] = None
        g["driver_version"] = f[2] if len(f) > 2 else None
        if len(f) > 3:
            g["compute_capability"] = f[3]
        gpus.append(g)
    if not gpus:
        return None
    return dict(gpus[0], count=len(gpus), all=gpus)

def cuda():
    m = re.search(r"CUDA Version:\s*([0-9.]+)", read(os.path.join(work, "nvidia-smi.txt")))
    return m.group(1) if m else None

def golden_result(stdout):
    m = re.search(r"(\d+) tensors checked, (\d+) inputs, (\d+) unchecked, (\d+) failed", stdout)
    if not m:
        return None
    checked, inputs, unchecked, failed = map(int, m.groups())
    return {"tensors_checked": checked, "inputs": inputs, "unchecked": unchecked,
            "failed": failed, "passed": failed == 0}

runs, failed = [], []
n = 1
while os.path.isdir(os.path.join(work, "run-%d" % n)):
    d = os.path.join(work, "run-%d" % n)
    n += 1
    name = read(os.path.join(d, "name"))
    argv = [a for a in read(os.path.join(d, "argv")).split("\0") if a]
    rc = int(read(os.path.join(d, "exit"), "-1").strip() or -1)
    seconds = float(read(os.path.join(d, "end"), "0")) - float(read(os.path.join(d, "start"), "0"))
    stdout, stderr = read(os.path.join(d, "stdout")), read(os.path.join(d, "stderr"))
    run = {"name": name, "command": " ".join(shlex.quote(a) for a in argv),
           "seconds": round(seconds, 3), "peak_rss_mb": None, "peak_rss_source": None,
           "exit": rc, "result": None}
    problem = None if rc == 0 else "exit %d" % rc
    result_path = read(os.path.join(d, "result_path"))
    if result_path:
        try:
            with open(result_path, encoding="utf-8") as f:
                run["result"] = json.load(f)
        except (OSError, ValueError) as e:
            if rc == 0:
                problem = "no JSON result at %s (%s)" % (result_path, e)
    elif name.startswith("selftest-golden"):
        run["result"] = golden_result(stdout)
        if rc == 0 and run["result"] is None:
            problem = "no summary line in its output"
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", read(os.path.join(d, "time")))
    if m:
        run["peak_rss_mb"] = round(int(m.group(1)) / 1024, 1)
        run["peak_rss_source"] = "/usr/bin/time -v"
    elif isinstance(run["result"], dict) and isinstance(run["result"].get("peak_rss_mb"), (int, float)):
        run["peak_rss_mb"] = run["result"]["peak_rss_mb"]
        run["peak_rss_source"] = "the command's JSON"
    if problem:
        run["error"] = problem
        tail = stderr.strip().splitlines()[-20:]
        if tail:
            run["stderr_tail"] = tail
        failed.append({"name": name, "command": run["command"], "error": problem})
    runs.append(run)

runtime = next((r["result"] for r in runs if r["name"] == "bench-runtime"), None)
measured = None
if isinstance(runtime, dict):
    by_dtype = runtime.get("dit_by_dtype")
    if isinstance(by_dtype, dict):
        measured = list(by_dtype)
    elif isinstance(by_dtype, list):
        measured = [x.get("dtype") for x in by_dtype if isinstance(x, dict)]
    elif "dit_forward_seconds" in runtime:
        measured = ["fp32"]
version_line = read(os.path.join(work, "version.txt")).strip()
doc = {
    "format": "vecset-gpu-bench/1",
    "created_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
    "mode": mode,
    "host": host(),
    "gpu": gpu(),
    "cuda": cuda(),
    "vecset": vecset,
    "vecset_version": version_line,
    "vecset_cuda_available": "CUDA available" in version_line,
    "dtypes": dtypes,
    "dtypes_supported": has_dtypes == "1",
    "dtypes_measured": measured,
    "runtime_bench_device": runtime_device,
    "runtime_bench_cpu_only": has_device != "1",
    "peak_rss_from_time": have_time == "1",
    "runs": runs,
    "failed": failed,
    "complete": not failed,
}
if has_dtypes != "1":
    doc["notes"] = ["this vecset's bench runtime has no --dtypes: only its default dtype was measured"]
if has_device != "1":
    doc.setdefault("notes", []).append(
        "this vecset's bench runtime has no --device option: its figures are for the CPU")
tmp = "%s.tmp.%d" % (out, os.getpid())
try:
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=2, sort_keys=False)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, out)
except BaseException:
    try:
        os.unlink(tmp)
    except OSError:
        pass
    raise
for f in failed:
    print("gpu-bench.sh: failed: %s (%s): %s" % (f["name"], f["error"], f["command"]),
          file=sys.stderr)
sys.exit(3 if failed else 0)  # 3: written, with failures; anything else: not written
EOF
status=$?
set -e
if [ "$status" = 3 ]; then
  echo "gpu-bench.sh: wrote $out; the measurements named above failed" >&2
  exit 1
elif [ "$status" -ne 0 ]; then
  echo "gpu-bench.sh: could not write $out (see above)" >&2
  exit 1
fi
echo "Wrote $out ($nruns runs)"
