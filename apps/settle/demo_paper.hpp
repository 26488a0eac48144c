#pragma once
// The published numbers settle demo sets beside its own: Tables 1 (the single-joint rig), 3
// (the pose model's errors at ten poses), 4 (suppression at one pose) and 5 (at the ten poses)
// of "Research on Active Suppression Methods for End-Effector Residual Vibration of Heavy-Load
// Collaborative Robots in Arbitrary Poses" (docs/results.md). Data only; cmd_demo.cpp
// formats them.

namespace settle::cli {

// One of the ten poses of Tables 3 and 5.
struct PaperPoint {
  double q_deg[6];
  double payload_kg;
  double omega_est, omega_meas, omega_err_pct, zeta_est, zeta_meas, zeta_err_pct;  // Table 3
  double zv_pct, zvd_pct, ei_pct;                                                  // Table 5
};
constexpr PaperPoint kPaperPoints[] = {
    {{0, 0, 0, 0, 0, 0}, 8, 58.28, 76.28, 30.88, 0.0089, 0.0106, 19.10, 25.82, 40.73, 43.02},
    {{0, 30, 0, 0, 0, 0}, 8, 62.53, 63.53, 1.590, 0.0091, 0.0087, 4.390, 55.46, 78.07, 77.41},
    {{0, 30, 30, 0, 0, 0}, 8, 68.34, 64.34, 5.850, 0.0089, 0.0108, 21.34, 49.25, 66.67, 66.57},
    {{0, 30, 30, 30, 0, 0}, 8, 69.07, 73.07, 5.790, 0.0091, 0.0092, 1.090, 45.58, 62.60, 65.44},
    {{0, 30, 30, 30, 30, 0}, 8, 69.89, 62.89, 10.01, 0.0094, 0.0088, 6.380, 38.67, 62.89, 10.01},
    {{0, 60, 30, 30, 0, 0}, 8, 69.15, 59.15, 14.46, 0.0099, 0.0088, 11.11, 39.85, 57.92, 57.34},
    {{0, 60, 30, 60, 0, 0}, 8, 69.73, 62.73, 10.03, 0.0100, 0.0086, 14.00, 37.86, 65.14, 68.30},
    {{0, 60, 30, 60, 30, 0}, 8, 70.02, 77.02, 9.990, 0.0087, 0.0086, 1.140, 40.05, 60.25, 62.37},
    {{0, 60, 60, 0, 0, 0}, 8, 76.46, 82.46, 7.840, 0.0092, 0.0101, 9.780, 36.72, 59.98, 62.95},
    {{0, 90, 0, 0, 0, 0}, 16, 58.46, 44.05, 24.65, 0.0099, 0.0094, 5.050, 28.43, 45.89, 46.07},
};
// Table 1 (rig) and Table 4 (CR16 at one pose): reductions [%] and times below 10 % [s].
constexpr double kPaperRigPeak = 1.263, kPaperRig[3] = {59.7, 68.9, 70.3},
                 kPaperRigTime[3] = {0.255, 0.37, 0.395};
constexpr double kPaperCrPeakG = 0.4692, kPaperCr[3] = {32.8, 60.6, 61.1},
                 kPaperCrTime[3] = {0.13, 0.19, 0.17};

}  // namespace settle::cli
