// The learning loop's rules (learning/promotion.h): phase boundaries from
// the registry's versions, and when a candidate replaces the active model.
#include "framescope/learning/promotion.h"

#include <gtest/gtest.h>

namespace framescope::learning {
namespace {

store::ModelRecord Version(std::int64_t last_upload_id) {
  store::ModelRecord r;
  r.last_upload_id = last_upload_id;
  return r;
}

TEST(PhaseCuts, DistinctUploadIdsAscendingWithoutTheStartingHead) {
  EXPECT_TRUE(PhaseCuts({}).empty());
  // The bootstrap head covers no upload (0); a rejected retrain of the
  // same phase shares its cut with the one that followed.
  EXPECT_EQ(PhaseCuts({Version(0), Version(40), Version(12), Version(40), Version(95)}),
            (std::vector<std::int64_t>{12, 40, 95}));
}

TEST(DecidePromotion, WithinTheRegressionMarginIsPromoted) {
  Promotion p = DecidePromotion(0.61, true, 0.62, 40, 0.02);
  EXPECT_TRUE(p.promote);
  EXPECT_EQ(p.reason, "mAP@50 0.610 >= 0.620 - 0.020");
  p = DecidePromotion(0.70, true, 0.62, 40, 0.0);
  EXPECT_TRUE(p.promote);
}

TEST(DecidePromotion, LosingMoreThanTheMarginIsRejected) {
  const Promotion p = DecidePromotion(0.55, true, 0.62, 40, 0.02);
  EXPECT_FALSE(p.promote);
  EXPECT_EQ(p.reason, "mAP@50 0.550 < 0.620 - 0.020 (learning.max_regression)");
}

TEST(DecidePromotion, NothingToCompareWithPromotesNothingToJudgeRejects) {
  EXPECT_TRUE(DecidePromotion(0.3, false, std::nullopt, 10, 0.02).promote);
  EXPECT_EQ(DecidePromotion(0.3, false, std::nullopt, 10, 0.02).reason, "no active model");
  EXPECT_EQ(DecidePromotion(0.3, true, std::nullopt, 10, 0.02).reason,
            "the active model has no AP@50 to compare");
  const Promotion p = DecidePromotion(std::nullopt, true, 0.62, 12, 0.02);
  EXPECT_FALSE(p.promote);
  EXPECT_EQ(p.reason,
            "no ground truth of the learning classes in the 12 validation frames: cannot judge it");
}

}  // namespace
}  // namespace framescope::learning
