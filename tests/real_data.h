#pragma once

/// @file
/// Where the tests find real OCT data. Two kinds:
/// - fixtures inside the repository (tests/data/hexapod: 35 real frames and their LICENSE), so a
///   plain clone tests real data: TestDataDir();
/// - the whole recording in ../shared/data (OCTCAL_SHARED_DATA_DIR), which CI has: a test that
///   needs it calls OCTCAL_REQUIRE_SHARED_DATA(path) first, which fails the test when the data are
///   missing and the environment variable CI is set (CI must not pass by skipping), and elsewhere
///   skips it, saying why on stderr and in the test's output.

#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>

namespace octcal::testing {

inline std::filesystem::path SharedDataDir() { return OCTCAL_SHARED_DATA_DIR; }
inline std::filesystem::path TestDataDir() { return OCTCAL_TEST_DATA_DIR; }

/// True when the environment variable CI is set and not empty.
inline bool InCi() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && *ci != '\0';
}

}  // namespace octcal::testing

/// In a TEST body: returns from it — a failure under CI, a skip elsewhere — when `path` (a folder
/// or file of the shared data) does not exist.
#define OCTCAL_REQUIRE_SHARED_DATA(required)                                                                    \
  do {                                                                                                          \
    const std::filesystem::path octcal_required_data_ = (required);                                             \
    if (!std::filesystem::exists(octcal_required_data_)) {                                                      \
      if (::octcal::testing::InCi()) {                                                                          \
        FAIL() << "the real data " << octcal_required_data_ << " are missing, and CI must have them "           \
               << "(set OCTCAL_SHARED_DATA_DIR when configuring)";                                              \
      }                                                                                                         \
      std::fprintf(stderr, "skipping: the real data %s are not here (configure with OCTCAL_SHARED_DATA_DIR)\n", \
                   octcal_required_data_.string().c_str());                                                     \
      GTEST_SKIP() << "real data not found at " << octcal_required_data_                                        \
                   << " (configure with -DOCTCAL_SHARED_DATA_DIR=…; under CI this fails)";                      \
    }                                                                                                           \
  } while (0)
