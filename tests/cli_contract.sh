#!/usr/bin/env bash
# settle's command-line contract, run against the real executable: exit codes, JSON
# field names, error messages. Usage: cli_contract.sh path/to/settle
source "$(dirname "$0")/cli_lib.sh" "$1"

expect_code 0 "version" -- --version
expect_in "$tmp/out" "settle 0." "version string"
expect_code 0 "help" -- --help
expect_code 2 "no subcommand" --
expect_code 2 "unknown option" -- design --shaper zv --frequency-hz 5 --bogus
expect_code 0 "design help" -- design --help

expect_code 0 "design zv json" -- design --shaper zv --frequency-hz 2.8444 --damping 0.0089 --format json
for key in '"shaper"' '"modes"' '"frequency_hz"' '"damping_ratio"' '"impulses"' '"time_s"' '"amplitude"' '"duration_s"'; do
  expect_in "$tmp/out" "$key" "design JSON field"
done
expect_code 0 "design ei text" -- design --shaper ei --frequency-hz 5 --damping 0.05
expect_in "$tmp/out" "insensitivity width" "design text table"
expect_in "$tmp/out" "+10 %" "design text table"
expect_code 0 "two modes" -- design --shaper zvd --mode 3:0.02 --mode 11:0.05 --sample-rate-hz 500 --format json
expect_in "$tmp/out" '"zvd*zvd"' "multi-mode name"

expect_code 2 "unknown shaper" -- design --shaper zz --frequency-hz 5
expect_in "$tmp/err" "unknown shaper 'zz'" "unknown shaper message"
expect_code 2 "damping out of range" -- design --shaper zv --frequency-hz 5 --damping 1.2
expect_in "$tmp/err" "damping ratio 1.2" "damping message"
expect_code 2 "negative frequency" -- design --shaper zv --frequency-hz -5
expect_code 2 "nan frequency" -- design --shaper zv --frequency-hz nan
expect_code 2 "vtol" -- design --shaper ei --frequency-hz 5 --vtol 1.5
expect_code 2 "above Nyquist" -- design --shaper zv --frequency-hz 20 --sample-rate-hz 33
expect_in "$tmp/err" "Nyquist" "Nyquist message"
expect_code 2 "no mode" -- design --shaper zv
expect_code 2 "band for zv" -- design --shaper zv --frequency-hz 5 --band-hz 4:6

expect_code 0 "si band and damping range" -- design --shaper si --band-hz 8:12 --damping 0.01:0.05 --sample-rate-hz 1000 --format json
expect_in "$tmp/out" '"si"' "si name"
expect_in "$tmp/out" '"impulses"' "si JSON impulses"
expect_code 0 "si text" -- design --shaper si --band-hz 8:12 --damping 0.02
expect_in "$tmp/out" "insensitivity width" "si text table"
expect_code 2 "si reversed band" -- design --shaper si --band-hz 12:8
expect_in "$tmp/err" "12..8 Hz" "si reversed band message"
expect_code 2 "si reversed damping" -- design --shaper si --band-hz 8:12 --damping 0.05:0.01
expect_code 2 "si band above Nyquist" -- design --shaper si --band-hz 8:20 --sample-rate-hz 33
expect_code 4 "si infeasible" -- design --shaper si --band-hz 0.5:200 --vtol 0.001

expect_code 0 "sensitivity" -- sensitivity --shaper zvd --frequency-hz 5 --damping 0.01 --from-hz 2 --to-hz 8 --points 7
expect_in "$tmp/out" "frequency_hz,residual" "sensitivity header"
[ "$(wc -l <"$tmp/out")" = 8 ] || { echo "FAIL: sensitivity row count"; fail=1; }
expect_code 0 "sensitivity to file" -- sensitivity --shaper zv --frequency-hz 5 --from-hz 2 --to-hz 8 -o "$tmp/s.csv"
[ -s "$tmp/s.csv" ] || { echo "FAIL: sensitivity -o wrote nothing"; fail=1; }
expect_code 2 "reversed range" -- sensitivity --shaper zv --frequency-hz 5 --from-hz 8 --to-hz 2
expect_code 3 "unwritable output" -- sensitivity --shaper zv --frequency-hz 5 --from-hz 2 --to-hz 8 -o /nonexistent-dir/s.csv

exit $fail
