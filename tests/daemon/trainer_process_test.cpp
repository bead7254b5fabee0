// The trainer child (daemon/trainer_process.h) as a real process: a shell
// script stands in for the trainer, and reports what it was given.
#include "trainer_process.h"

#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <thread>

namespace {

using framescope::daemon::TrainerProcess;
using namespace std::chrono_literals;

// Polls until the child ends (at most 120 s: it runs at nice 19, and on a
// busy machine that is slow), collecting its lines.
int Finish(TrainerProcess& p, std::vector<std::string>& lines) {
  const auto deadline = std::chrono::steady_clock::now() + 120s;
  while (std::chrono::steady_clock::now() < deadline) {
    p.ReadLines(lines);
    if (auto code = p.Poll()) {
      p.ReadLines(lines);
      return *code;
    }
    std::this_thread::sleep_for(10ms);
  }
  return -1;
}

TEST(TrainerProcess, LinesExitCodeAndTheLowestPriorities) {
  // The test process blocks SIGTERM as the daemon does: the child must not inherit it.
  sigset_t block;
  sigemptyset(&block);
  sigaddset(&block, SIGTERM);
  ASSERT_EQ(::pthread_sigmask(SIG_BLOCK, &block, nullptr), 0);
  auto p = TrainerProcess::Spawn({"/bin/sh", "-c",
                                  "echo \"nice=$(cut -d' ' -f19 /proc/self/stat)\"; "
                                  "echo \"io=$(ionice -p $$)\"; "
                                  "echo \"blocked=$(grep SigBlk /proc/self/status | cut -f2)\"; "
                                  "printf 'no newline at the end'; exit 3"});
  ASSERT_TRUE(p.ok()) << p.status().message();
  std::vector<std::string> lines;
  EXPECT_EQ(Finish(**p, lines), 3);
  ASSERT_EQ(lines.size(), 3u) << "a partial last line is not a line";
  EXPECT_EQ(lines[0], "nice=19");
  EXPECT_EQ(lines[1], "io=idle");
  EXPECT_EQ(lines[2], "blocked=0000000000000000");
  ::pthread_sigmask(SIG_UNBLOCK, &block, nullptr);
}

TEST(TrainerProcess, TheChildRunsAtTheNiceValueItIsGiven) {
  auto p = TrainerProcess::Spawn(
      {"/bin/sh", "-c", "echo \"nice=$(cut -d' ' -f19 /proc/self/stat)\""}, 7);
  ASSERT_TRUE(p.ok()) << p.status().message();
  std::vector<std::string> lines;
  EXPECT_EQ(Finish(**p, lines), 0);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], "nice=7");
}

TEST(TrainerProcess, TerminateAsksTheChildToStop) {
  auto p = TrainerProcess::Spawn({"/bin/sh", "-c",
                                  "trap 'echo stopped step=4; exit 75' TERM; echo ready; "
                                  "while :; do sleep 0.05; done"});
  ASSERT_TRUE(p.ok()) << p.status().message();
  std::vector<std::string> lines;
  const auto deadline = std::chrono::steady_clock::now() + 120s;
  while (lines.empty() && std::chrono::steady_clock::now() < deadline) {
    (*p)->ReadLines(lines);
    std::this_thread::sleep_for(10ms);
  }
  ASSERT_EQ(lines, std::vector<std::string>{"ready"});
  EXPECT_FALSE((*p)->Poll().has_value());
  (*p)->Terminate();
  EXPECT_EQ(Finish(**p, lines), 75);
  EXPECT_EQ(lines.back(), "stopped step=4");
}

TEST(TrainerProcess, DestroyingKillsAndReaps) {
  pid_t pid = 0;
  {
    auto p = TrainerProcess::Spawn({"/bin/sleep", "60"});
    ASSERT_TRUE(p.ok());
    pid = (*p)->pid();
    EXPECT_EQ(::kill(pid, 0), 0);
  }
  EXPECT_NE(::kill(pid, 0), 0) << "the child outlived its owner or was left a zombie";
}

TEST(TrainerProcess, ItStopsWhenTheThreadThatSpawnedItEnds) {
  // As when the daemon is killed with -9: the trainer gets SIGTERM, not orphaned.
  std::unique_ptr<TrainerProcess> p;
  std::thread([&] {
    auto spawned = TrainerProcess::Spawn(
        {"/bin/sh", "-c", "trap 'exit 75' TERM; while :; do sleep 0.05; done"});
    ASSERT_TRUE(spawned.ok());
    p = std::move(spawned).value();
    std::this_thread::sleep_for(200ms);  // the shell has set its trap
  }).join();
  ASSERT_TRUE(p);
  std::vector<std::string> lines;
  const int code = Finish(*p, lines);
  EXPECT_TRUE(code == 75 || code == 128 + SIGTERM) << code;  // trapped, or not yet
}

TEST(TrainerProcess, ErrorsNameTheCommand) {
  auto relative = TrainerProcess::Spawn({"framescope-train"});
  ASSERT_FALSE(relative.ok());
  EXPECT_NE(relative.status().message().find("absolute path"), std::string::npos);
  auto missing = TrainerProcess::Spawn({"/nonexistent/trainer"});
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("'/nonexistent/trainer' is not executable"),
            std::string::npos)
      << missing.status().message();
  EXPECT_NE(missing.status().message().find("learning.trainer"), std::string::npos);
  auto signalled = TrainerProcess::Spawn({"/bin/sh", "-c", "kill -KILL $$"});
  ASSERT_TRUE(signalled.ok());
  std::vector<std::string> lines;
  EXPECT_EQ(Finish(**signalled, lines), 128 + SIGKILL);
}

}  // namespace
