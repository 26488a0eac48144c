#!/usr/bin/env bash
# Regenerates the seed corpora of the fuzz targets (corpus/<target>/) from settle's own data
# and outputs: the robot descriptions of data/robots, trajectories planned by `settle
# trajectory`, decay records like tests/cli_identify.sh's, a quadratic and a physics model
# fitted by `settle fit` to the synthetic dataset of tests/cli_calibrate.sh, and binary seeds
# for the number-driven targets. Run from anywhere; needs python3.
# Usage: make_corpus.sh path/to/settle
set -euo pipefail
settle=$(realpath "$1")
here=$(cd "$(dirname "$0")" && pwd)
source "$here/../cli_data.sh"
root=$(cd "$here/../.." && pwd)
corpus="$here/corpus"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
rm -rf "$corpus"
mkdir -p "$corpus"/{fuzz_trajectory_csv,fuzz_identify,fuzz_pose_model,fuzz_robot_description,fuzz_design,fuzz_streaming}

cp "$root"/data/robots/*.json "$corpus/fuzz_robot_description/"

t="$corpus/fuzz_trajectory_csv"
"$settle" trajectory --from-deg 0,0,0,0,0,0 --to-deg 20,10,-5,0,0,0 --sample-rate-hz 33 -o "$t/six_joints_33hz.csv"
"$settle" trajectory --from-deg 0,0 --via-deg 10,5 --to-deg 20,-5 --max-velocity-deg-s 90 \
  --max-acceleration-deg-s2 400 --max-jerk-deg-s3 8000 --dwell-s 0.05 --sample-rate-hz 50 \
  --joint-names shoulder,elbow -o "$t/two_joints_path.csv"
printf '# a comment, then a blank line\n\ntime_s, J1 ,J2\n0,0,+0.5\n0.01,1e-3,0.5\r\n0.03,2e-3,0.25\n' >"$t/non_uniform.csv"
printf 'time_s,J1\n0,0\n' >"$t/one_sample.csv"

d="$corpus/fuzz_identify"
decay "$d/one_mode.csv" 1000 0.4 "10 0.02 0.2" 0.002
decay "$d/two_modes.csv" 2000 0.3 "8 0.02 0.2 21 0.03 0.1" 0.002
decay "$d/noise_only.csv" 500 0.4 "" 0.01
decay "$d/method_column.csv" 1000 0.3 "12 0.05 0.3" 0.001 time_s,acc,method
sed -i '2,$ s/$/,1/' "$d/method_column.csv"

synthetic_dataset "$tmp/data.csv"
m="$corpus/fuzz_pose_model"
"$settle" fit "$tmp/data.csv" --model quadratic -o "$m/quadratic.json" >/dev/null
# The physics model: fitted to the twin's modal truth (settle modes) at 12 poses, as
# tests/cli_physics.sh does, so that the fit converges; its robot source is "cr16".
modal_truth_dataset "$settle" "$tmp/truth.csv" "0 16" "0 -45 -90" "30 120" "90"
"$settle" fit "$tmp/truth.csv" --model physics --robot cr16 --folds 0 -o "$m/physics.json" >/dev/null

python3 - "$corpus" <<'PY'
import struct, sys
corpus = sys.argv[1]
def number(x, lo, hi):  # fuzz::Bytes::number(): a byte >= 32, then 8 bytes mapping into [lo, hi]
    u = int(round((x - lo) / (hi - lo) * (2**53 - 1)))
    return bytes([200]) + struct.pack('<Q', u << 11)
def raw(x):
    return bytes([0]) + struct.pack('<d', x)
kinds = ['zv', 'zvd', 'zvdd', 'zvddd', 'mzv', 'ei', 'ei2', 'ei3', 'si']
seeds = {
    'ei_10hz_1khz': bytes([kinds.index('ei'), 0]) + number(10, 0.1, 50) + number(0.02, 0, 0.3)
        + number(0.05, 1e-3, 0.3) + bytes([8]) + number(1000, 10, 2000),
    'zvd_two_modes': bytes([kinds.index('zvd'), 1]) + number(3, 0.1, 50) + number(0.02, 0, 0.3)
        + number(11, 0.1, 50) + number(0.05, 0, 0.3) + number(0.05, 1e-3, 0.3) + bytes([0]),
    'si_band_damping': bytes([kinds.index('si'), 0]) + number(10, 0.1, 50) + number(0.02, 0, 0.3)
        + number(0.05, 1e-3, 0.3) + bytes([3]) + number(8, 0.5, 30) + number(12, 1, 60)
        + number(0.01, 0, 0.1) + number(0.05, 0, 0.3),
    'huge_frequency': bytes([kinds.index('zv'), 0]) + raw(1e308) + raw(0.0) + raw(0.05) + bytes([0]),
}
for name, data in seeds.items():
    open(f'{corpus}/fuzz_design/{name}', 'wb').write(data)
def stream(joints, rate_index, kind, f, z, samples, ops=b''):
    head = bytes([joints - 1, rate_index, kind]) + number(f, 1.0, 0.2 * 50 * (1 + rate_index)) + number(z, 0, 0.3)
    head += b''.join(number(0.1 * j, -10, 10) for j in range(joints))
    body = b''
    for k, q in enumerate(samples):
        body += bytes([1]) + b''.join(struct.pack('<d', q + 0.01 * j) for j in range(joints))
        if k == len(samples) // 2: body += ops
    return head + body
ramp = [min(1.0, k / 20) for k in range(60)]
open(f'{corpus}/fuzz_streaming/six_joints_zvd', 'wb').write(stream(6, 9, 1, 8, 0.02, ramp))
switch = bytes([0xF0, 7]) + number(12, 1.0, 100.0) + number(0.05, 0, 0.3)
open(f'{corpus}/fuzz_streaming/one_joint_switch', 'wb').write(stream(1, 19, 5, 20, 0.0, ramp, switch))
open(f'{corpus}/fuzz_streaming/nine_joints_reset', 'wb').write(stream(9, 4, 2, 5, 0.1, ramp, bytes([0xF1])))
PY
ls -R "$corpus" | head -40
