#!/usr/bin/env bash
# Installs every Debian package hri needs to build, run and test. Idempotent: a package that is
# already installed is skipped, and when nothing is missing this does nothing (no apt-get update).
# Later issues add their packages to the list below; this is the only install script.
set -euo pipefail

packages=(
  # build
  build-essential cmake pkg-config git
  # storage: SQLite, libcrypto (SHA-256, Ed25519, AES-GCM), JSON
  libsqlite3-dev sqlite3 libssl-dev nlohmann-json3-dev
  # api/server: Boost.Beast/Asio 1.74
  libboost1.74-dev libboost-system1.74-dev
  # perception
  libopencv-dev libopencv-contrib-dev opencv-data libeigen3-dev libfreenect-dev zlib1g-dev
  libpng-dev libjpeg-dev
  libpocketsphinx-dev pocketsphinx-en-us libsphinxbase-dev espeak-ng libespeak-ng-dev sox
  # the live microphone and the robot's speaker (ALSA)
  libasound2-dev
  # speech evaluation: the recordings with transcripts of pocketsphinx-testdata
  pocketsphinx-testdata
  # tests
  catch2 clang-format python3 curl
  # fuzzers (scripts/fuzz.sh): clang with libFuzzer
  clang libclang-rt-dev
  # the dashboard's browser tests (tests/web): Debian's chromium, driven by playwright-core
  chromium
)
# Node.js and npm only where they are missing: on some images `apt-get install npm` conflicts
# with a Node.js installed another way.
if ! command -v node >/dev/null 2>&1; then packages+=(nodejs); fi
if ! command -v npm >/dev/null 2>&1; then packages+=(npm); fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "install-deps: installing ${missing[*]}" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
