// Input validation shared by every reader and every flag: numbers (finite, positive, in a
// range, whole without silent truncation) and YAML documents (bounded read, syntax, duplicate
// and non-scalar keys, typed values). Messages read "file: key: what is wrong"; the flag
// validators of the command line (app/cli.h) use the same checks and say "--flag: ...".
#pragma once

#include <limits>
#include <string>

#include <yaml-cpp/yaml.h>

namespace magloc::validate {

inline constexpr double kNoLimit = std::numeric_limits<double>::infinity();

/// Each returns "" when `v` passes, else what is wrong ("must be finite, got nan").
std::string CheckFinite(double v);
std::string CheckPositive(double v, double max = kNoLimit);
std::string CheckNonNegative(double v, double max = kNoLimit);
std::string CheckRange(double v, double lo, double hi);

/// Parses a whole number in [lo, hi]: "12", "1e3" and "100.0" are whole; "1.5", "1e9" above
/// `hi`, "12abc" and "" are refused with `why` (never truncated or wrapped).
bool ParseInteger(const std::string& text, long long lo, long long hi, long long* out,
                  std::string* why);
/// Parses a finite number (the whole text); false with `why` otherwise.
bool ParseNumber(const std::string& text, double* out, std::string* why);

/// Short human form of a number: 1e+308, 0.25, -3.
std::string Format(double v);

// ---- YAML ----
/// Parses YAML text. Refuses syntax errors (with the line), duplicate keys and keys that are
/// not plain scalars. @throws io::FileError "origin: line N: what is wrong".
YAML::Node ParseYaml(const std::string& text, const std::string& origin);
/// Reads (bounded, regular files only) and parses a YAML file. @throws io::FileError.
YAML::Node LoadYamlFile(const std::string& path);

/// Typed reads of a node; each throws io::FileError "origin: key: what is wrong".
double YamlNumber(const YAML::Node& n, const std::string& origin, const std::string& key);
long long YamlInteger(const YAML::Node& n, const std::string& origin, const std::string& key,
                      long long lo, long long hi);
std::string YamlText(const YAML::Node& n, const std::string& origin, const std::string& key);

}  // namespace magloc::validate
