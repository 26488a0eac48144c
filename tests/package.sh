#!/usr/bin/env bash
# settle used as a package by another project, with tests/consumer (a program that designs a
# shaper for the first mode of the cr16 description it loads through the library's own data
# lookup, SETTLE_DATA_DIR unset):
#   install       `cmake --install BUILD` into a prefix under BUILD; the installed `settle`
#                 finds the installed robot data, also after the prefix is moved; tests/consumer
#                 builds against the prefix with find_package(settle), runs from its build tree
#                 and, installed into the prefix, finds the installed data relative to itself.
#                 No library is rebuilt (seconds).
#   subdirectory  tests/consumer with settle's source tree added by add_subdirectory, the
#                 libraries shared (BUILD_SHARED_LIBS=ON) and unoptimised (compiles settle::core
#                 and settle::robot only: EXCLUDE_FROM_ALL); run from the build tree it finds
#                 the source tree's data.
#   shared        (not in CTest: a full second build, minutes) settle built shared in its own
#                 tree with CMAKE_INSTALL_PREFIX, installed, the consumer linked against the
#                 shared libraries, the prefix moved: data found relative to libsettle_robot.so.
# Usage: package.sh install|subdirectory|shared SOURCE_DIR BUILD_DIR [CMAKE [GENERATOR]]
set -u
mode=$1 src=$(cd "$2" && pwd) build=$(cd "$3" && pwd)
cmake=${4:-cmake} generator=${5:-Unix Makefiles}
work=$build/package-test/$mode
fail=0
unset SETTLE_DATA_DIR
py=/usr/bin/python3
[ -x "$py" ] || py=python3
jobs=$(nproc 2>/dev/null || echo 2)

die() { echo "FAIL: $*"; exit 1; }
check() {  # check DESCRIPTION COMMAND...: the command succeeds
  local what=$1; shift
  if ! "$@"; then echo "FAIL: $what"; fail=1; fi
}
run_to() {  # run_to FILE COMMAND...: run, output (stdout+stderr) in FILE; fail with it shown
  local out=$1; shift
  if ! "$@" >"$out" 2>&1; then echo "FAIL: $* exited $?:"; cat "$out"; return 1; fi
}
configure_build() {  # configure_build SOURCE BINARY CMAKE-ARGS...: configure and build, quietly
  local s=$1 b=$2; shift 2
  run_to "$work/configure.log" "$cmake" -G "$generator" -S "$s" -B "$b" "$@" ||
    die "configure of $s failed"
  run_to "$work/build.log" "$cmake" --build "$b" -j "$jobs" || die "build of $s failed"
}
field() {  # field FILE KEY: the word after KEY on its line of the consumer's output
  awk -v k="$2" '{ for (i = 1; i < NF; ++i) if ($i == k) { print $(i + 1); exit } }' "$1"
}
# check_consumer OUTPUT DATA_DIR: the consumer found the robot data in DATA_DIR and printed the
# cr16 model's first mode (the CLI's, to 1e-6) and a ZVD shaper with no vibration at it.
check_consumer() {
  local out=$1 want_dir=$2
  [ "$(field "$out" data_dir)" = "$want_dir" ] ||
    { echo "FAIL: consumer's data_dir is '$(field "$out" data_dir)', expected '$want_dir'"; fail=1; }
  local f z v n
  f=$(field "$out" first_mode_hz) z=$(field "$out" damping) v=$(field "$out" residual_at_mode)
  n=$(field "$out" impulses)
  [ -n "$f" ] && [ -n "$v" ] || { echo "FAIL: consumer printed no mode:"; cat "$out"; fail=1; return; }
  "$py" - "$f" "$z" "$v" "$n" "$cli_first_hz" <<'EOF' || { echo "FAIL: consumer's result:"; cat "$out"; fail=1; }
import sys
f, z, v, n, cli_f = (float(x) for x in sys.argv[1:])
ok = abs(f - cli_f) <= 1e-6 * cli_f and 0 < z < 1 and v < 1e-9 and n >= 3
sys.exit(0 if ok else 1)
EOF
}
first_mode_of() {  # first_mode_of SETTLE: cr16's first mode at 8 kg, home pose, from the CLI
  "$1" modes --robot cr16 --payload-kg 8 --format json |
    "$py" -c "import json,sys; print(repr(json.load(sys.stdin)['modes'][0]['frequency_hz']))"
}
# check_installed_cli PREFIX: PREFIX/bin/settle reads PREFIX/share/settle/robots, where alone
# a copy of cr16 named installed-only is put.
check_installed_cli() {
  local prefix=$1
  cp "$prefix/share/settle/robots/cr16.json" "$prefix/share/settle/robots/installed-only.json"
  check "installed settle modes --robot cr16 ($prefix)" \
    run_to "$work/modes.txt" "$prefix/bin/settle" modes --robot cr16
  check "installed settle reads $prefix/share/settle (robot 'installed-only')" \
    run_to "$work/modes.txt" "$prefix/bin/settle" modes --robot installed-only
  "$prefix/bin/settle" modes --robot nosuch >/dev/null 2>"$work/err"
  grep -qF "in $prefix/share/settle/robots" "$work/err" ||
    { echo "FAIL: unknown-robot message does not name $prefix/share/settle/robots:"; cat "$work/err"; fail=1; }
  rm "$prefix/share/settle/robots/installed-only.json"
}
check_layout() {  # check_layout PREFIX LIBDIR: the installed files a consumer needs
  local p=$1 lib=$2
  for f in include/settle/version.hpp include/settle/design.hpp include/settle/robot_io/dobot.hpp \
           "$lib/cmake/settle/settleConfig.cmake" "$lib/cmake/settle/settleConfigVersion.cmake" \
           "$lib/cmake/settle/settleTargets.cmake" share/settle/robots/cr16.json \
           share/settle/robots/cr16.xml bin/settle bin/settle-mock-robot; do
    [ -e "$p/$f" ] || { echo "FAIL: not installed: $p/$f"; fail=1; }
  done
  [ -e "$p/include/settle/version.hpp.in" ] && { echo "FAIL: version.hpp.in installed"; fail=1; }
  grep -q "kVersion = \"[0-9]" "$p/include/settle/version.hpp" ||
    { echo "FAIL: installed version.hpp is not the generated one"; fail=1; }
}

