# Shared by the tests/cli_*.sh contract scripts: `source "$(dirname "$0")/cli_lib.sh" "$1"`.
# Sets settle (the executable under test), tmp (a scratch folder removed on exit) and fail
# (0 until a check fails; end the script with `exit $fail`), and defines the checks.
set -u
settle=$1
fail=0
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

expect_code() {  # expect_code CODE DESCRIPTION -- ARGS...: run settle ARGS, check the exit code
  local want=$1 what=$2; shift 3
  "$settle" "$@" >"$tmp/out" 2>"$tmp/err"
  local got=$?
  if [ "$got" != "$want" ]; then
    echo "FAIL: $what: exit $got, expected $want: settle $*"; cat "$tmp/err"; fail=1
  fi
}
expect_in() {  # expect_in FILE TEXT DESCRIPTION: FILE contains TEXT verbatim
  if ! grep -qF -- "$2" "$1"; then echo "FAIL: $3: '$2' not in $1:"; cat "$1"; fail=1; fi
}
