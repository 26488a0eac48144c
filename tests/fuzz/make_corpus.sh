#!/usr/bin/env bash
# Regenerates the seed corpora of the fuzz targets (corpus/<target>/) from settle's own data
# and outputs: the robot descriptions of data/robots, trajectories planned by `settle
# trajectory`, decay records like tests/cli_identify.sh's, a quadratic and a physics model
# fitted by `settle fit` to the synthetic dataset of tests/cli_calibrate.sh, binary seeds
# for the number-driven targets, and the packets and replies of the mock Dobot and UR
# controllers (settle-mock-robot, beside settle) with a feedback log `settle record` took from
# the UR mock moving the twin and the twin's accelerometer record. Inputs a fuzzer found
# (corpus/<target>/regression-*) are kept. Run from anywhere; needs python3.
# Usage: make_corpus.sh path/to/settle
set -euo pipefail
settle=$(realpath "$1")
mock=$(dirname "$settle")/settle-mock-robot
here=$(cd "$(dirname "$0")" && pwd)
source "$here/../cli_data.sh"
root=$(cd "$here/../.." && pwd)
corpus="$here/corpus"
tmp=$(mktemp -d)
mock_pid=
trap '[ -n "$mock_pid" ] && kill $mock_pid 2>/dev/null; rm -rf "$tmp"' EXIT
targets=(fuzz_trajectory_csv fuzz_identify fuzz_pose_model fuzz_robot_description fuzz_design
         fuzz_streaming fuzz_dobot fuzz_ur fuzz_feedback_log)
for t in "${targets[@]}"; do
  mkdir -p "$corpus/$t"
  find "$corpus/$t" -type f ! -name 'regression-*' -delete
done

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
start_mock() {  # start_mock ARGS...: settle-mock-robot on free ports; sources its ports
  rm -f "$tmp/ports.env"
  "$mock" --ports-file "$tmp/ports.env" "$@" &
  mock_pid=$!
  for _ in $(seq 500); do [ -s "$tmp/ports.env" ] && break; sleep 0.02; done
  . "$tmp/ports.env"
}
stop_mock() {
  kill -INT $mock_pid
  wait $mock_pid || true
  mock_pid=
}

# Dobot (V3): two feedback packets and the dashboard's reply to RobotMode(); the replies to
# GetErrorID() of a robot in alarm, to an unknown command and, on the motion port, to a good
# ServoJ and one with its gain out of range; a packet of the TestValue fault.
capture_dobot() {  # capture_dobot NAME COMMANDS…: replies of the dashboard (or "motion:CMD")
  python3 - "$corpus/fuzz_dobot" "$@" <<'PY'
import os, socket, sys, time
out, name, commands = sys.argv[1], sys.argv[2], sys.argv[3:]
ports = dict(l.strip().split('=') for l in open(os.environ['PORTS']) if '=' in l)
def connect(port):
    s = socket.create_connection(('127.0.0.1', int(port)), timeout=5)
    return s
def reply(sock, command):
    sock.sendall(command.encode())
    data = b''
    while not data.endswith(b';'):
        data += sock.recv(4096)
    return data
feedback = connect(ports['FEEDBACK_PORT'])
packets = b''
while len(packets) < 2 * 1440:
    packets += feedback.recv(65536)
packets = packets[:2 * 1440]
dashboard = connect(ports['DASHBOARD_PORT'])
motion = connect(ports['MOTION_PORT']) if ports.get('MOTION_PORT', '0') != '0' else None
replies = []
for c in commands:
    if c.startswith('motion:'):
        replies.append(reply(motion, c[len('motion:'):]))
    else:
        replies.append(reply(dashboard, c))
if name.startswith('packets'):
    open(f'{out}/{name}', 'wb').write(packets + replies[0])
else:
    for i, r in enumerate(replies):
        open(f'{out}/{name}_{i + 1}', 'wb').write(r)
PY
}
start_mock --vendor dobot --firmware v3
PORTS="$tmp/ports.env" capture_dobot packets_and_robotmode "RobotMode()"
PORTS="$tmp/ports.env" capture_dobot reply "EnableRobot()" "SpeedFactor(100)" "Teleport()" \
  "motion:ServoJ(0.000000,0.000000,90.000000,0.000000,90.000000,0.000000,t=0.032000,lookahead_time=50.000000,gain=500.000000)" \
  "motion:ServoJ(0,0,90,0,90,0,t=0.032,lookahead_time=50,gain=5000)"
stop_mock
start_mock --vendor dobot --firmware v3 --robot-mode 9 --error-id 22
PORTS="$tmp/ports.env" capture_dobot alarm "GetErrorID()"
stop_mock
start_mock --vendor dobot --firmware v4 --bad-test-value
PORTS="$tmp/ports.env" capture_dobot packets_bad_test_value "RobotMode()"
stop_mock

