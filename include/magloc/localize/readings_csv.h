// The readings CSV of `magloc localize --in` (one frame per row), read and checked in one place:
//   t, b0x, b0y, b0z, ..., b<N-1>z [, i0..i<C-1>] [, gx, gy, gz]
// t in seconds, fields in gauss on the board frame (an empty cell = a missing axis), currents in
// A, the given magnet direction (any length). With a header row the columns may come in any
// order (extra columns ignored); without one the documented order is assumed and the optional
// groups are recognized by the row's width.
//
// A file that cannot be read as readings at all (empty, a column missing) is a CsvError; a row
// that does not parse (too few cells, a cell that is not a finite number, |t| > 1e12 s) is
// skipped and reported with its line number, never returned half-filled.
#pragma once

#include <functional>
#include <istream>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/sensors/sensor_array.h"

namespace magloc::localize {

/// The file as a whole is not a readings CSV: "name: why".
class CsvError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One row of readings.
struct ReadingsRow {
  long line = 0;               ///< 1-based line number in the file.
  std::string t_text;          ///< The time cell as written (echoed to outputs unchanged).
  sensors::SensorFrame frame;  ///< utime_sample = round(t * 1e6); invalid = empty cells.
  Eigen::VectorXd currents_A;  ///< Coil currents, when the file has them (else empty).
  Eigen::Vector3d given_direction = Eigen::Vector3d::Zero();  ///< When the file has gx, gy, gz.
};

class ReadingsCsvReader {
 public:
  /// A skipped row: its line and why.
  using SkipFn = std::function<void(long line, const std::string& why)>;

  /// Reads up to the first non-blank row of `in` (the header, or the first data row) and
  /// checks the columns for a rig of `num_sensors` and `num_coils`. `name` stands for the file
  /// in messages. @throws CsvError.
  ReadingsCsvReader(std::istream& in, std::string name, int num_sensors, int num_coils);

  bool has_currents() const { return have_currents_; }
  bool has_given_direction() const { return have_given_; }

  /// The next row that parses; rows that do not are skipped, counted and passed to `on_skip`.
  /// False at the end of the file.
  bool Next(ReadingsRow* row, const SkipFn& on_skip = nullptr);
  long skipped() const { return skipped_; }

  /// Splits one CSV line at commas, trimming blanks around each cell.
  static std::vector<std::string> SplitLine(const std::string& line);
  /// A finite number that is the whole cell.
  static bool ParseNumber(const std::string& cell, double* value);

 private:
  bool Parse(const std::vector<std::string>& cells, long line, ReadingsRow* row,
             std::string* why) const;

  std::istream& in_;
  std::string name_;
  int num_sensors_, num_coils_;
  std::map<std::string, int> col_;
  std::vector<int> field_cols_, current_cols_, given_cols_;
  int t_col_ = 0;
  std::size_t needed_ = 0;
  bool have_currents_ = false, have_given_ = false;
  std::vector<std::string> first_;  ///< The first data row, when there is no header.
  bool first_pending_ = false;
  long line_no_ = 0, first_line_ = 0;
  long skipped_ = 0;
};

}  // namespace magloc::localize
