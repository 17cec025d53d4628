#include "common/detection/needle_detector.h"

#include <gtest/gtest.h>

namespace octcal {
namespace {

TEST(NeedleDetectorOptionsTest, PaperMethodNeedsAnInsertionDirection) {
  NeedleDetectorOptions o;
  o.method = TipMethod::kPaper;
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  o.insertion_direction = InsertionDirection::kPlusY;
  EXPECT_TRUE(o.IsValid(&error)) << error;
}

}  // namespace
}  // namespace octcal
