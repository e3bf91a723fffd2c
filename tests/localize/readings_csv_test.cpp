// localize::ReadingsCsvReader: the columns by header (any order) or by position, rows that do
// not parse skipped with their line numbers, files that are not readings rejected by name.
#include "magloc/localize/readings_csv.h"

#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

namespace magloc::localize {
namespace {

constexpr double kT = 1e-4;  // tesla per gauss

struct Read {
  std::vector<ReadingsRow> rows;
  std::vector<std::pair<long, std::string>> skips;
  bool currents = false, given = false;
};

Read ReadAll(const std::string& text, int ns, int nc) {
  std::istringstream in(text);
  ReadingsCsvReader reader(in, "r.csv", ns, nc);
  Read r;
  r.currents = reader.has_currents();
  r.given = reader.has_given_direction();
  ReadingsRow row;
  while (reader.Next(&row,
                     [&](long line, const std::string& why) { r.skips.emplace_back(line, why); })) {
    r.rows.push_back(row);
  }
  EXPECT_EQ(reader.skipped(), static_cast<long>(r.skips.size()));
  return r;
}

TEST(ReadingsCsvTest, HeaderColumnsInAnyOrderWithCurrentsAndGivenDirection) {
  // One sensor, two coils; columns shuffled, an extra column ignored, a blank line.
  const std::string text =
      "gz,b0z,i1,note,t,b0x,gy,b0y,i0,gx\n"
      "\n"
      "1,0.3,-2,hello,0.25,0.1,0,0.2,1.5,0\n";
  const Read r = ReadAll(text, 1, 2);
  ASSERT_EQ(r.rows.size(), 1u);
  EXPECT_TRUE(r.currents);
  EXPECT_TRUE(r.given);
  const ReadingsRow& row = r.rows[0];
  EXPECT_EQ(row.line, 3);
  EXPECT_EQ(row.t_text, "0.25");
  EXPECT_EQ(row.frame.utime_sample, 250000);
  EXPECT_DOUBLE_EQ(row.frame.field_T[0], 0.1 * kT);
  EXPECT_DOUBLE_EQ(row.frame.field_T[1], 0.2 * kT);
  EXPECT_DOUBLE_EQ(row.frame.field_T[2], 0.3 * kT);
  ASSERT_EQ(row.currents_A.size(), 2);
  EXPECT_DOUBLE_EQ(row.currents_A[0], 1.5);
  EXPECT_DOUBLE_EQ(row.currents_A[1], -2.0);
  EXPECT_EQ(row.given_direction, Eigen::Vector3d(0, 0, 1));
}

TEST(ReadingsCsvTest, WithoutAHeaderTheOptionalGroupsAreKnownByTheRowWidth) {
  // 1 sensor, 2 coils: t + 3 fields + 2 currents + 3 given = 9 cells.
  const Read both = ReadAll("0,1,2,3,0.5,0.6,0,1,0\n0.1,1,,3,0.5,0.6,0,1,0\n", 1, 2);
  ASSERT_EQ(both.rows.size(), 2u);
  EXPECT_TRUE(both.currents);
  EXPECT_TRUE(both.given);
  EXPECT_FALSE(both.rows[1].frame.valid[1]) << "an empty cell is a missing axis";
  EXPECT_TRUE(both.rows[1].frame.valid[0]);
  const Read fields_only = ReadAll("0,1,2,3\n", 1, 2);
  ASSERT_EQ(fields_only.rows.size(), 1u);
  EXPECT_FALSE(fields_only.currents);
  EXPECT_FALSE(fields_only.given);
  EXPECT_EQ(fields_only.rows[0].currents_A.size(), 0);
}

TEST(ReadingsCsvTest, RowsThatDoNotParseAreSkippedWithTheirLineNumbers) {
  const std::string text =
      "t,b0x,b0y,b0z\n"
      "0.0,1,2,3\n"         // 2: good
      "0.1,1,2\n"           // 3: too few cells
      "0.2,1,x,3\n"         // 4: not a number
      "0.3,1,inf,3\n"       // 5: not finite
      "nan,1,2,3\n"         // 6: bad t
      "2e12,1,2,3\n"        // 7: |t| > 1e12 s
      "0.4, 1 ,2 , 3\r\n";  // 8: good (blanks and CR trimmed)
  const Read r = ReadAll(text, 1, 0);
  ASSERT_EQ(r.rows.size(), 2u);
  EXPECT_EQ(r.rows[0].line, 2);
  EXPECT_EQ(r.rows[1].line, 8);
  EXPECT_DOUBLE_EQ(r.rows[1].frame.field_T[2], 3 * kT);
  ASSERT_EQ(r.skips.size(), 5u);
  const std::vector<long> lines = {3, 4, 5, 6, 7};
  for (std::size_t k = 0; k < lines.size(); ++k) EXPECT_EQ(r.skips[k].first, lines[k]);
  EXPECT_NE(r.skips[0].second.find("3 columns, need 4"), std::string::npos) << r.skips[0].second;
  EXPECT_NE(r.skips[1].second.find("column b0y: 'x'"), std::string::npos) << r.skips[1].second;
  EXPECT_NE(r.skips[3].second.find("bad t"), std::string::npos) << r.skips[3].second;
}

TEST(ReadingsCsvTest, FilesThatAreNotReadingsAreRejectedByName) {
  const auto error = [](const std::string& text, int ns, int nc) -> std::string {
    std::istringstream in(text);
    try {
      ReadingsCsvReader reader(in, "r.csv", ns, nc);
    } catch (const CsvError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_EQ(error("", 1, 0), "r.csv: no readings (the file is empty)");
  EXPECT_EQ(error("\n  \n\r\n", 1, 0), "r.csv: no readings (the file is empty)");
  EXPECT_EQ(error("time,b0x,b0y,b0z\n", 1, 0), "r.csv: no column 't'");
  EXPECT_EQ(error("t,b0x,b0y\n", 1, 0), "r.csv: no column 'b0z' (rig has 1 sensors)");
  EXPECT_EQ(error("t,b0x,b0y,b0z,i0\n", 1, 2), "r.csv: no column 'i1' (rig has 2 coils)");
}

}  // namespace
}  // namespace magloc::localize
