// Test helper: child processes (the project's own binaries) and their logs.
#pragma once

#include <signal.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace framescope::testing {

// The environment entry that points the project's binaries at the build
// tree's pretrained models (every test target defines FRAMESCOPE_MODELS_DIR).
inline const std::string kModelsEnv = std::string("FRAMESCOPE_MODELS_DIR=") + FRAMESCOPE_MODELS_DIR;

// Starts `binary args...` with stderr to `log` and stdout to /dev/null;
// `env` entries are "NAME=value".
inline pid_t Spawn(const std::string& binary, const std::vector<std::string>& args,
                   const std::string& log, const std::vector<std::string>& env = {}) {
  pid_t pid = ::fork();
  if (pid == 0) {
    std::vector<std::string> copy = args;
    std::vector<char*> argv;
    std::string bin = binary;
    argv.push_back(bin.data());
    for (auto& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (!std::freopen(log.c_str(), "w", stderr)) ::_exit(126);
    if (!std::freopen("/dev/null", "w", stdout)) ::_exit(126);
    for (const std::string& e : env) ::putenv(const_cast<char*>(strdup(e.c_str())));
    ::execv(bin.c_str(), argv.data());
    ::_exit(127);
  }
  return pid;
}

// The exit code, or 128 + signal.
inline int Wait(pid_t pid) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

inline std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// What a shell command did: its exit code (-1 when killed), stdout, and
// stderr (through a file named for this process, so that two test
// processes running at once do not share it).
struct Ran {
  int exit_code = -1;
  std::string out, err;
};

inline Ran RunShell(const std::string& command, const std::string& err_dir) {
  const std::string err_path = err_dir + "/shell-" + std::to_string(::getpid()) + ".err";
  // In a subshell, so that a command's own "2>&1" still sends its stderr
  // to stdout.
  const std::string cmd = "(" + command + ") 2>" + err_path;
  Ran r;
  std::FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = ::pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = Slurp(err_path);
  return r;
}

// Polls `log` until it contains `text` or `timeout` passes.
inline bool WaitForLog(const std::string& log, const std::string& text,
                       std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (Slurp(log).find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

// The resident set of a live process, KiB (-1 when it cannot be read).
inline long RssKiB(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string key;
  long value = -1;
  while (in >> key) {
    if (key == "VmRSS:") {
      in >> value;
      break;
    }
    std::getline(in, key);
  }
  return value;
}

// Polls `pred` every 100 ms until it holds or `timeout` passes.
template <typename Pred>
bool Eventually(Pred pred, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return pred();
}

}  // namespace framescope::testing
