#!/usr/bin/env bash
# Runs one libFuzzer target for SECONDS on a scratch copy of its seed corpus (the checked-in
# corpus is never written), then prints the executions it made. A crash, a sanitizer report,
# a violated property or an input slower than the timeout fails it, leaving the input in
# $SETTLE_FUZZ_ARTIFACTS (default: the scratch folder's parent, the build tree).
# Usage: run_fuzzer.sh FUZZER SEED_CORPUS SECONDS [more libFuzzer flags]
set -euo pipefail
fuzzer=$1 seeds=$2 seconds=$3
shift 3
work=$(mktemp -d "${TMPDIR:-/tmp}/settle-fuzz.XXXXXX")
trap 'rm -rf "$work"' EXIT
artifacts=${SETTLE_FUZZ_ARTIFACTS:-$(dirname "$fuzzer")}/
log="$work/log"
status=0
"$fuzzer" -max_total_time="$seconds" -timeout=25 -rss_limit_mb=2048 -print_final_stats=1 \
  -artifact_prefix="$artifacts" "$@" "$work" "$seeds" >"$log" 2>&1 || status=$?
runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
echo "$(basename "$fuzzer"): ${runs:-?} executions in ${seconds} s, exit $status"
if [ "$status" != 0 ]; then
  tail -n 60 "$log"
  exit 1
fi
