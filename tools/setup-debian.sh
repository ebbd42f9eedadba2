#!/usr/bin/env bash
# Install the Debian packages jetgen's toolchain stages need, only those missing.
# Idempotent: when everything is present it runs dpkg-query once and exits.
set -euo pipefail
# clang's runtime libraries carry libFuzzer and the sanitizers (make fuzz, tests/test_fuzz.py).
# cppcheck (its MISRA addon) and gcc's -fanalyzer back make check-c.
packages=(gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm clang libclang-rt-dev cppcheck)
missing=()
for p in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)
  [ "$status" = "install ok installed" ] || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if ! command -v apt-get >/dev/null 2>&1; then
  echo "setup: missing Debian packages (${missing[*]}) and no apt-get on this machine" >&2
  exit 1
fi
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
echo "setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
