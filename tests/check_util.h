// The stored calibration of the check's end-to-end tests: the paper cell
// calibrated with the minimal plan (seed 3) and estimated, once per suite,
// in a temporary folder (cal_session.json, cal.json).
#ifndef BEAMCAL_TESTS_CHECK_UTIL_H_
#define BEAMCAL_TESTS_CHECK_UTIL_H_

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "tests/test_util.h"

namespace beamcal {

class CalibratedCellTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(MakeTempDir());
    ASSERT_EQ(RunBeamcal("simulate --scenario=paper --plan=minimal --seed=3 --out=" +
                         Path("cal_session.json"))
                  .exit_code,
              0);
    ASSERT_EQ(
        RunBeamcal("estimate --session=" + Path("cal_session.json") + " --out=" + Path("cal.json"))
            .exit_code,
        0);
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*dir_);
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Path(const std::string& name) { return *dir_ + "/" + name; }

 private:
  static inline std::string* dir_ = nullptr;
};

}  // namespace beamcal

#endif  // BEAMCAL_TESTS_CHECK_UTIL_H_
