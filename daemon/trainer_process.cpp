#include "trainer_process.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace framescope::daemon {
namespace {

constexpr std::size_t kMaxLine = 4096;

// In the child, between fork and exec: async-signal-safe calls only (the
// daemon has other threads, whose locks the child may have copied held).
[[noreturn]] void ExecChild(char* const* argv, int out_fd, pid_t parent, int nice) {
  // A daemon killed with -9 takes its trainer with it (SIGTERM: it
  // checkpoints first), so the restarted daemon's trainer never races an
  // orphan on the same directory. The "parent" is the forking thread: the
  // learning thread, which lives as long as the trainer it owns.
  ::prctl(PR_SET_PDEATHSIG, SIGTERM);
  if (::getppid() != parent) ::_exit(75);  // it died before prctl
  sigset_t none;
  sigemptyset(&none);
  ::sigprocmask(SIG_SETMASK, &none, nullptr);
  for (int sig : {SIGTERM, SIGINT, SIGHUP, SIGPIPE}) ::signal(sig, SIG_DFL);
  ::setpriority(PRIO_PROCESS, 0, nice);
  constexpr int kIoprioWhoProcess = 1, kIoprioClassIdle = 3, kIoprioClassShift = 13;
  ::syscall(SYS_ioprio_set, kIoprioWhoProcess, 0, kIoprioClassIdle << kIoprioClassShift);
  if (::dup2(out_fd, STDOUT_FILENO) < 0) ::_exit(127);
  const int devnull = ::open("/dev/null", O_RDONLY);
  if (devnull >= 0) ::dup2(devnull, STDIN_FILENO);
  ::close_range(3, ~0U, 0);
  ::execv(argv[0], argv);
  ::_exit(127);
}

}  // namespace

Result<std::unique_ptr<TrainerProcess>> TrainerProcess::Spawn(const std::vector<std::string>& argv,
                                                              int nice) {
  if (argv.empty() || argv[0].empty() || argv[0][0] != '/')
    return InvalidArgument("trainer: the command must be an absolute path");
  if (::access(argv[0].c_str(), X_OK) != 0)
    return NotFound("trainer '" + argv[0] + "' is not executable: " + std::strerror(errno) +
                    " (learning.trainer)");
  // Everything the child needs is built before fork: it must not allocate.
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) return ErrnoStatus("trainer: pipe", errno);
  UniqueFd read_end(fds[0]), write_end(fds[1]);
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) return ErrnoStatus("trainer: fork", errno);
  if (pid == 0) ExecChild(args.data(), write_end.get(), parent, nice);
  write_end.Reset();
  ::fcntl(read_end.get(), F_SETFL, ::fcntl(read_end.get(), F_GETFL) | O_NONBLOCK);
  return std::unique_ptr<TrainerProcess>(new TrainerProcess(pid, std::move(read_end)));
}

TrainerProcess::~TrainerProcess() {
  if (exit_) return;
  ::kill(pid_, SIGKILL);
  int status = 0;
  while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
  }
}

void TrainerProcess::ReadLines(std::vector<std::string>& out) {
  char buf[4096];
  while (out_.valid()) {
    const ssize_t n = ::read(out_.get(), buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      if (n == 0) out_.Reset();  // the child closed its stdout
      break;
    }
    for (ssize_t i = 0; i < n; ++i) {
      if (buf[i] == '\n') {
        out.push_back(std::move(partial_));
        partial_.clear();
      } else if (partial_.size() < kMaxLine) {
        partial_ += buf[i];
      }
    }
  }
}

void TrainerProcess::Terminate() {
  if (!exit_) ::kill(pid_, SIGTERM);
}

std::optional<int> TrainerProcess::Poll() {
  if (exit_) return exit_;
  int status = 0;
  const pid_t r = ::waitpid(pid_, &status, WNOHANG);
  if (r != pid_) return std::nullopt;
  exit_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return exit_;
}

}  // namespace framescope::daemon
