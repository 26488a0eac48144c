// Pose-model files (model_io.hpp, settle::robot): the quadratic kind here, the physics kind in
// test_physics_model.cpp.

#include <gtest/gtest.h>

#include <filesystem>

#include "settle/error.hpp"
#include "settle/model_io.hpp"
#include "settle/pose_model.hpp"
#include "synthetic_arm.hpp"
#include "test_support.hpp"

using namespace settle;
using test::message_of;

TEST(PoseModelIo, ModelFileRoundTripsExactly) {
  const auto data = test::synthetic_dataset(test::synthetic_grid({0, 8, 16}, 30.0), 0.002, 0.05, 2);
  QuadraticFitOptions o;
  o.weighted = true;
  const QuadraticPoseModel m = fit_quadratic(data, o);
  const auto cv = cross_validate(data, quadratic_fitter(o), {4, 9}).summary;
  const std::string json = pose_model_to_json(m, cv);
  for (const char* key : {"\"kind\": \"quadratic\"", "\"version\": 1", "\"unidentifiable_terms\"",
                          "\"median_relative_error\"", "\"p95_relative_error\"", "\"q1_rad\"",
                          "\"inverse_gram\"", "\"transform\": \"log\""}) {
    EXPECT_NE(json.find(key), std::string::npos) << key;
  }
  const PoseModelFile file = pose_model_from_json(json, "m.json");
  ASSERT_NE(file.model, nullptr);
  EXPECT_EQ(*dynamic_cast<const QuadraticPoseModel*>(file.model.get()), m);
  EXPECT_EQ(file.cross_validation, cv);
  EXPECT_FALSE(
      pose_model_from_json(pose_model_to_json(m, std::nullopt), "m.json").cross_validation);
  const auto path = std::filesystem::temp_directory_path() / "settle_test_model.json";
  write_pose_model(path, m, cv);
  const PoseModelFile back = read_pose_model(path);
  EXPECT_EQ(back.model->predict({0, 0.5, 1, -1, 0, 0}, 4.0), m.predict({0, 0.5, 1, -1, 0, 0}, 4.0));
  std::filesystem::remove(path);
  EXPECT_THROW(read_pose_model("/nonexistent/m.json"), IoError);
}

TEST(PoseModelIo, ModelFileRejectsWrongKindVersionAndTampering) {
  const auto data = test::synthetic_dataset(test::synthetic_grid({0, 16}, 30.0), 0.002, 0.05, 2);
  const std::string json = pose_model_to_json(fit_quadratic(data), std::nullopt, -1);
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string s = json;
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  EXPECT_EQ(message_of([&] {
              pose_model_from_json(replaced("\"kind\":\"quadratic\"", "\"kind\":\"cubic\""),
                                   "m.json");
            }),
            "m.json: model kind 'cubic' is not supported (known: quadratic, physics)");
  EXPECT_EQ(message_of([&] {
              pose_model_from_json(replaced("\"version\":1", "\"version\":2"), "m.json");
            }),
            "m.json: quadratic model version 2 is not supported (this settle reads version 1)");
  EXPECT_THROW(pose_model_from_json(replaced("\"version\":1", "\"version\":\"1\""), "m.json"),
               InvalidData);
  EXPECT_THROW(pose_model_from_json("{", "m.json"), InvalidData);
  EXPECT_THROW(pose_model_from_json("[1]", "m.json"), InvalidData);
  EXPECT_THROW(pose_model_from_json(replaced("\"rank\":", "\"rank_\":"), "m.json"), InvalidData);
  EXPECT_THROW(
      pose_model_from_json(replaced("\"transform\":\"log\"", "\"transform\":\"cube\""), "m.json"),
      InvalidData);
  // An unidentifiable term that suddenly has a coefficient is inconsistent.
  const QuadraticPoseModel m = fit_quadratic(data);
  QuadraticPoseModel tampered = m;
  tampered.frequency.coefficients[1] = 0.5;  // q1: axis 1 never moved
  EXPECT_EQ(message_of([&] { pose_model_to_json(tampered, std::nullopt); }),
            "quadratic pose model: frequency coefficient of the unidentifiable term q1 must be 0");
  {
    // The same edit in the file: the second frequency coefficient (q1) is written as 0.0.
    std::string s = json;
    const auto list = s.find("\"coefficients\":[");
    const auto second = s.find(',', list) + 1;
    ASSERT_EQ(s.substr(second, 4), "0.0,");
    s.replace(second, 3, "0.5");
    EXPECT_EQ(message_of([&] { pose_model_from_json(s, "m.json"); }),
              "m.json: quadratic pose model: frequency coefficient of the unidentifiable term q1 "
              "must be 0");
  }
  // The writer refuses an inconsistent model; the reader checks the matrix shape.
  tampered = m;
  tampered.damping.inverse_gram.pop_back();
  EXPECT_THROW(pose_model_to_json(tampered, std::nullopt), InvalidArgument);
  EXPECT_EQ(message_of([&] {
              pose_model_from_json(replaced("\"inverse_gram\":[[", "\"inverse_gram\":[[0,"),
                                   "m.json");
            }),
            "m.json: frequency inverse_gram rows must have 20 entries (the rank)");
}
