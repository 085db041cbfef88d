#!/usr/bin/env bash
# Installs the Debian packages modelcap needs that are missing on this machine.
# As root it runs apt-get; otherwise it names the packages and how to install them.
set -euo pipefail

PACKAGES=(
  cmake ninja-build pkg-config g++
  libzmq3-dev cppzmq-dev libprotobuf-dev protobuf-compiler
  libopencv-dev libeigen3-dev libcli11-dev libyaml-cpp-dev nlohmann-json3-dev
  libzstd-dev liblz4-dev zlib1g-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libjs-three
)
# Third-party checkers used by the test suite (real clients nobody here wrote).
TEST_PACKAGES=(nodejs npm view3dscene assimp-utils chromium-headless-shell)

want=("${PACKAGES[@]}")
if [[ "${1:-}" == "--with-test-tools" ]]; then
  want+=("${TEST_PACKAGES[@]}")
fi

missing=()
for p in "${want[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    # A tool may be present without its Debian package (e.g. node from elsewhere).
    case "$p" in
      nodejs) command -v node >/dev/null 2>&1 && continue ;;
      npm) command -v npm >/dev/null 2>&1 && continue ;;
    esac
    missing+=("$p")
  fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
  exit 0
fi

if [[ $(id -u) -ne 0 ]]; then
  echo "modelcap: missing Debian packages: ${missing[*]}" >&2
  echo "install them with:  sudo apt-get install -y ${missing[*]}" >&2
  exit 1
fi

echo "modelcap: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
