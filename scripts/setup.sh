#!/usr/bin/env bash
# Installs what settle needs on Debian 12 (only the packages that are missing; needs root or
# sudo for that) and builds it in build/. Used by scripts/demo.sh and scripts/test.sh.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(build-essential cmake g++ libeigen3-dev libmujoco-dev libcli11-dev nlohmann-json3-dev
          libgtest-dev libbenchmark-dev pybind11-dev python3-dev python3-numpy python3-scipy
          python3-pytest python3-venv python3-setuptools python3-wheel clang libclang-rt-dev llvm)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "settle: installing ${missing[*]}"
  if [ "$(id -u)" = 0 ]; then sudo=(); else sudo=(sudo); fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -q
  "${sudo[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DPython3_EXECUTABLE=/usr/bin/python3 >/dev/null
cmake --build build -j "$jobs"
