#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "settle/design.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"

using namespace settle;

TEST(Csv, ParsesHeaderAndColumns) {
  const CsvTable t = parse_csv("# comment\ntime_s, q1\n0,1.5\n\n0.1,+2e-3\r\n", "test");
  ASSERT_EQ(t.columns, (std::vector<std::string>{"time_s", "q1"}));
  EXPECT_EQ(t.rows(), 2u);
  EXPECT_DOUBLE_EQ(t.column("q1")[1], 2e-3);
  EXPECT_TRUE(t.has("time_s"));
  EXPECT_FALSE(t.has("q2"));
}

TEST(Csv, ErrorsNameLineAndColumn) {
  auto message = [](const std::string& text) {
    try {
      parse_csv(text, "in.csv");
    } catch (const InvalidData& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message("t,a\n0,1\n1,abc\n"), "in.csv line 3, column 'a': 'abc' is not a number");
  EXPECT_EQ(message("t,a\n0,nan\n"), "in.csv line 2, column 'a': 'nan' is not a finite number");
  EXPECT_EQ(message("t,a\n0\n"), "in.csv line 2: 1 fields, the header has 2");
  EXPECT_EQ(message("t,a\n0,\n"), "in.csv line 2, column 'a': '' is not a number");
  EXPECT_EQ(message(""), "in.csv: empty file, expected a header row");
  EXPECT_EQ(message("t,a\n"), "in.csv: a header but no data rows");
  const CsvTable t = parse_csv("t,a\n0,1\n", "in.csv");
  EXPECT_THROW((void)t.column("b"), InvalidData);
  EXPECT_THROW(read_csv("/nonexistent/x.csv"), IoError);
}

TEST(Csv, RoundTripsThroughFile) {
  const auto path = std::filesystem::temp_directory_path() / "settle_test_io.csv";
  const std::vector<std::vector<double>> data{{0.0, 0.1, 0.2}, {1.0 / 3.0, -2.5, 1e-300}};
  write_file_atomic(path, format_csv({"time_s", "q"}, data));
  const CsvTable t = read_csv(path);
  EXPECT_EQ(t.data, data);  // shortest round-trip formatting loses nothing
  std::filesystem::remove(path);
  EXPECT_THROW(write_file_atomic("/nonexistent-dir/x.csv", "x"), IoError);
}

TEST(ShaperJson, RoundTripsAndRejectsMalformed) {
  const Shaper s = zvd(Mode{7.5, 0.02}, 1000.0);
  const std::string json = shaper_to_json(s);
  EXPECT_NE(json.find("\"duration_s\""), std::string::npos);
  EXPECT_EQ(shaper_from_json(json, "s.json"), s);
  EXPECT_THROW(shaper_from_json("{\"shaper\": 1}", "s.json"), InvalidData);
  EXPECT_THROW(shaper_from_json("not json", "s.json"), InvalidData);
}
