#pragma once
// Text and JSON forms of an evaluation (settle evaluate; reused by settle demo).

#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "settle/evaluation.hpp"

namespace settle::cli {

/// Table 5-style table (one row per case: target pose, payload, predicted and true f, the
/// reduction per shaper) and the per-shaper summary.
std::string evaluation_text(const EvaluationResult& result);

/// {"median_frequency_error", "shapers": {name: {"median_reduction", "p10_reduction",
/// "median_delay_s", "median_settle_s", "unsettled"}}, "cases": [{"from_deg", "to_deg",
/// "payload_kg", "predicted", "truth", "runs": {name: {...metrics}}}]}.
nlohmann::ordered_json evaluation_json(const EvaluationResult& result);

}  // namespace settle::cli
