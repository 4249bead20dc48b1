#!/usr/bin/env bash
# System packages the test suite needs (scripts/packages.txt, one Debian package a line),
# installed from Debian's archive when missing. Idempotent: a machine that has them all
# does nothing and needs no network.
set -euo pipefail
cd "$(dirname "$0")/.."

# usage: install-deps.sh [build]   (build: only the packages marked `build`)
only=${1:-}
missing=()
while read -r pkg tag _; do
  case "${pkg:-#}" in \#*) continue ;; esac
  if [ -n "$only" ] && [ "${tag:-}" != "$only" ]; then continue; fi
  if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$pkg")
  fi
done < scripts/packages.txt
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all system packages present"
  exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
  echo "install-deps: missing ${missing[*]}: run as root or install them" >&2
  exit 1
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
