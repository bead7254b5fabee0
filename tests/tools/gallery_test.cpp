// framescopectl gallery on a real store, loaded in a real headless Chromium
// (Debian's chromium): the page shows one thumbnail per frame with the
// oracle's boxes, logs nothing to the console, and its screenshot is kept
// as a test artefact (GALLERY_SCREENSHOT).
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <string>

#include "../support/labelled_store.h"
#include "../support/process.h"

namespace {

using framescope::testing::LabelledStore;
using framescope::testing::RunShell;
using framescope::testing::Slurp;

int Occurrences(const std::string& text, const std::string& what) {
  int n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// Chromium as a test drives it: headless, as root without its sandbox, the
// page's console on stderr, a few seconds of virtual time to load.
framescope::testing::Ran Chromium(const std::string& args, const std::string& dir) {
  return RunShell(
      "chromium --headless=new --no-sandbox --disable-gpu --no-first-run "
      "--user-data-dir=" +
          dir +
          "/chromium-profile --enable-logging=stderr --v=0 "
          "--virtual-time-budget=5000 " +
          args,
      dir);
}

class Gallery : public ::testing::Test {
 protected:
  void SetUp() override {
    cv::VideoCapture cap("/usr/share/doc/opencv-doc/examples/data/vtest.avi");
    cv::Mat frame;
    ASSERT_TRUE(cap.read(frame));
    cv::imencode(".jpg", frame, store_.jpeg, {cv::IMWRITE_JPEG_QUALITY, 80});
    store_.LabelBatch(6, 1.0);  // labelled, the k-th with k boxes
    store_.Select(3, 0.2);      // still pending
    out_ = store_.dir.path() + "/gallery";
  }
  framescope::testing::Ran Ctl(const std::string& args) {
    return RunShell(
        std::string(FRAMESCOPECTL) + " gallery --store " + store_.dir.path() + " " + args,
        store_.dir.path());
  }

  LabelledStore store_;
  std::string out_;
};

TEST_F(Gallery, ChromiumShowsEveryThumbnailWithItsBoxesAndNoConsoleError) {
  auto r = Ctl("--out " + out_ + " --frames 8");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, out_ + "/index.html: the newest 8 frames (5 labelled)\n");
  // The newest 8 of 9: the 3 pending and 5 of the 6 labelled (boxes 1-5).
  auto dom = Chromium("--dump-dom file://" + out_ + "/index.html", store_.dir.path());
  ASSERT_EQ(dom.exit_code, 0) << dom.err;
  EXPECT_EQ(Occurrences(dom.out, "<figure class=\"frame "), 8) << dom.out;
  EXPECT_EQ(Occurrences(dom.out, "<figure class=\"frame labeled\""), 5);
  EXPECT_EQ(Occurrences(dom.out, "<rect "), 1 + 2 + 3 + 4 + 5);
  EXPECT_EQ(Occurrences(dom.out, "<circle "), 8) << "one point per frame in the value plot";
  EXPECT_NE(dom.out.find("data-thumbnails-loaded=\"8\""), std::string::npos)
      << "every thumbnail decoded in the browser";
  EXPECT_EQ(dom.err.find("CONSOLE"), std::string::npos) << dom.err;
  // The screenshot, for a person to look at.
  auto shot = Chromium("--window-size=1400,1800 --screenshot=" + std::string(GALLERY_SCREENSHOT) +
                           " file://" + out_ + "/index.html",
                       store_.dir.path());
  ASSERT_EQ(shot.exit_code, 0) << shot.err;
  const cv::Mat png = cv::imread(GALLERY_SCREENSHOT);
  ASSERT_FALSE(png.empty()) << GALLERY_SCREENSHOT;
  EXPECT_EQ(png.cols, 1400);
}

TEST_F(Gallery, AMissingThumbnailShowsInTheBrowsersConsole) {
  // The console check can fail: a page whose image is gone logs it.
  ASSERT_EQ(Ctl("--out " + out_).exit_code, 0);
  ASSERT_EQ(std::remove((out_ + "/thumbs/1.jpg").c_str()), 0);
  auto dom = Chromium("--dump-dom file://" + out_ + "/index.html", store_.dir.path());
  ASSERT_EQ(dom.exit_code, 0) << dom.err;
  EXPECT_NE(dom.out.find("data-thumbnails-loaded=\"8\""), std::string::npos) << "9 minus 1";
  EXPECT_NE(dom.err.find("thumbnail did not load: file://" + out_ + "/thumbs/1.jpg"),
            std::string::npos)
      << dom.err;
  EXPECT_NE(dom.err.find("CONSOLE"), std::string::npos) << dom.err;
}

TEST_F(Gallery, ErrorsNameTheStoreOrTheDirectory) {
  auto r = RunShell(std::string(FRAMESCOPECTL) + " gallery --store /nonexistent --out " + out_,
                    store_.dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("'/nonexistent/framescope.db'"), std::string::npos) << r.err;
  r = Ctl("--out /proc/no-such/gallery");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("gallery: cannot create '/proc/no-such/gallery'"), std::string::npos)
      << r.err;
  r = Ctl("");
  EXPECT_EQ(r.exit_code, 2) << "--out is required";
}

}  // namespace
