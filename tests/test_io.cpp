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

// The atomic writer never turns a device node (or a symlink to one) into a regular file, keeps
// a symlink to a regular file a symlink, and names the user's path, not its temporary file.
TEST(AtomicWrite, DevicesSymlinksAndMessages) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "settle_test_atomic_write";
  fs::remove_all(dir);
  fs::create_directories(dir);
  write_file_atomic("/dev/null", "discarded\n");
  EXPECT_TRUE(fs::is_character_file("/dev/null"));
  fs::create_symlink("/dev/null", dir / "to-null");
  write_file_atomic(dir / "to-null", "discarded\n");
  EXPECT_TRUE(fs::is_symlink(dir / "to-null"));
  EXPECT_TRUE(fs::is_character_file("/dev/null"));

  write_file_atomic(dir / "real.csv", "old\n");
  fs::permissions(dir / "real.csv", fs::perms::owner_read | fs::perms::owner_write);
  fs::create_symlink("real.csv", dir / "link.csv");
  write_file_atomic(dir / "link.csv", "new\n");
  EXPECT_TRUE(fs::is_symlink(dir / "link.csv"));
  EXPECT_EQ(read_text_file(dir / "real.csv"), "new\n");
  EXPECT_EQ(fs::status(dir / "real.csv").permissions(),
            fs::perms::owner_read | fs::perms::owner_write);

  try {
    write_file_atomic(dir / "missing" / "x.csv", "x");
    ADD_FAILURE() << "wrote into a missing folder";
  } catch (const IoError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("cannot write '" + (dir / "missing" / "x.csv").string() + "'"),
              std::string::npos)
        << what;
    EXPECT_EQ(what.find(".tmp."), std::string::npos) << what;
  }
  EXPECT_THROW(write_file_atomic(dir, "x"), IoError);  // a folder
  // A full device is a failed write, and nothing is left behind.
  if (fs::exists("/dev/full")) {
    EXPECT_THROW(write_file_atomic("/dev/full", "x"), IoError);
  }
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 3u);  // to-null, real.csv, link.csv
  fs::remove_all(dir);
}

// JSON input: nesting is bounded before parsing (a deep document would otherwise exhaust the
// stack when a message shows it), syntax errors give a line and column in words, and type
// errors name the field.
TEST(ShaperJson, DeepTruncatedAndMistypedDocuments) {
  auto message = [](const std::string& text) {
    try {
      shaper_from_json(text, "s.json");
    } catch (const InvalidData& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const std::string deep(200000, '[');
  EXPECT_NE(message(deep + std::string(200000, ']')).find("nested deeper than 64 levels"),
            std::string::npos);
  const std::string good = shaper_to_json(zv(Mode{5.0, 0.0}));
  EXPECT_NE(message(good.substr(0, good.size() / 2)).find("is the file truncated?"),
            std::string::npos);
  EXPECT_EQ(message(good.substr(0, good.size() / 2)).find("json.exception"), std::string::npos);
  const std::string mistyped =
      "{\"shaper\": \"zv\", \"modes\": [], \"impulses\": [{\"time_s\": "
      "\"soon\", \"amplitude\": 1}]}";
  EXPECT_NE(message(mistyped).find("field 'impulses/0/time_s'"), std::string::npos)
      << message(mistyped);
  // Brackets inside strings do not count as nesting.
  EXPECT_NE(message("{\"shaper\": \"" + std::string(100, '[') + "\"}").find("key 'modes'"),
            std::string::npos);
}
