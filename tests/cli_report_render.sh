#!/usr/bin/env bash
# The tune report in a real browser: headless Chromium (Debian's `chromium`) renders
# `settle tune --report` to a PNG, which must decode, be the window's size and show the figures
# (at least 2 % of its pixels not white, as the three line plots and the table are, and many
# distinct colours). Exit 77 (CTest: skipped) when no
# Chromium is installed. Run alone: ctest --test-dir build -R cli_report_render.
# Usage: cli_report_render.sh path/to/settle
source "$(dirname "$0")/cli_lib.sh" "$1"
browser=$(command -v chromium || command -v chromium-browser || true)
if [ -z "$browser" ]; then
  echo "skipped: no chromium (apt-get install chromium)"
  exit 77
fi
py=/usr/bin/python3
[ -x "$py" ] || py=python3
# A 6 Hz, 2 % decay at 500 Hz after 0.2 s of rest, with a little deterministic ripple.
awk 'BEGIN { print "time_s,acc"; w = 2 * 3.14159265358979 * 6
  for (i = 0; i < 2000; i++) { t = i / 500; s = t - 0.2
    a = t < 0.2 ? 0 : exp(-0.02 * w * s) * sin(w * s)
    printf "%.4f,%.9f\n", t, a + 0.002 * sin(977 * t) } }' >"$tmp/decay.csv"
expect_code 0 "tune with a report" -- tune "$tmp/decay.csv" --sample-rate-hz 250 --report "$tmp/tune.html"
timeout 120 "$browser" --headless --no-sandbox --disable-gpu --hide-scrollbars \
  --window-size=1200,2200 --screenshot="$tmp/tune.png" "file://$tmp/tune.html" >/dev/null 2>&1
[ -s "$tmp/tune.png" ] || { echo "FAIL: chromium wrote no screenshot"; exit 1; }
"$py" - "$tmp/tune.png" <<'PY' || fail=1
import struct, sys, zlib
data = open(sys.argv[1], "rb").read()
assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
pos, chunks = 8, {}
idat = b""
while pos < len(data):
    n, kind = struct.unpack(">I4s", data[pos:pos + 8])
    body = data[pos + 8:pos + 8 + n]
    if kind == b"IHDR":
        w, h, depth, ctype = struct.unpack(">IIBB", body[:10])
    elif kind == b"IDAT":
        idat += body
    pos += 12 + n
assert depth == 8 and ctype in (2, 6), f"unexpected PNG format {depth}/{ctype}"
bpp = 3 if ctype == 2 else 4
raw = zlib.decompress(idat)
stride = w * bpp
prev = bytearray(stride)
white = colours = 0
seen = set()
for y in range(h):
    f = raw[y * (stride + 1)]
    line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
    for x in range(stride):  # PNG filters (ISO/IEC 15948, sec. 9)
        a = line[x - bpp] if x >= bpp else 0
        b = prev[x]
        c = prev[x - bpp] if x >= bpp else 0
        if f == 1: line[x] = (line[x] + a) & 255
        elif f == 2: line[x] = (line[x] + b) & 255
        elif f == 3: line[x] = (line[x] + (a + b) // 2) & 255
        elif f == 4:
            p = a + b - c
            pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
    for x in range(0, stride, bpp * 4):  # every fourth pixel
        px = bytes(line[x:x + 3])
        white += px == b"\xff\xff\xff"
        seen.add(px)
    prev = line
total = h * ((w + 3) // 4)
print(f"screenshot {w}x{h}: {100 * (1 - white / total):.1f} % not white, {len(seen)} colours")
assert (w, h) == (1200, 2200), "wrong size"
assert white / total < 0.98, "the page is (almost) blank"
assert len(seen) >= 8, "too few colours for the figures"
PY
exit $fail
