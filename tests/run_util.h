// Helpers of the tests of beamcal run.
#ifndef BEAMCAL_TESTS_RUN_UTIL_H_
#define BEAMCAL_TESTS_RUN_UTIL_H_

#include <gtest/gtest.h>

#include <regex>
#include <string>
#include <vector>

#include "core/session_io.h"
#include "tests/test_util.h"

namespace beamcal {

// A test of `beamcal run` in a fresh folder: Run(log, driver, extra) runs it
// with the result to Path("result.json").
class RunLogTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = MakeTempDir(); }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }

  CommandOutput Run(const std::string& log, const std::string& driver,
                    const std::string& extra = "") {
    return RunBeamcal("run --session=" + log + " '--driver=" + driver +
                      "' --out=" + Path("result.json") + " " + extra);
  }

  std::string dir_;
};

// The observations of a session file; a failed test if it does not read.
inline std::vector<Observation> Observations(const std::string& path) {
  StatusOr<Session> s = ReadSessionFile(path);
  EXPECT_TRUE(s.ok()) << s.status().message();
  return s.ok() ? s->observations : std::vector<Observation>();
}

// The log at `path` holds a prefix of `reference` (by id): a stopped run
// lost or invented nothing.
inline void ExpectLoggedPrefix(const std::string& path, const std::vector<Observation>& reference) {
  const std::vector<Observation> saved = Observations(path);
  ASSERT_LE(saved.size(), reference.size());
  for (size_t i = 0; i < saved.size(); ++i) EXPECT_EQ(saved[i].id, reference[i].id);
}

// The number of requests of a run, from its transcript ("-> N {...}").
inline int RequestsIn(const std::string& transcript) {
  int last = 0;
  const std::regex sent("(^|\\n)-> (\\d+) ");
  for (std::sregex_iterator it(transcript.begin(), transcript.end(), sent), end; it != end; ++it)
    last = std::stoi((*it)[2]);
  return last;
}

}  // namespace beamcal

#endif  // BEAMCAL_TESTS_RUN_UTIL_H_
