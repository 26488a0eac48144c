#!/usr/bin/env bash
# The libraries' layers (docs/architecture.md): core ← io ← robot ← twin, robot_io on core and
# io. A library may use symbols only of the libraries below it: this fails when one of its
# undefined symbols is defined by a library above it or beside it, or, for core, io and
# robot_io, by MuJoCo.
# Usage: check_layers.sh CORE IO ROBOT TWIN ROBOT_IO MUJOCO   (the library files)
set -euo pipefail
[ $# -eq 6 ] || { echo "usage: $0 CORE IO ROBOT TWIN ROBOT_IO MUJOCO" >&2; exit 2; }
core=$1 io=$2 robot=$3 twin=$4 robot_io=$5 mujoco=$6
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# nm -D for shared objects (their dynamic symbols), plain nm for static archives.
nm_of() { case "$1" in *.so | *.so.*) nm -D "$@" ;; *) nm "$@" ;; esac; }
defined() { nm_of "$1" --defined-only -g 2>/dev/null | awk 'NF >= 3 && $2 != "U" {print $3}' | sort -u; }
undefined() { nm_of "$1" -u 2>/dev/null | awk '$1 == "U" {print $2}' | sort -u; }

for lib in core io robot twin robot_io mujoco; do
  file=${!lib}
  [ -f "$file" ] || { echo "check_layers: no library file '$file' for $lib" >&2; exit 2; }
  defined "$file" >"$tmp/$lib.defined"
  undefined "$file" >"$tmp/$lib.undefined"
  [ -s "$tmp/$lib.defined" ] || { echo "check_layers: '$file' defines no symbols" >&2; exit 2; }
done

status=0
# check LIB FORBIDDEN...: none of LIB's undefined symbols may be defined by a FORBIDDEN library.
check() {
  local lib=$1
  shift
  for other in "$@"; do
    local hits
    hits=$(comm -12 "$tmp/$lib.undefined" "$tmp/$other.defined" | head -5)
    if [ -n "$hits" ]; then
      echo "FAIL: settle::$lib uses settle::$other (a layer above it or beside it):" >&2
      echo "$hits" | c++filt | sed 's/^/  /' >&2
      status=1
    fi
  done
}
check core io robot twin robot_io mujoco
check io robot twin robot_io mujoco
check robot twin robot_io
check robot_io robot twin mujoco
[ $status -eq 0 ] && echo "layers: core ← io ← robot ← twin, robot_io on core and io: ok"
exit $status
