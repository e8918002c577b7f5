#!/usr/bin/env bash
# Builds vecset against a CUDA build of LibTorch 2.x (instead of Debian's CPU-only LibTorch 1.13)
# and shows that the program runs and sees the GPU.
#
# Usage: scripts/build-cuda.sh [--libtorch DIR] [--build-dir DIR] [--check-only] [--runtime-only]
#                              [-j N]
#   --libtorch DIR   a LibTorch folder (holding share/cmake/Torch/TorchConfig.cmake) or a CMake
#                    prefix with Torch/TorchConfig.cmake under it. Without it, the LibTorch of an
#                    installed pip torch is used (python3, then /usr/bin/python3).
#   --build-dir DIR  build folder (default: build-cuda in the source tree)
#   --check-only     only check the prerequisites; exit 0 when all are there, 2 when not
#   --runtime-only   configure with -DVECSET_RUNTIME_ONLY=ON (no Embree/assimp/tests/benchmarks);
#                    chosen automatically for a LibTorch built with the old C++ ABI
#   -j N             parallel build jobs (default: the number of cores)
#
# Before configuring it checks, one line each ("ok: ..." or "missing: ... (how to get it)"):
# the NVIDIA driver (nvidia-smi) and its CUDA version, the CUDA toolkit's nvcc, that LibTorch is
# a CUDA build of version 2 or later whose CUDA major version matches nvcc's, g++ >= 9,
# cmake >= 3.18 and ninja. Anything missing: exit 2 with the list, nothing configured.
# Then: cmake -G Ninja (Release) into the build folder, the build, `vecset version` and
# `vecset inspect --help`. Exit 1 when configuring, building or the final run fails.
set -euo pipefail

src="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
libtorch_arg=""
build_dir=""
check_only=0
runtime_only=0
jobs="$(nproc 2>/dev/null || echo 2)"

usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//'; }
die_usage() { echo "build-cuda.sh: $*" >&2; echo "run scripts/build-cuda.sh --help for the usage" >&2; exit 64; }

while [ $# -gt 0 ]; do
  case "$1" in
    --libtorch) [ $# -ge 2 ] || die_usage "--libtorch needs a folder"; libtorch_arg="$2"; shift 2 ;;
    --libtorch=*) libtorch_arg="${1#*=}"; shift ;;
    --build-dir) [ $# -ge 2 ] || die_usage "--build-dir needs a folder"; build_dir="$2"; shift 2 ;;
    --build-dir=*) build_dir="${1#*=}"; shift ;;
    --check-only) check_only=1; shift ;;
    --runtime-only) runtime_only=1; shift ;;
    -j) [ $# -ge 2 ] || die_usage "-j needs a number"; jobs="$2"; shift 2 ;;
    -j*) jobs="${1#-j}"; shift ;;
    -h|--help) usage; exit 0 ;;
    *) die_usage "unknown argument '$1'" ;;
  esac
done
case "$jobs" in ''|*[!0-9]*) die_usage "-j wants a number, not '$jobs'" ;; esac
if [ -z "$build_dir" ]; then
  build_dir="$src/build-cuda"
