#!/usr/bin/env bash
# Installs everything kuri-customizer needs into ./.venv: Debian packages (when run as root or
# with sudo), torch 2.13.0 (the CPU build; see README for other machines), the package itself
# (editable) with its audio, text, test and ros2 extras. Safe to run again; it only adds what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(libasound2-dev chromium fonts-dejavu-core libegl1 libgl1 libosmesa6 ffmpeg)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "installing Debian packages: ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
# The local CPU build; an unpinned torch would pull a multi-GB CUDA build.
.venv/bin/python -c "import torch" 2>/dev/null || .venv/bin/python -m pip install -q "torch==${TORCH_VERSION:-2.13.0}"
.venv/bin/python -m pip install -q -e ".[audio,text,test,ros2]"
echo "installed: $(.venv/bin/kuri-customizer --version 2>/dev/null || echo kuri-customizer)"
