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

cases=0
# expect_error CODE TEXT DESCRIPTION -- ARGS...: settle ARGS (stdin empty) exits CODE within 60 s
# ($SETTLE_TEST_TIMEOUT: a sanitizer build is ~10x slower), with exactly one line on stderr,
# "settle: <kind>: …", containing TEXT (the value, option or file the message must name), and
# nothing on stdout. Counts the cases in $cases.
expect_error() {
  local want=$1 text=$2 what=$3; shift 4
  cases=$((cases + 1))
  timeout "${SETTLE_TEST_TIMEOUT:-60}" "$settle" "$@" >"$tmp/out" 2>"$tmp/err" </dev/null
  local got=$?
  if [ "$got" != "$want" ]; then
    echo "FAIL: $what: exit $got, expected $want: settle $*"; head -c 800 "$tmp/err"; echo; fail=1
    return
  fi
  if [ "$(wc -l <"$tmp/err")" != 1 ] || ! grep -q '^settle: [a-z ]*: ' "$tmp/err"; then
    echo "FAIL: $what: stderr is not one 'settle: <kind>: ' line: settle $*"; head -c 800 "$tmp/err"
    echo; fail=1
    return
  fi
  if ! grep -qF -- "$text" "$tmp/err"; then
    echo "FAIL: $what: '$text' not in: $(head -c 800 "$tmp/err")"; fail=1
  fi
  if [ -s "$tmp/out" ]; then echo "FAIL: $what: wrote to stdout on error: settle $*"; fail=1; fi
}
