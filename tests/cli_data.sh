# Test data generators shared by the CLI scripts and tests/fuzz/make_corpus.sh:
# `source "$(dirname "$0")/cli_data.sh"`. Plain functions, no state.

# decay FILE RATE SECONDS "F1 Z1 A1 [F2 Z2 A2]" NOISE [HEADER]: an accelerometer record of the
# free decay of those modes, offset 0.98 g, quantised to 0.488 mg, Gaussian noise (Box-Muller
# on awk's seeded generator). HEADER "acc" writes the signal alone (no time column).
decay() {
  awk -v rate="$2" -v T="$3" -v modes="$4" -v noise="$5" -v header="${6:-time_s,acc}" 'BEGIN {
    srand(7); n = split(modes, m, " "); pi = atan2(0, -1); print header
    for (i = 0; i < rate * T; i++) {
      t = i / rate; v = 0.98
      for (k = 1; k <= n; k += 3) {
        wn = 2 * pi * m[k]; z = m[k + 1]
        v += m[k + 2] * exp(-z * wn * t) * cos(wn * sqrt(1 - z * z) * t + 0.3)
      }
      u1 = rand(); if (u1 < 1e-12) u1 = 1e-12
      v += noise * sqrt(-2 * log(u1)) * cos(2 * pi * rand())
      v = int(v / 0.000488 + (v > 0 ? 0.5 : -0.5)) * 0.000488
      if (header == "acc") printf "%.6f\n", v; else printf "%.7f,%.6f\n", t, v
    }
  }' >"$1"
}

# synthetic_dataset FILE: a calibration dataset of a smooth physics-like first mode over axes
# 2–5 and payloads 0, 8, 16 kg (420 stops), for quadratic fits.
synthetic_dataset() {
  awk 'BEGIN {
    pi = 3.14159265358979; d = pi / 180
    print "q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,payload_kg,frequency_hz,damping_ratio,frequency_std_hz,damping_std,quality,identified"
    for (m = 0; m <= 16; m += 8) for (a2 = 0; a2 <= 90; a2 += 15) for (a3 = 0; a3 <= 120; a3 += 30)
      for (a4 = -120; a4 <= 0; a4 += 30) for (a5 = -60; a5 <= 60; a5 += 60) {
        f = 21 / sqrt(1 + m * (0.05 + 0.04 * sin(a2 * d + 0.5 * a3 * d)^2 + 0.01 * cos(a5 * d)))
        printf "0,%.6f,%.6f,%.6f,%.6f,0,%g,%.6f,%.6f,0.01,0.0005,0.95,1\n", a2*d, a3*d, a4*d, a5*d, m, f, 0.004 + 6.3e-4 * f
      }
  }' >"$1"
}

# modal_truth_dataset SETTLE FILE "PAYLOADS" "A2S" "A3S" "A5S": a dataset of the cr16 twin's
# modal truth (settle modes) at every combination of those payloads [kg] and axis 2, 3, 5
# angles [deg], for physics fits (which the truth makes converge).
modal_truth_dataset() {
  local settle=$1 file=$2 m a2 a3 a5 f z json
  json=$(mktemp)
  echo "q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,payload_kg,frequency_hz,damping_ratio,frequency_std_hz,damping_std,quality,identified" >"$file"
  for m in $3; do for a2 in $4; do for a3 in $5; do for a5 in $6; do
    "$settle" modes --robot cr16 --pose-deg "0,$a2,$a3,0,$a5,0" --payload-kg "$m" --format json >"$json" || return 1
    f=$(sed -n 's/.*"frequency_hz": *\([-0-9.eE+]*\).*/\1/p' "$json" | head -1)
    z=$(sed -n 's/.*"damping_ratio": *\([-0-9.eE+]*\).*/\1/p' "$json" | head -1)
    awk -v a2="$a2" -v a3="$a3" -v a5="$a5" -v m="$m" -v f="$f" -v z="$z" 'BEGIN { d = 3.14159265358979 / 180
      printf "0,%.9f,%.9f,0,%.9f,0,%g,%s,%s,%g,%g,0.99,1\n", a2*d, a3*d, a5*d, m, f, z, 0.003*f, 0.08*z }' >>"$file"
  done; done; done; done
  rm -f "$json"
}
