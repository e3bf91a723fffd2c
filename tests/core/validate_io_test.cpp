// The shared input-validation layer: number checks, whole numbers without truncation, YAML
// documents (duplicate and non-scalar keys), bounded reads and atomic outputs.
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "magloc/core/io.h"
#include "magloc/core/quote.h"
#include "magloc/core/validate.h"

namespace magloc {
namespace {

std::string Temp(const std::string& name) {
  return ::testing::TempDir() + "magloc_validate_io_" + std::to_string(::getpid()) + "_" + name;
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

TEST(Validate, NumbersMustBeFiniteAndInRange) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(validate::CheckFinite(nan), "");
  EXPECT_NE(validate::CheckPositive(nan), "");
  EXPECT_NE(validate::CheckPositive(0.0), "");
  EXPECT_NE(validate::CheckPositive(1e308, 1e6), "");
  EXPECT_EQ(validate::CheckPositive(3.0, 1e6), "");
  EXPECT_NE(validate::CheckNonNegative(-1.0), "");
  EXPECT_NE(validate::CheckRange(nan, 0, 1), "");
  EXPECT_EQ(validate::CheckRange(0.5, 0, 1), "");
  // The message carries the value in a short form, never DBL_MAX in full.
  EXPECT_LT(validate::CheckPositive(1e308, std::numeric_limits<double>::max()).size(), 60u);
}

TEST(Validate, WholeNumbersAreNeverTruncated) {
  long long v = 0;
  std::string why;
  EXPECT_TRUE(validate::ParseInteger("1e3", 0, 5000, &v, &why));
  EXPECT_EQ(v, 1000);
  EXPECT_TRUE(validate::ParseInteger(" 12 ", 0, 100, &v, &why));
  EXPECT_EQ(v, 12);
  EXPECT_FALSE(validate::ParseInteger("1e9", 1, 1024, &v, &why));
  EXPECT_NE(why.find("1..1024"), std::string::npos) << why;
  EXPECT_FALSE(validate::ParseInteger("1.5", 0, 10, &v, &why));
  EXPECT_FALSE(validate::ParseInteger("12abc", 0, 100, &v, &why));
  EXPECT_FALSE(validate::ParseInteger("", 0, 100, &v, &why));
  EXPECT_FALSE(validate::ParseInteger("nan", 0, 100, &v, &why));
  EXPECT_FALSE(validate::ParseInteger("1e400", 0, 100, &v, &why));
  EXPECT_FALSE(validate::ParseInteger("-5", 0, 100, &v, &why));
}

// Anchors and aliases are refused before anything is loaded, in every YAML file the project
// reads (they all come through ParseYaml): an alias bomb would otherwise be walked as billions
// of nodes.
TEST(Validate, YamlAnchorsAndAliasesAreRefused) {
  auto error = [](const std::string& text) {
    try {
      validate::ParseYaml(text, "f.yaml");
    } catch (const io::FileError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error("a: &x [1, 2]\nb: *x\n"),
            "f.yaml: line 1: anchor '&x': YAML anchors and aliases are not accepted");
  EXPECT_EQ(error("a: 1\nb: {c: &y 2}\n"),
            "f.yaml: line 2: anchor '&y': YAML anchors and aliases are not accepted");
  // '&' and '*' inside text are not anchors.
  EXPECT_EQ(error("a: 'x & y'\nb: \"*\"\nc: a*b&c\n"), "");
  // A dangling alias is a syntax error of its own.
  EXPECT_NE(error("a: *nothing\n").find("f.yaml: line 1: YAML syntax error"), std::string::npos)
      << error("a: *nothing\n");
}

// The system reads a path up to its first NUL: "a\0b" would open "a". Refused wherever a
// path is read or written.
TEST(Io, PathsWithANulByteAreRefused) {
  const std::string real = Temp("nul_target.yaml");
  std::ofstream(real) << "a: 1\n";
  const std::string with_nul = real + std::string(1, '\0') + "junk";
  const std::string why = "a file name cannot contain a NUL byte";
  for (int k = 0; k < 4; ++k) {
    try {
      if (k == 0) (void)io::ReadSmallFile(with_nul);
      if (k == 1) (void)io::CheckRegularFile(with_nul);
      if (k == 2) io::CheckOutputPath(with_nul, {}, "--out");
      if (k == 3) io::AtomicOutput out(with_nul, {}, "--out");
      ADD_FAILURE() << "case " << k << " accepted a path with a NUL";
    } catch (const io::FileError& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(real + "\\0junk"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(Slurp(real), "a: 1\n");
  ::unlink(real.c_str());
}

// Input echoed in a message is cut at 60 characters, with its length; control bytes shown.
TEST(Validate, LongInputIsQuotedCut) {
  EXPECT_EQ(Quoted("abc"), "'abc'");
  EXPECT_EQ(Quoted(std::string("a\0b\n", 4)), "'a\\x00b\\x0a'");
  const std::string cell(100000, '7');
  EXPECT_EQ(Quoted(cell), "'" + std::string(60, '7') + "...' (100000 characters)");
  std::string why;
  double v = 0;
  EXPECT_FALSE(validate::ParseNumber(cell + "x", &v, &why));
  EXPECT_LT(why.size(), 120u) << why.substr(0, 200);
  EXPECT_NE(why.find("(100001 characters)"), std::string::npos) << why.substr(0, 200);
}

TEST(Validate, YamlDuplicateAndNonScalarKeysAreRefused) {
  EXPECT_NO_THROW(validate::ParseYaml("a: 1\nb: {c: 2}\n", "f.yaml"));
  try {
    validate::ParseYaml("a: 1\nb: 2\na: 3\n", "f.yaml");
    FAIL();
  } catch (const io::FileError& e) {
    EXPECT_EQ(std::string(e.what()), "f.yaml: line 3: duplicate key 'a'");
  }
  EXPECT_THROW(validate::ParseYaml("x: [{k: 1, k: 2}]\n", "f.yaml"), io::FileError);
  EXPECT_THROW(validate::ParseYaml("? [1, 2]\n: 3\n", "f.yaml"), io::FileError);
  EXPECT_THROW(validate::ParseYaml("a: [\n", "f.yaml"), io::FileError);
}

TEST(Validate, YamlNumbersNameTheKey) {
  const YAML::Node n = validate::ParseYaml("a: .nan\nb: abc\nc: 1e400\nd: 2.5\n", "f.yaml");
  EXPECT_DOUBLE_EQ(validate::YamlNumber(n["d"], "f.yaml", "d"), 2.5);
  for (const char* k : {"a", "b", "c", "missing"}) {
    try {
      validate::YamlNumber(n[k], "f.yaml", k);
      FAIL() << k;
    } catch (const io::FileError& e) {
      EXPECT_EQ(std::string(e.what()).rfind(std::string("f.yaml: ") + k + ": ", 0), 0u) << e.what();
    }
  }
  EXPECT_THROW(validate::YamlInteger(n["d"], "f.yaml", "d", 0, 10), io::FileError);
}

TEST(Io, SmallReadsRefuseStreamsDirectoriesAndLargeFiles) {
  EXPECT_THROW(io::ReadSmallFile("/dev/zero"), io::FileError);
  EXPECT_THROW(io::ReadSmallFile(::testing::TempDir()), io::FileError);
  EXPECT_THROW(io::ReadSmallFile(Temp("missing")), io::FileError);
  const std::string big = Temp("big");
  {
    std::ofstream out(big);
    out << std::string(2000, 'x');
  }
  EXPECT_THROW(io::ReadSmallFile(big, 1000), io::FileError);
  EXPECT_EQ(io::ReadSmallFile(big, 4000).size(), 2000u);
  std::remove(big.c_str());
}

TEST(Io, AtomicOutputLeavesTheTargetUntilCommit) {
  const std::string path = Temp("out.txt");
  io::WriteFileAtomic(path, "old\n");
  {
    io::AtomicOutput out(path);
    out.Write("new\n");
    EXPECT_EQ(Slurp(path), "old\n");
  }  // not committed: the temporary goes, the target stays
  EXPECT_EQ(Slurp(path), "old\n");
  io::AtomicOutput out(path);
  out.Write("new\n");
  out.Commit();
  EXPECT_EQ(Slurp(path), "new\n");
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_NE(st.st_mode & 0044, 0u) << "the usual mode, not mkstemp's 0600";
  std::remove(path.c_str());
}

TEST(Io, OutputThatIsAnInputIsRefused) {
  const std::string in = Temp("in.txt");
  io::WriteFileAtomic(in, "data\n");
  EXPECT_THROW(io::AtomicOutput(in, {in}, "--out"), io::FileError);
  EXPECT_THROW(io::CheckOutputPath(in, {in}, "--out"), io::FileError);
  EXPECT_THROW(io::CheckOutputPath(::testing::TempDir(), {}, "--out"), io::FileError);
  EXPECT_THROW(io::CheckOutputPath("/nonexistent-folder/x", {}, "--out"), io::FileError);
  EXPECT_EQ(Slurp(in), "data\n");
  std::remove(in.c_str());
}

TEST(Io, FullDiskIsAWriteError) {
  EXPECT_THROW(io::WriteFileAtomic("/dev/full", "x\n"), io::WriteError);
  EXPECT_NO_THROW(io::WriteFileAtomic("/dev/null", "x\n"));
}

}  // namespace
}  // namespace magloc
