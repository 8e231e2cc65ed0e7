#!/bin/sh
# Installs every package the project builds, tests and benchmarks with, from
# Debian 12 (bookworm) packages. Idempotent: packages already present are kept.
# Runs as root, or through sudo when not root.
set -eu

packages="
  build-essential cmake ninja-build pkg-config git
  catch2 libeigen3-dev libspdlog-dev libfmt-dev libcli11-dev nlohmann-json3-dev
  libtomlplusplus-dev libbenchmark-dev
  can-utils tshark jq clang libclang-rt-14-dev
  gnuplot-nox parallel
  python3-can python3-pip python3-setuptools python3-wheel
"

if [ "$(id -u)" -eq 0 ]; then sudo=""; else sudo="sudo"; fi

missing=""
for p in $packages; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing="$missing $p"
  fi
done

if [ -z "$missing" ]; then
  exit 0
fi

echo "install-deps: installing:$missing"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
# shellcheck disable=SC2086
$sudo apt-get install -y -qq --no-install-recommends $missing