rm -rf "$work/prefix" "$work/moved" "$work/consumer"
mkdir -p "$work"
case $mode in
install)
  prefix=$work/prefix
  run_to "$work/install.log" "$cmake" --install "$build" --prefix "$prefix" || die "cmake --install failed"
  lib=$(cd "$prefix" && ls -d lib*/cmake/settle 2>/dev/null | head -1) || true
  lib=${lib%/cmake/settle}
  [ -n "$lib" ] || die "no lib*/cmake/settle under $prefix"
  check_layout "$prefix" "$lib"
  cli_first_hz=$(first_mode_of "$prefix/bin/settle") || die "installed settle modes failed"
  check_installed_cli "$prefix"
  # tests/consumer against the prefix: from its build tree it reads the source tree's data
  # (a build tree's code does); installed into the prefix, the prefix's.
  configure_build "$src/tests/consumer" "$work/consumer" -DCMAKE_PREFIX_PATH="$prefix" \
    -DCMAKE_INSTALL_PREFIX="$prefix" -DCMAKE_BUILD_TYPE=Release
  grep -q "settle_DIR:PATH=$prefix/$lib/cmake/settle" "$work/consumer/CMakeCache.txt" ||
    { echo "FAIL: find_package(settle) did not take the prefix's package"; fail=1; }
  check "consumer from its build tree" run_to "$work/consumer.txt" "$work/consumer/settle_consumer"
  check_consumer "$work/consumer.txt" "$src/data"
  install -m 755 "$work/consumer/settle_consumer" "$prefix/bin/settle_consumer"
  check "consumer installed" run_to "$work/consumer.txt" "$prefix/bin/settle_consumer"
  check_consumer "$work/consumer.txt" "$prefix/share/settle"
  # The prefix moved elsewhere: everything still finds its data, relative to itself.
  mv "$prefix" "$work/moved"
  check_installed_cli "$work/moved"
  check "consumer in the moved prefix" run_to "$work/consumer.txt" "$work/moved/bin/settle_consumer"
  check_consumer "$work/consumer.txt" "$work/moved/share/settle"
  ;;
subdirectory)
  cli_first_hz=$(first_mode_of "$build/settle") || die "settle modes failed"
  configure_build "$src/tests/consumer" "$work/build" -DSETTLE_SOURCE_DIR="$src" \
    -DBUILD_SHARED_LIBS=ON
  for t in libsettle_core.so libsettle_robot.so; do
    [ -e "$work/build/settle/$t" ] || { echo "FAIL: $t not built under add_subdirectory"; fail=1; }
  done
  [ -e "$work/build/settle/settle" ] && { echo "FAIL: the CLI was built (EXCLUDE_FROM_ALL)"; fail=1; }
  check "consumer (add_subdirectory)" run_to "$work/consumer.txt" "$work/build/settle_consumer"
  check_consumer "$work/consumer.txt" "$src/data"
  ;;
shared)
  prefix=$work/prefix
  configure_build "$src" "$work/build" -DBUILD_SHARED_LIBS=ON -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_INSTALL_PREFIX="$prefix" -DSETTLE_BUILD_TESTS=OFF -DSETTLE_BUILD_BENCH=OFF \
    -DSETTLE_BUILD_PYTHON=OFF -DSETTLE_BUILD_EXAMPLES=OFF
  run_to "$work/install.log" "$cmake" --install "$work/build" || die "cmake --install failed"
  lib=$(cd "$prefix" && ls -d lib*/cmake/settle | head -1)
  lib=${lib%/cmake/settle}
  check_layout "$prefix" "$lib"
  ls "$prefix/$lib"/libsettle_robot.so* >/dev/null 2>&1 || { echo "FAIL: no shared libsettle_robot"; fail=1; }
  cli_first_hz=$(first_mode_of "$prefix/bin/settle") || die "installed settle modes failed"
  check_installed_cli "$prefix"
  configure_build "$src/tests/consumer" "$work/consumer" -DCMAKE_PREFIX_PATH="$prefix" \
    -DCMAKE_BUILD_TYPE=Release
  check "consumer linked to the shared libraries" run_to "$work/consumer.txt" "$work/consumer/settle_consumer"
  check_consumer "$work/consumer.txt" "$prefix/share/settle"
  # Moved, the libraries are found through LD_LIBRARY_PATH (the consumer's RPATH names the old
  # prefix) and the data relative to libsettle_robot.so.
  mv "$prefix" "$work/moved"
  check_installed_cli "$work/moved"
  check "consumer with the moved libraries" run_to "$work/consumer.txt" \
    env LD_LIBRARY_PATH="$work/moved/$lib" "$work/consumer/settle_consumer"
  check_consumer "$work/consumer.txt" "$work/moved/share/settle"
  ;;
*) die "unknown mode '$mode' (install, subdirectory or shared)" ;;
esac
[ $fail = 0 ] && rm -rf "$work/prefix" "$work/moved"
exit $fail