else
  case "$build_dir" in /*) ;; *) build_dir="$PWD/$build_dir" ;; esac
fi

missing=()
ok() { echo "ok: $*"; }
miss() { echo "missing: $*"; missing+=("$*"); }
warn() { echo "warning: $*"; }

# version_ge A B: A >= B for dotted versions.
version_ge() { [ "$(printf '%s\n%s\n' "$2" "$1" | sort -V | head -n 1)" = "$2" ]; }
major() { echo "${1%%.*}"; }

scratch="$(mktemp -d "${TMPDIR:-/tmp}/vecset-build-cuda.XXXXXX")"
trap 'rm -rf "$scratch"' EXIT

echo "Checking what a CUDA build of vecset needs (source: $src)"

# --- The NVIDIA driver --------------------------------------------------------------------------
driver_cuda=""
gpu_arch=""
if ! command -v nvidia-smi > /dev/null 2>&1; then
  miss "nvidia-smi: no NVIDIA driver on this machine (install the NVIDIA driver for the GPU, e.g. Debian's nvidia-driver package or NVIDIA's .run installer; a machine without an NVIDIA GPU cannot run a CUDA build)"
elif ! nvidia-smi > "$scratch/smi.txt" 2>&1; then
  miss "nvidia-smi fails: $(head -n 1 "$scratch/smi.txt") (the NVIDIA kernel driver is not loaded or does not match its user-space tools; reinstall the driver or reboot)"
else
  driver_cuda="$(sed -n 's/.*CUDA Version: *\([0-9][0-9.]*\).*/\1/p' "$scratch/smi.txt" | head -n 1)"
  gpus="$(nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>/dev/null | paste -sd ';' - || true)"
  gpu_arch="$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader 2>/dev/null | head -n 1 | tr -d ' ' || true)"
  case "$gpu_arch" in [0-9]*.[0-9]*) ;; *) gpu_arch="" ;; esac
  if [ -n "$driver_cuda" ]; then
    ok "nvidia-smi: ${gpus:-a GPU}; the driver supports CUDA $driver_cuda"
  else
    ok "nvidia-smi: ${gpus:-a GPU}"
    warn "nvidia-smi does not state the driver's CUDA version; the driver/LibTorch check is skipped"
  fi
fi

# --- The CUDA toolkit (nvcc) --------------------------------------------------------------------
nvcc=""
for cand in ${CUDA_HOME:+"$CUDA_HOME/bin/nvcc"} ${CUDA_PATH:+"$CUDA_PATH/bin/nvcc"} \
            /usr/local/cuda/bin/nvcc "$(command -v nvcc 2>/dev/null || true)"; do
  if [ -n "$cand" ] && [ -x "$cand" ]; then nvcc="$cand"; break; fi
done
nvcc_version=""
cuda_home=""
if [ -z "$nvcc" ]; then
  miss "nvcc: no CUDA toolkit found in \$CUDA_HOME, /usr/local/cuda or PATH (LibTorch's CMake needs it for a CUDA build: install the CUDA toolkit from developer.nvidia.com/cuda-downloads, same major version as LibTorch's CUDA, or set CUDA_HOME)"
else
  nvcc_version="$("$nvcc" --version 2>/dev/null | sed -n 's/.*release \([0-9][0-9.]*\).*/\1/p' | head -n 1)"
  cuda_home="$(cd "$(dirname "$nvcc")/.." && pwd)"
  if [ -z "$nvcc_version" ]; then
    miss "a working nvcc: $nvcc does not print its version (reinstall the CUDA toolkit)"
  else
    ok "nvcc $nvcc_version: $nvcc (CUDA toolkit $cuda_home)"
  fi
fi

# --- LibTorch -----------------------------------------------------------------------------------
# torch_dir: the folder with TorchConfig.cmake; torch_prefix: what goes into CMAKE_PREFIX_PATH.
torch_dir=""
torch_prefix=""
torch_version=""
torch_cuda=""       # CUDA version LibTorch was built for ("" when CPU-only or unknown)
torch_is_cuda=""    # yes / no
torch_abi=""        # 0 / 1 from TorchConfig.cmake
python_abi=""       # 0 / 1 from torch._C._GLIBCXX_USE_CXX11_ABI
torch_lib=""
torch_origin=""

find_torch_config() {  # prints the folder holding TorchConfig.cmake under $1, if any
  local d
  for d in "$1" "$1/Torch" "$1/share/cmake/Torch" "$1/lib/cmake/Torch" "$1/lib64/cmake/Torch"; do
    if [ -f "$d/TorchConfig.cmake" ]; then (cd "$d" && pwd); return 0; fi
  done
  return 1
}

get_libtorch_url="pip install torch --index-url https://download.pytorch.org/whl/cuXYZ with the cuXYZ of the CUDA toolkit${nvcc_version:+ (nvcc $nvcc_version)}, or download LibTorch (CUDA, cxx11 ABI) from pytorch.org and pass --libtorch DIR"

