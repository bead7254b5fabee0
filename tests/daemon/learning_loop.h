// The learning loop's end-to-end fixture, all real: framescope-oracle on
// loopback over TLS labels what framescoped selects from a directory of
// frames per phase; after each phase the source ends, the idle window
// opens, and the daemon retrains with the real framescope-train, validates
// and promotes or rejects. The store's model rows are read back after each
// phase. learning_e2e_test (a fixed camera) and learning_dashcam_e2e_test
// (a moving one) are built on it.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "../support/net.h"
#include "../support/oracle_daemon.h"
#include "../support/process.h"
#include "../support/sqlite_query.h"
#include "../support/temp_dir.h"
#include "../support/tls.h"
#include "framescope/config/choices.h"

namespace framescope::testing {

using namespace std::chrono_literals;

// One phase's model row: what the registry decided and the AP@50 of the
// candidate and of the model it was compared with, per phase.
struct PhaseResult {
  int version = 0;
  std::string state;
  int replay_frames = 0;
  nlohmann::json metrics;
  double Candidate(int phase) const { return At("candidate", phase); }
  double Active(int phase) const { return At("active", phase); }
  // -1 when not measured (no such model, or no ground truth in that phase).
  double At(const char* who, int phase) const {
    const auto m = metrics.find(who);
    if (m == metrics.end()) return -1;
    const auto p = m->find("phase_map50");
    if (p == m->end()) return -1;
    const auto it = p->find(std::to_string(phase));
    return it == p->end() ? -1 : it->get<double>();
  }
};

// What a phase's daemon runs with beyond the fixture's own settings.
struct LoopConfig {
  std::string source;  // camera.source
  double replay_share = 0.3;
  framescope::config::AtEnd at_end = framescope::config::AtEnd::kIdle;
  framescope::config::Pace pace = framescope::config::Pace::kMax;
  std::string learning;  // more [learning] lines, e.g. head = "centernet-head"
  double rate = 0.5;
  int min_new_labels = 30;
  int steps = 100;
  std::string store;  // more [store] lines, e.g. quota_bytes = "4 MiB"
};

class LearningLoop : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(pki_.ok());
    oracle_log_ = Path("oracle.log");
    ASSERT_TRUE(oracle_.Start(pki_, FreePort(), oracle_log_)) << Slurp(oracle_log_);
  }
  void TearDown() override {
    daemon_.Kill();
    oracle_.Kill();
  }

  std::string Path(const std::string& f) const { return dir_.path() + "/" + f; }

  std::string WriteConfig(const LoopConfig& c) {
    const std::string path = Path("framescope.toml");
    std::ofstream(path) << "[camera]\nsource = \"" << c.source << "\"\npace = \""
                        << framescope::config::Name(c.pace) << "\"\nfps = 10\nat_end = \""
                        << framescope::config::Name(c.at_end)
                        << "\"\n[selection]\nrate = " << c.rate
                        << "\nblock_frames = 20\n[store]\ndir = \"" << Path(store_) << "\"\n"
                        << c.store << "[oracle]\n"
                        << oracle_.ConfigLines(pki_)
                        << "batch_frames = 8\nbatch_max_delay_ms = 300\n"
                           "[learning]\nmin_new_labels = "
                        << c.min_new_labels << "\nsteps = " << c.steps
                        << "\nbatch = 16\n"
                           "validation_share = 0.25\nmax_regression = 0.05\nseed = 1\n"
                           // nice 10, not 19: the tests beside this one in
                           // its session run at nice 0, and a nice-19
                           // trainer would get about 1.5% of a core
                           // (docs/testing.md, "Tests under load").
                           "nice = 10\n"
                           "replay_share = "
                        << c.replay_share << "\ntrainer = \"" << FRAMESCOPE_TRAIN << "\"\n"
                        << c.learning
                        << "\n[learning.idle]\nno_frames_s = 3600\non_source_end = true\n"
                           "max_load = 1000\nmin_duration_s = 1\n"
                           "[control]\nsocket = \""
                        << Path("control.sock") << "\"\n";
    return path;
  }

  void StartDaemon(const std::string& config) { daemon_.Start(config, dir_.path()); }
  int StopDaemon() { return daemon_.Stop(); }
  // framescopectl's stdout and stderr, and its exit code.
  std::string Ctl(const std::string& args, int* rc = nullptr) {
    const Ran r = RunShell(
        std::string(FRAMESCOPECTL) + " --socket " + Path("control.sock") + " " + args + " 2>&1",
        ::testing::TempDir());
    if (rc) *rc = r.exit_code;
    return r.out;
  }
  std::string Q(const std::string& sql) const {
    return QueryText(Path(store_ + "/framescope.db"), sql.c_str());
  }

  // Streams phase `phase` (0-based) with `config` and waits for the
  // retrain it triggers; `label` names the run in the printed summary.
  PhaseResult RunPhase(int phase, const LoopConfig& config, const std::string& label) {
    PhaseResult r;
    StartDaemon(WriteConfig(config));
    const std::string phase_rows =
        "SELECT count(*) FROM models WHERE phase = " + std::to_string(phase + 1);
    const bool decided = Eventually(
        [&] {
          return Q(phase_rows) == "1" ||
                 ::waitpid(daemon_.pid(), nullptr, WNOHANG) == daemon_.pid();
        },
        900s);
    EXPECT_TRUE(decided) << Slurp(daemon_.log());
    const std::string log = Slurp(daemon_.log());
    EXPECT_NE(log.find("retrain of phase " + std::to_string(phase + 1) + " (idle)"),
              std::string::npos)
        << log;
    EXPECT_EQ(StopDaemon(), 0) << log;
    const std::string row =
        Q("SELECT version || '|' || state || '|' || replay_frames || '|' || metrics FROM models "
          "WHERE phase = " +
          std::to_string(phase + 1));
    const auto bar1 = row.find('|'), bar2 = row.find('|', bar1 + 1), bar3 = row.find('|', bar2 + 1);
    EXPECT_NE(bar3, std::string::npos) << row << "\n" << log;
    if (bar3 == std::string::npos) return r;
    r.version = std::stoi(row.substr(0, bar1));
    r.state = row.substr(bar1 + 1, bar2 - bar1 - 1);
    r.replay_frames = std::stoi(row.substr(bar2 + 1, bar3 - bar2 - 1));
    r.metrics = nlohmann::json::parse(row.substr(bar3 + 1));
    std::fprintf(stderr,
                 "%s, phase %d: v%d %s, %d replayed; AP@50 on phase 1: %.3f (was %.3f), on phase "
                 "%d: %.3f (was %.3f); %s\n",
                 label.c_str(), phase + 1, r.version, r.state.c_str(), r.replay_frames,
                 r.Candidate(1), r.Active(1), phase + 1, r.Candidate(phase + 1),
                 r.Active(phase + 1), r.metrics.value("decision", "").c_str());
    return r;
  }

  TestPki pki_;
  TempDir dir_{"framescope-learning"};
  OracleProcess oracle_;
  DaemonProcess daemon_;
  std::string store_ = "store";
  std::string oracle_log_;
};

}  // namespace framescope::testing
