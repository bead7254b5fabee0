#include "framescope/evaluation/progress.h"

#include <unistd.h>

#include <cstdio>

namespace framescope::evaluation {

Progress::Progress() : enabled_(::isatty(STDERR_FILENO) == 1) {
  start_ = last_ = std::chrono::steady_clock::now();
}

Progress::~Progress() {
  if (printed_) std::fputc('\n', stderr);
}

void Progress::Update(std::uint64_t frames, double fraction) {
  if (!enabled_) return;
  auto now = std::chrono::steady_clock::now();
  if (now - last_ < std::chrono::milliseconds(500)) return;
  last_ = now;
  double elapsed_s = std::chrono::duration<double>(now - start_).count();
  double fps = elapsed_s > 0 ? static_cast<double>(frames) / elapsed_s : 0;
  if (fraction > 0 && fraction <= 1) {
    double left_s = elapsed_s * (1 - fraction) / fraction;
    std::fprintf(stderr, "\r%llu frames  %.1f fps  %3.0f%%  %.0f s left   ",
                 static_cast<unsigned long long>(frames), fps, 100 * fraction, left_s);
  } else {
    std::fprintf(stderr, "\r%llu frames  %.1f fps   ", static_cast<unsigned long long>(frames),
                 fps);
  }
  printed_ = true;
}

}  // namespace framescope::evaluation
