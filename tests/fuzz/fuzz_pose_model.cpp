// libFuzzer target: the pose-model file reader, both kinds (quadratic and physics; the seed
// corpus holds one of each). Any text is a model or InvalidData; a model read back predicts a
// finite, physical mode (or refuses the query with a settle::Error) and writes a file that
// reads back to the same predictions.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/model_io.hpp"
#include "settle/pose_model.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace settle;
  const std::string text(reinterpret_cast<const char*>(data), size);
  PoseModelFile file;
  try {
    file = pose_model_from_json(text, "fuzz.json");
  } catch (const InvalidData&) {
    return 0;
  }
  fuzz::require(file.model != nullptr, "a model after a successful read");
  const JointPose pose{0.1, 0.5, 1.0, -0.3, 0.7, 0.0};
  try {
    const ModePrediction p = file.model->predict(pose, 4.0);
    fuzz::require(std::isfinite(p.frequency_hz) && p.frequency_hz > 0, "finite frequency");
    fuzz::require(p.damping_ratio >= 0 && p.damping_ratio < 1, "damping ratio in [0, 1)");
    fuzz::require(std::isfinite(p.frequency_std_hz) && p.frequency_std_hz >= 0, "finite std");
    const PoseModelFile again =
        pose_model_from_json(pose_model_to_json(*file.model, file.cross_validation), "again");
    fuzz::require(again.model->predict(pose, 4.0) == p, "a written model predicts the same");
  } catch (const Error&) {
  }
  return 0;
}