# UR (e-Series): the RTDE handshake of the driver's output recipe (setup reply, start reply,
# data packages) and of its input recipe, each seed the setup reply's length and payload
# followed by the package stream; one stream also carries a text message in RTDE v2's layout.
start_mock --vendor ur --ur-series e
PORTS="$tmp/ports.env" python3 - "$corpus/fuzz_ur" <<'PY'
import os, socket, struct, sys
out = sys.argv[1]
ports = dict(l.strip().split('=') for l in open(os.environ['PORTS']) if '=' in l)
s = socket.create_connection(('127.0.0.1', int(ports['RTDE_PORT'])), timeout=5)
buffer = b''
def package(kind, payload=b''):
    return struct.pack('>HB', 3 + len(payload), ord(kind)) + payload
def read_package():
    global buffer
    while len(buffer) < 3 or len(buffer) < struct.unpack('>H', buffer[:2])[0]:
        buffer += s.recv(65536)
    size = struct.unpack('>H', buffer[:2])[0]
    p, buffer = buffer[:size], buffer[size:]
    return p
def request(kind, payload=b''):
    s.sendall(package(kind, payload))
    while True:
        p = read_package()
        if p[2] == ord(kind):
            return p
outputs = ('timestamp,target_q,actual_q,robot_mode,safety_mode,runtime_state,'
           'target_speed_fraction,actual_tool_accelerometer,output_int_register_24')
inputs = ','.join([f'input_double_register_{24 + i}' for i in range(6)] +
                  ['input_int_register_24', 'input_int_register_25'])
request('V', struct.pack('>H', 2))
request('v')
setup_out = request('O', struct.pack('>d', 500.0) + outputs.encode())[3:]
setup_in = request('I', inputs.encode())[3:]
started = request('S')
stream = started + b''.join(read_package() for _ in range(3))
text = b'settle_servo: started'
message = package('M', bytes([len(text)]) + text + bytes([len(b'URControl')]) + b'URControl' + bytes([1]))
def seed(name, reply, data):
    open(f'{out}/{name}', 'wb').write(bytes([len(reply)]) + reply + data)
seed('output_recipe_and_data', setup_out, stream)
seed('output_recipe_text_message', setup_out, stream[:len(started)] + message + stream[len(started):])
seed('input_recipe', setup_in, b'')
PY
stop_mock

# The feedback log `settle record` writes from the UR mock moving the twin, and the twin's
# accelerometer record (its Unix times, and the same moved onto the log's clock), cut to the
# samples inside the log: first byte the alignment options (fuzz_feedback_log.cpp).
start_mock --vendor ur --ur-series e --twin cr16 --accel-csv "$tmp/accel.csv" --accel-rate-hz 1000
"$settle" record --vendor ur --host 127.0.0.1 --rtde-port "$RTDE_PORT" --duration-s 0.1 \
  -o "$tmp/log.csv" 2>/dev/null
stop_mock
python3 - "$corpus/fuzz_feedback_log" "$tmp/log.csv" "$tmp/accel.csv" <<'PY'
import sys
out, log_path, accel_path = sys.argv[1:]
log = open(log_path).read().splitlines()
columns = log[0].split(',')
rows = [list(map(float, r.split(','))) for r in log[1:]][:24]
unix = [r[columns.index('unix_time_s')] for r in rows]
t = [r[columns.index('time_s')] for r in rows]
accel = open(accel_path).read().splitlines()
a_columns = accel[0].split(',')
a_rows = [r for r in accel[1:] if unix[0] <= float(r.split(',')[a_columns.index('unix_time_s')]) <= unix[-1]][:24]
log_text = '\n'.join([log[0]] + log[1:1 + len(rows)]) + '\n'
accel_text = '\n'.join([accel[0]] + a_rows) + '\n'
k = a_columns.index('unix_time_s')
def on_log_clock(r):
    f = r.split(',')
    f[k] = repr(float(f[k]) - unix[0] + t[0])
    return ','.join(f)
accel_log_clock = '\n'.join([accel[0]] + [on_log_clock(r) for r in a_rows]) + '\n'
open(f'{out}/unix_clock', 'wb').write(bytes([0]) + log_text.encode() + b'\0' + accel_text.encode())
open(f'{out}/log_clock', 'wb').write(bytes([1]) + log_text.encode() + b'\0' + accel_log_clock.encode())
open(f'{out}/offset_minus_1e9', 'wb').write(bytes([4 << 1]) + log_text.encode() + b'\0' + accel_text.encode())
PY

ls -R "$corpus" | head -60