if [ -n "$libtorch_arg" ]; then
  if [ ! -d "$libtorch_arg" ]; then
    miss "LibTorch: --libtorch $libtorch_arg is not a folder ($get_libtorch_url)"
  elif ! torch_dir="$(find_torch_config "$libtorch_arg")"; then
    torch_dir=""
    miss "LibTorch: no TorchConfig.cmake in $libtorch_arg, its Torch/, share/cmake/Torch/ or lib/cmake/Torch/ (pass the unpacked libtorch/ folder; $get_libtorch_url)"
  else
    torch_prefix="$(cd "$libtorch_arg" && pwd)"
    torch_origin="--libtorch $libtorch_arg"
  fi
else
  # The LibTorch inside a pip torch: the first interpreter whose torch has CMake files.
  notes=()
  seen=""
  for py in python3 /usr/bin/python3; do
    py_path="$(command -v "$py" 2>/dev/null || true)"
    [ -n "$py_path" ] || continue
    case " $seen " in *" $py_path "*) continue ;; esac
    seen="$seen $py_path"
    if ! timeout 120 "$py_path" - > "$scratch/torch.txt" 2> "$scratch/torch.err" <<'EOF'
import os, torch, torch.utils
print("version=" + torch.__version__)
print("cuda=" + (torch.version.cuda or ""))
print("abi=" + str(int(bool(torch._C._GLIBCXX_USE_CXX11_ABI))))
print("prefix=" + torch.utils.cmake_prefix_path)
print("lib=" + os.path.join(os.path.dirname(torch.__file__), "lib"))
EOF
    then
      notes+=("$py_path has no importable torch ($(tail -n 1 "$scratch/torch.err"))")
      continue
    fi
    v="$(sed -n 's/^version=//p' "$scratch/torch.txt")"
    p="$(sed -n 's/^prefix=//p' "$scratch/torch.txt")"
    if ! d="$(find_torch_config "$p")"; then
      notes+=("$py_path has torch $v without CMake files at $p (Debian's python3-torch ships none)")
      continue
    fi
    torch_dir="$d"
    torch_prefix="$p"
    torch_version="$v"
    torch_cuda="$(sed -n 's/^cuda=//p' "$scratch/torch.txt")"
    python_abi="$(sed -n 's/^abi=//p' "$scratch/torch.txt")"
    torch_lib="$(sed -n 's/^lib=//p' "$scratch/torch.txt")"
    torch_origin="pip torch of $py_path"
    if [ -n "$torch_cuda" ]; then torch_is_cuda=yes; else torch_is_cuda=no; fi
    break
  done
  if [ -z "$torch_dir" ]; then
    detail=""
    [ ${#notes[@]} -eq 0 ] || detail="; $(printf '%s; ' "${notes[@]}")"
    detail="${detail%; }"
    miss "LibTorch: no --libtorch given and no pip torch with CMake files${detail} ($get_libtorch_url)"
  fi
fi

if [ -n "$torch_dir" ]; then
  torch_root="$(cd "$torch_dir/../../.." && pwd)"
  if [ -z "$torch_lib" ]; then
    for d in "$torch_root/lib" "$torch_root/lib64" "$(cd "$torch_dir/../.." && pwd)"; do
      if ls "$d"/libtorch.so* > /dev/null 2>&1 || ls "$d"/libtorch_cpu.so* > /dev/null 2>&1; then
        torch_lib="$d"; break
      fi
    done
  fi
  if [ -z "$torch_version" ]; then
    if [ -f "$torch_root/build-version" ]; then
      torch_version="$(head -n 1 "$torch_root/build-version")"
    elif [ -f "$torch_dir/TorchConfigVersion.cmake" ]; then
      torch_version="$(sed -n 's/^ *set(PACKAGE_VERSION "\([^"]*\)").*/\1/p' "$torch_dir/TorchConfigVersion.cmake" | head -n 1)"
    fi
  fi
  torch_abi="$(grep -ho '_GLIBCXX_USE_CXX11_ABI=[01]' "$torch_dir/TorchConfig.cmake" | head -n 1 | cut -d= -f2 || true)"
  [ -n "$torch_abi" ] || torch_abi="$python_abi"

  # Is it a CUDA build? pip: torch.version.cuda; a LibTorch folder: its CUDA libraries.
  has_cuda_libs=no
  if [ -n "$torch_lib" ] && { ls "$torch_lib"/libtorch_cuda.so* > /dev/null 2>&1 || \
                              ls "$torch_lib"/libc10_cuda.so* > /dev/null 2>&1; }; then
    has_cuda_libs=yes
  fi
  if [ -z "$torch_is_cuda" ]; then torch_is_cuda="$has_cuda_libs"; fi
  if [ "$torch_is_cuda" = yes ] && [ -z "$torch_cuda" ]; then
    # The CUDA version of a LibTorch folder: build-version's +cuXYZ, else its bundled libcudart.
    tag="$(printf '%s' "$torch_version" | sed -n 's/.*+cu\([0-9]*\).*/\1/p')"
    if [ -n "$tag" ] && [ "${#tag}" -ge 3 ]; then
      torch_cuda="${tag%?}.${tag: -1}"
    else
      for rt in "$torch_lib"/libcudart*.so.*; do
        [ -e "$rt" ] || continue
        torch_cuda="$(basename "$rt" | sed -n 's/.*\.so\.\([0-9][0-9]*\).*/\1/p')"
        break
      done
    fi
  fi

  label="LibTorch ${torch_version:-of unknown version} ($torch_origin; $torch_dir)"
  if [ "$torch_is_cuda" = yes ]; then
    if [ -n "$torch_lib" ] && [ "$has_cuda_libs" = no ]; then
      miss "the CUDA libraries of $label: no libtorch_cuda.so or libc10_cuda.so in $torch_lib (reinstall it; $get_libtorch_url)"
    else
      ok "$label is a CUDA build (CUDA ${torch_cuda:-version unknown})"
    fi
  else
    miss "a CUDA build of LibTorch: $label is CPU-only, no libtorch_cuda.so/libc10_cuda.so in ${torch_lib:-its lib folder} ($get_libtorch_url)"
  fi
  tv="${torch_version%%+*}"
  if [ -z "$tv" ]; then
    warn "the version of $label is unknown; LibTorch 2.x is expected"
  elif version_ge "$tv" 2; then
    ok "LibTorch $tv is 2.x or later"
  else
    miss "LibTorch 2.x: the LibTorch found is $tv ($get_libtorch_url)"
  fi
  if [ -n "$python_abi" ] && [ -n "$torch_abi" ] && [ "$python_abi" != "$torch_abi" ]; then
    warn "torch._C._GLIBCXX_USE_CXX11_ABI=$python_abi but TorchConfig.cmake passes _GLIBCXX_USE_CXX11_ABI=$torch_abi; the build follows TorchConfig.cmake"
  fi
fi

# --- CUDA versions agree ------------------------------------------------------------------------
if [ "$torch_is_cuda" = yes ] && [ -n "$torch_cuda" ] && [ -n "$nvcc_version" ]; then
  if [ "$(major "$torch_cuda")" = "$(major "$nvcc_version")" ]; then
    ok "CUDA major versions agree: LibTorch $torch_cuda, nvcc $nvcc_version"
  else
    miss "matching CUDA versions: LibTorch was built for CUDA $torch_cuda but nvcc is $nvcc_version (install CUDA toolkit $(major "$torch_cuda").x and point CUDA_HOME at it, or use a LibTorch built for CUDA $(major "$nvcc_version").x)"
  fi
elif [ "$torch_is_cuda" = yes ] && [ -n "$nvcc_version" ]; then
  warn "LibTorch's CUDA version is unknown; cannot compare it with nvcc $nvcc_version"
fi
if [ "$torch_is_cuda" = yes ] && [ -n "$torch_cuda" ] && [ -n "$driver_cuda" ]; then
  if [ "$(major "$driver_cuda")" -lt "$(major "$torch_cuda")" ]; then
    miss "a driver for CUDA $torch_cuda: the NVIDIA driver supports CUDA $driver_cuda only (update the NVIDIA driver, or use a LibTorch built for CUDA $(major "$driver_cuda").x)"
  elif ! version_ge "$driver_cuda" "$torch_cuda"; then
    warn "the driver supports CUDA $driver_cuda, LibTorch was built for $torch_cuda: this relies on CUDA's minor-version compatibility; update the driver if kernels fail to load"
  fi
fi

# --- Compiler and build tools -------------------------------------------------------------------
cxx="${CXX:-g++}"
if ! command -v "$cxx" > /dev/null 2>&1; then
  miss "g++ >= 9: no $cxx (apt-get install g++)"
else
  gxx_version="$("$cxx" -dumpfullversion -dumpversion 2>/dev/null | head -n 1)"
  if [ -n "$gxx_version" ] && version_ge "$gxx_version" 9; then
    ok "$cxx $gxx_version"
  else
    miss "g++ >= 9: $cxx is ${gxx_version:-of unknown version} (apt-get install g++, or set CXX)"
  fi
  # LibTorch's CMake enables CUDA, so nvcc must accept this host compiler.
  if [ -n "$nvcc_version" ] && [ -n "${gxx_version:-}" ]; then
    printf '__global__ void vecset_probe() {}\nint main() { return 0; }\n' > "$scratch/probe.cu"
    if "$nvcc" -ccbin "$(command -v "$cxx")" -c "$scratch/probe.cu" -o "$scratch/probe.o" \
         > "$scratch/probe.log" 2>&1; then
      ok "nvcc $nvcc_version compiles with $cxx $gxx_version as its host compiler"
    else
      miss "a host compiler nvcc $nvcc_version accepts: it fails with $cxx $gxx_version: $(grep -m 1 -i 'error' "$scratch/probe.log" || head -n 1 "$scratch/probe.log") (install a g++ this CUDA release supports and set CXX and CUDAHOSTCXX to it)"
    fi
  fi
fi

if ! command -v cmake > /dev/null 2>&1; then
  miss "cmake >= 3.18 (apt-get install cmake)"
else
  cmake_version="$(cmake --version | sed -n 's/^cmake version \([0-9][0-9.]*\).*/\1/p')"
  if version_ge "$cmake_version" 3.18; then
    ok "cmake $cmake_version"
  else
    miss "cmake >= 3.18: this is $cmake_version (pip install cmake, or a newer distribution package)"
  fi
fi
ninja_bin="$(command -v ninja 2>/dev/null || command -v ninja-build 2>/dev/null || true)"
if [ -z "$ninja_bin" ]; then
  miss "ninja (apt-get install ninja-build)"
else
  ok "ninja $("$ninja_bin" --version)"
fi

# --- The C++ ABI --------------------------------------------------------------------------------
# The project takes _GLIBCXX_USE_CXX11_ABI from LibTorch's TorchConfig.cmake (the torch target's
# compile options reach every target), so all of vecset is compiled with LibTorch's ABI. Debian's
# C++ libraries (libtinygltf, libassimp, GoogleTest, Google Benchmark) use the new ABI: with an
# old-ABI LibTorch the full build cannot link against them, so the runtime-only configuration is
# built instead (header-only tinygltf, no assimp/Embree/tests/benchmarks).
if [ "$torch_abi" = 0 ]; then
  warn "LibTorch uses the old C++ ABI (_GLIBCXX_USE_CXX11_ABI=0). vecset is compiled with LibTorch's ABI, while Debian's libtinygltf, libassimp, GoogleTest and Google Benchmark use the new one: a full build would fail to link (undefined references to std::string functions). This build is therefore runtime-only (-DVECSET_RUNTIME_ONLY=ON, tinygltf from its header; no tests, no OBJ/PLY via assimp, no Embree). For the full build use a LibTorch with the new ABI: pip torch >= 2.7, or the 'cxx11 ABI' LibTorch download."
  runtime_only=1
elif [ "$torch_abi" = 1 ]; then
  ok "LibTorch uses the new C++ ABI (_GLIBCXX_USE_CXX11_ABI=1), as Debian's libraries do"
elif [ -n "$torch_dir" ]; then
  warn "LibTorch's C++ ABI is unknown (no _GLIBCXX_USE_CXX11_ABI in $torch_dir/TorchConfig.cmake)"
fi

echo
if [ ${#missing[@]} -gt 0 ]; then
  echo "Missing for a CUDA build (${#missing[@]}); nothing was configured:"
  printf '  - %s\n' "${missing[@]}"
  exit 2
fi
if [ "$check_only" = 1 ]; then
  echo "All checks passed: scripts/build-cuda.sh${libtorch_arg:+ --libtorch $libtorch_arg} builds vecset for CUDA."
  exit 0
fi

# --- Configure, build, run ----------------------------------------------------------------------
cmake_args=(-S "$src" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=Release
            "-DCMAKE_PREFIX_PATH=$torch_prefix" "-DTorch_DIR=$torch_dir"
            "-DCMAKE_MAKE_PROGRAM=$ninja_bin"
            "-DCMAKE_CUDA_COMPILER=$nvcc" "-DCUDAToolkit_ROOT=$cuda_home"
            "-DCUDA_TOOLKIT_ROOT_DIR=$cuda_home"
            # Keep libtorch_cuda.so linked even where the linker drops unused libraries by
            # default: without it CUDA is silently unavailable.
            "-DCMAKE_EXE_LINKER_FLAGS=-Wl,--no-as-needed"
            "-DCMAKE_SHARED_LINKER_FLAGS=-Wl,--no-as-needed")
[ -z "$gpu_arch" ] || cmake_args+=("-DTORCH_CUDA_ARCH_LIST=$gpu_arch")
if [ "$runtime_only" = 1 ]; then
  cmake_args+=(-DVECSET_RUNTIME_ONLY=ON -DCMAKE_DISABLE_FIND_PACKAGE_TinyGLTF=ON)
fi

# A build folder configured with another LibTorch keeps that one's cached library paths.
if [ -f "$build_dir/CMakeCache.txt" ]; then
  cached="$(sed -n 's/^Torch_DIR:[A-Z]*=//p' "$build_dir/CMakeCache.txt" | head -n 1)"
  if [ -n "$cached" ] && [ "$(cd "$cached" 2>/dev/null && pwd || echo "$cached")" != "$torch_dir" ]; then
    echo "build-cuda.sh: $build_dir was configured with the LibTorch at $cached, not $torch_dir; remove it or choose another --build-dir" >&2
    exit 1
  fi
fi
echo "Configuring $build_dir"
echo "+ cmake ${cmake_args[*]}"
if ! CUDA_HOME="$cuda_home" CUDACXX="$nvcc" cmake "${cmake_args[@]}"; then
  echo >&2
  echo "build-cuda.sh: configuring failed (see above)." >&2
  echo "  'Failed to find nvToolsExt': LibTorch older than 2.5 with a CUDA 12 toolkit without nvToolsExt; use torch >= 2.5." >&2
  echo "  A CUDA compiler identification error: nvcc does not accept the host compiler; set CUDAHOSTCXX." >&2
  exit 1
fi
echo "Building $build_dir with $jobs jobs"
if ! cmake --build "$build_dir" -j "$jobs"; then
  echo "build-cuda.sh: the build failed (see above)." >&2
  exit 1
fi

vecset="$build_dir/vecset"
[ -x "$vecset" ] || { echo "build-cuda.sh: the build left no $vecset" >&2; exit 1; }
echo
echo "+ $vecset version"
if ! version_line="$("$vecset" version)"; then
  echo "build-cuda.sh: $vecset version failed" >&2
  exit 1
fi
echo "$version_line"
if ! "$vecset" inspect --help > /dev/null; then
  echo "build-cuda.sh: $vecset inspect --help failed" >&2
  exit 1
fi
echo "ok: $vecset inspect --help"
if command -v ldd > /dev/null 2>&1; then
  libs="$(ldd "$vecset" 2>&1 || true)"
  case "$libs" in
    *libtorch_cuda.so*) echo "ok: $vecset loads libtorch_cuda.so" ;;
    *) echo "build-cuda.sh: $vecset does not load libtorch_cuda.so; CUDA will not be available" >&2
       exit 1 ;;
  esac
fi
case "$version_line" in
  *"CUDA available"*) echo "ok: vecset sees CUDA" ;;
  *) echo "build-cuda.sh: vecset was built against $torch_dir but reports CUDA not available (check nvidia-smi and the driver/LibTorch CUDA versions above)" >&2
     exit 1 ;;
esac
if [ "$runtime_only" = 1 ]; then
  echo "Built $vecset for CUDA (runtime-only configuration)."
else
  echo "Built $vecset for CUDA."
fi
