// Usage errors of the real binary name the word that is wrong, where, and the nearest name
// that exists ("did you mean"), with exit 2 before any work.
#include <string>

#include <gtest/gtest.h>

#include "../support/magloc_cli.h"

namespace {

using magloc::test::RunMagloc;

TEST(CliUsage, AMisspeltFlagNamesTheFlagAndTheNearestOne) {
  const auto r = RunMagloc("sim localize --nosie 0.05 --frames 10");
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("sim localize: unknown flag --nosie (did you mean --noise?)"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(r.out, "");
}

TEST(CliUsage, AMisspeltSubcommandNamesTheNearestOne) {
  const auto r = RunMagloc("sim localise --noise 0.05");
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("sim: unknown subcommand 'localise' (did you mean 'localize'?)"),
            std::string::npos)
      << r.err;
  const auto top = RunMagloc("replya data.lcmlog");
  EXPECT_EQ(top.status, 2) << top.err;
  EXPECT_NE(top.err.find("unknown subcommand 'replya' (did you mean 'replay'?)"), std::string::npos)
      << top.err;
}

TEST(CliUsage, AWordFarFromEveryNameListsTheChoicesInstead) {
  const auto r = RunMagloc("sim zzzzzzzz");
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("sim: unknown subcommand 'zzzzzzzz' (one of: "), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("did you mean"), std::string::npos) << r.err;
  const auto f = RunMagloc("rig --qwertyuiop");
  EXPECT_EQ(f.status, 2) << f.err;
  EXPECT_NE(f.err.find("rig: unknown flag --qwertyuiop (see --help)"), std::string::npos) << f.err;
}

TEST(CliUsage, FlagValuesAndKnownFlagsAreNotMistakenForTypos) {
  // A bad value of a known flag keeps CLI11's own message (the flag exists).
  const auto r = RunMagloc("sim localize --noise banana");
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_EQ(r.err.find("unknown flag"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--noise"), std::string::npos) << r.err;
  // A misspelt flag after a value that looks like a word: the flag is found, not the value.
  const auto s = RunMagloc("sim localize --algo dipole --frame 10");
  EXPECT_EQ(s.status, 2) << s.err;
  EXPECT_NE(s.err.find("unknown flag --frame (did you mean --frames?)"), std::string::npos)
      << s.err;
}

TEST(CliUsage, ABadLcmUrlIsRefusedBeforeAnyWork) {
  // udp:// is not an LCM provider: liblcm would print its own error and demo would run on.
  const auto r = RunMagloc("demo --lcm udp://239.255.76.67:7667 --duration 0.2 --viewer off");
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("is not an LCM URL"), std::string::npos) << r.err;
  EXPECT_EQ(r.out, "");
  const auto replay = RunMagloc("replay no-such.lcmlog --lcm tcp://localhost:7700");
  EXPECT_EQ(replay.status, 2) << replay.err;
  EXPECT_NE(replay.err.find("is not an LCM URL"), std::string::npos) << replay.err;
}

TEST(CliUsage, ARigUnderModelsIsFoundFromAnyFolder) {
  // The default rig is found through the models folder; `--rig models/...` is too.
  const auto r = magloc::test::RunShell(std::string("cd /tmp && ") + MAGLOC_BIN +
                                        " rig --json --rig models/default_rig.yaml");
  const auto d = RunMagloc("rig --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, d.out);
  const auto missing = RunMagloc("rig --rig models/no_such_rig.yaml");
  EXPECT_EQ(missing.status, 2) << missing.err;
  EXPECT_NE(missing.err.find("no_such_rig.yaml"), std::string::npos) << missing.err;
}

}  // namespace
