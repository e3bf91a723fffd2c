#include "magloc/core/validate.h"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <set>
#include <sstream>

#include <yaml-cpp/eventhandler.h>

#include "magloc/core/io.h"
#include "magloc/core/quote.h"

namespace magloc::validate {

std::string Format(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

std::string CheckFinite(double v) {
  return std::isfinite(v) ? "" : "must be a finite number, got " + Format(v);
}

std::string CheckPositive(double v, double max) {
  if (!std::isfinite(v)) return CheckFinite(v);
  if (!(v > 0.0)) return "must be positive, got " + Format(v);
  if (v > max) return "must be at most " + Format(max) + ", got " + Format(v);
  return "";
}

std::string CheckNonNegative(double v, double max) {
  if (!std::isfinite(v)) return CheckFinite(v);
  if (v < 0.0) return "must not be negative, got " + Format(v);
  if (v > max) return "must be at most " + Format(max) + ", got " + Format(v);
  return "";
}

std::string CheckRange(double v, double lo, double hi) {
  if (!std::isfinite(v)) return CheckFinite(v);
  if (v < lo || v > hi) return "must be in " + Format(lo) + ".." + Format(hi) + ", got " + Format(v);
  return "";
}

bool ParseNumber(const std::string& text, double* out, std::string* why) {
  const char* begin = text.c_str();
  while (std::isspace(static_cast<unsigned char>(*begin))) ++begin;
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(begin, &end);
  while (end != nullptr && std::isspace(static_cast<unsigned char>(*end))) ++end;
  if (end == begin || end == nullptr || *end != '\0') {
    *why = "expected a number, got " + Quoted(text);
    return false;
  }
  if (!std::isfinite(v) || errno == ERANGE) {
    if (!std::isfinite(v) || std::abs(v) > 1.0) {
      *why = "must be a finite number, got " + Quoted(text);
      return false;
    }
  }
  *out = v;
  return true;
}

bool ParseInteger(const std::string& text, long long lo, long long hi, long long* out,
                  std::string* why) {
  double v = 0.0;
  if (!ParseNumber(text, &v, why)) {
    *why = "expected a whole number, got " + Quoted(text);
    return false;
  }
  if (v != std::floor(v)) {
    *why = "expected a whole number, got " + Quoted(text);
    return false;
  }
  if (v < static_cast<double>(lo) || v > static_cast<double>(hi)) {
    *why = "must be in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got " + Quoted(text);
    return false;
  }
  *out = static_cast<long long>(v);
  return true;
}

namespace {

[[noreturn]] void Fail(const std::string& origin, const std::string& key, const std::string& what) {
  throw io::FileError(origin + ": " + (key.empty() ? std::string() : key + ": ") + what);
}

std::string Line(const YAML::Node& n) {
  const YAML::Mark m = n.Mark();
  return m.line >= 0 ? "line " + std::to_string(m.line + 1) : "(top)";
}

// Duplicate keys are kept by yaml-cpp (lookups return the first): refuse them, and keys that
// are mappings or lists, anywhere in the document. Depth is bounded by the parser's own limit.
void CheckKeys(const YAML::Node& n, const std::string& origin, int depth) {
  if (depth > 64) Fail(origin, Line(n), "nested too deeply");
  if (n.IsMap()) {
    std::set<std::string> seen;
    for (const auto& kv : n) {
      if (!kv.first.IsScalar()) Fail(origin, Line(kv.first), "a key must be a plain name");
      const std::string& k = kv.first.Scalar();
      if (!seen.insert(k).second) Fail(origin, Line(kv.first), "duplicate key " + Quoted(k));
      CheckKeys(kv.second, origin, depth + 1);
    }
  } else if (n.IsSequence()) {
    for (const auto& item : n) CheckKeys(item, origin, depth + 1);
  }
}

// Anchors and aliases are refused before the document is loaded: an alias shares its node, so a
// few hundred bytes of nested aliases (an "alias bomb") make a tree of billions of nodes for
// every walk over it (the key checks below, the readers). No file of the project uses them.
// The parser's events come before any node is built; the first anchor stops it.
class RefuseAnchors : public YAML::EventHandler {
 public:
  explicit RefuseAnchors(const std::string& origin) : origin_(origin) {}
  void OnDocumentStart(const YAML::Mark& /*mark*/) override {}
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark& /*mark*/, YAML::anchor_t /*anchor*/) override {}
  void OnAlias(const YAML::Mark& mark, YAML::anchor_t /*anchor*/) override {
    Refuse(mark, "alias");
  }
  void OnScalar(const YAML::Mark& /*mark*/, const std::string& /*tag*/, YAML::anchor_t /*anchor*/,
                const std::string& /*value*/) override {}
  void OnSequenceStart(const YAML::Mark& /*mark*/, const std::string& /*tag*/,
                       YAML::anchor_t /*anchor*/, YAML::EmitterStyle::value /*style*/) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark& /*mark*/, const std::string& /*tag*/, YAML::anchor_t /*anchor*/,
                  YAML::EmitterStyle::value /*style*/) override {}
  void OnMapEnd() override {}
  void OnAnchor(const YAML::Mark& mark, const std::string& anchor_name) override {
    Refuse(mark, "anchor '&" + anchor_name + "'");
  }

 private:
  [[noreturn]] void Refuse(const YAML::Mark& mark, const std::string& what) const {
    Fail(origin_, "line " + std::to_string(mark.line + 1),
         what + ": YAML anchors and aliases are not accepted");
  }
  const std::string& origin_;
};

void CheckNoAnchors(const std::string& text, const std::string& origin) {
  // Only texts that could hold one are parsed twice.
  if (text.find_first_of("&*") == std::string::npos) return;
  std::istringstream in(text);
  YAML::Parser parser(in);
  RefuseAnchors handler(origin);
  // The first document only: it is the one YAML::Load reads. Looping until HandleNextDocument
  // returns false never ended on some malformed streams (yaml-cpp 0.7 reports another
  // document without consuming input; found by rig_fuzzer and coil_model_fuzzer).
  parser.HandleNextDocument(handler);
}

}  // namespace

