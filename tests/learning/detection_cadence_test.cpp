// The head's turns and what the event and density baselines see
// (learning/detection_cadence.h).
#include "framescope/learning/detection_cadence.h"

#include <gtest/gtest.h>

namespace framescope::learning {
namespace {

Box At(float x, std::int32_t class_id = 2) {
  Box b;
  b.class_id = class_id;
  b.x1 = x;
  b.y1 = 0;
  b.x2 = x + 10;
  b.y2 = 10;
  return b;
}

TEST(DetectionCadence, TheHeadRunsOnEveryNthFrame) {
  DetectionCadence c(3);
  std::vector<int> turns;
  for (int frame = 0; frame < 9; ++frame) {
    if (c.due()) {
      turns.push_back(frame);
      c.Detected({}, 1);
    } else {
      c.CountDown();
    }
  }
  EXPECT_EQ(turns, (std::vector<int>{0, 3, 6}));
}

TEST(DetectionCadence, ADueFrameStaysDueUntilTheHeadRuns) {
  DetectionCadence c(4);
  c.Detected({At(0)}, 1);
  for (int i = 0; i < 3; ++i) {
    ASSERT_FALSE(c.due());
    c.CountDown();
  }
  EXPECT_TRUE(c.due());
  EXPECT_TRUE(c.due());  // no head on this frame: still due on the next
  c.Detected({}, 1);
  EXPECT_FALSE(c.due());
}

TEST(DetectionCadence, SkippedFramesKeepTheCountWithoutChange) {
  DetectionCadence c(2);
  EXPECT_EQ(c.Skipped().objects, 0);
  const FrameObjects first = c.Detected({At(0), At(50)}, 1);
  EXPECT_EQ(first.objects, 2);
  EXPECT_EQ(first.changes, 0);  // nothing before it to differ from
  EXPECT_EQ(c.Skipped().objects, 2);
  EXPECT_EQ(c.Skipped().changes, 0);
}

TEST(DetectionCadence, ChangesCountWithinASegmentOnly) {
  DetectionCadence c(1);
  c.Detected({At(0), At(50)}, 1);
  // One box stayed, one left, one came: two changes.
  FrameObjects next = c.Detected({At(0), At(100)}, 1);
  EXPECT_EQ(next.objects, 2);
  EXPECT_EQ(next.changes, 2);
  // A new segment (a gap, a loop): the scene before does not count.
  next = c.Detected({At(200), At(300), At(400)}, 2);
  EXPECT_EQ(next.objects, 3);
  EXPECT_EQ(next.changes, 0);
  next = c.Detected({At(200), At(300), At(400)}, 2);
  EXPECT_EQ(next.changes, 0);
}

}  // namespace
}  // namespace framescope::learning