YAML::Node ParseYaml(const std::string& text, const std::string& origin) {
  YAML::Node root;
  try {
    CheckNoAnchors(text, origin);
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    Fail(origin, "line " + std::to_string(e.mark.line + 1), "YAML syntax error: " + e.msg);
  }
  CheckKeys(root, origin, 0);
  return root;
}

YAML::Node LoadYamlFile(const std::string& path) {
  return ParseYaml(io::ReadSmallFile(path), path);
}

double YamlNumber(const YAML::Node& n, const std::string& origin, const std::string& key) {
  if (!n) Fail(origin, key, "missing");
  if (!n.IsScalar()) Fail(origin, key, "expected a number");
  double v = 0.0;
  std::string why;
  if (!ParseNumber(n.Scalar(), &v, &why)) {
    // YAML spellings of non-finite numbers (.nan, .inf) are refused as such.
    double y = 0.0;
    try {
      y = n.as<double>();
    } catch (const YAML::Exception&) {
      Fail(origin, key, why);
    }
    Fail(origin, key, CheckFinite(y).empty() ? why : CheckFinite(y));
  }
  return v;
}

long long YamlInteger(const YAML::Node& n, const std::string& origin, const std::string& key,
                      long long lo, long long hi) {
  if (!n) Fail(origin, key, "missing");
  if (!n.IsScalar()) Fail(origin, key, "expected a whole number");
  long long v = 0;
  std::string why;
  if (!ParseInteger(n.Scalar(), lo, hi, &v, &why)) Fail(origin, key, why);
  return v;
}

std::string YamlText(const YAML::Node& n, const std::string& origin, const std::string& key) {
  if (!n) Fail(origin, key, "missing");
  if (!n.IsScalar()) Fail(origin, key, "expected text");
  return n.Scalar();
}

}  // namespace magloc::validate
