#include "control_server.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <string_view>

namespace framescope::daemon {
namespace {

using Clock = std::chrono::steady_clock;

std::int64_t NowNs() {
  return Clock::now().time_since_epoch().count();
}

// The packaged default's directory (ControlServer::kDefaultDirectory) is made
// if missing; any other must exist: the daemon creates no directory the
// config did not name.
Status EnsureParent(const std::string& path) {
  const auto slash = path.rfind('/');
  if (slash == std::string::npos || slash == 0) return Status::Ok();
  const std::string dir = path.substr(0, slash);
  if (dir == ControlServer::kDefaultDirectory) {
    if (::mkdir(dir.c_str(), 0755) != 0 && errno != EEXIST)
      return ErrnoStatus("control.socket = \"" + path + "\": cannot create '" + dir + "'", errno);
    return Status::Ok();
  }
  struct stat st;
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
    return InvalidArgument("control.socket = \"" + path + "\": its directory '" + dir +
                           "' does not exist (it is not created: make it, or choose another)");
  return Status::Ok();
}

Result<UniqueFd> Listen(const std::string& path) {
  sockaddr_un addr{};
  if (path.empty() || path.size() >= sizeof addr.sun_path)
    return InvalidArgument("control.socket = \"" + path + "\": path empty or too long");
  FS_RETURN_IF_ERROR(EnsureParent(path));
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  UniqueFd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (!fd.valid()) return ErrnoStatus("control socket", errno);
  struct stat st;
  if (::lstat(path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode))
      return InvalidArgument("control.socket = \"" + path + "\": exists and is not a socket");
    // A socket nobody answers on is a leftover of a killed daemon.
    UniqueFd probe(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
    if (::connect(probe.get(), reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0)
      return Unavailable("control.socket = \"" + path + "\": another framescoped is listening");
    ::unlink(path.c_str());
  }
  if (::bind(fd.get(), reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0)
    return ErrnoStatus("control.socket = \"" + path + "\": bind", errno);
  // Owner and group (framescope under the packaged unit) may control it.
  if (::chmod(path.c_str(), 0660) != 0)
    return ErrnoStatus("control.socket = \"" + path + "\": chmod", errno);
  if (::listen(fd.get(), 16) != 0) return ErrnoStatus("control.socket: listen", errno);
  return fd;
}

struct Client {
  UniqueFd fd;
  std::string buffer;  // reserved once: kMaxRequestBytes, never more
  Clock::time_point last_activity{};
  bool eof = false;  // the client closed its end: serve what it sent, then close
};

bool SendAll(int fd, const std::string& data) {
  std::size_t sent = 0;
  while (sent < data.size()) {
    ssize_t n = ::send(fd, data.data() + sent, data.size() - sent, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;  // includes SO_SNDTIMEO expiring
    sent += static_cast<std::size_t>(n);
  }
  return true;
}

}  // namespace

ControlServer::ControlServer(std::string path, UniqueFd listen, bool activated, Handler handler)
    : path_(std::move(path)),
      listen_(std::move(listen)),
      wake_(::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK)),
      activated_(activated),
      handler_(std::move(handler)) {}

ControlServer::~ControlServer() {
  Stop();
  if (!activated_) ::unlink(path_.c_str());
}

Result<std::unique_ptr<ControlServer>> ControlServer::Create(const std::string& path,
                                                             Handler handler) {
  // Socket activation: systemd passed one listening Unix socket.
  if (sd_listen_fds(1) == 1 &&
      sd_is_socket_unix(SD_LISTEN_FDS_START, SOCK_STREAM, 1, nullptr, 0) > 0) {
    UniqueFd fd(SD_LISTEN_FDS_START);
    ::fcntl(fd.get(), F_SETFD, FD_CLOEXEC);
    ::fcntl(fd.get(), F_SETFL, ::fcntl(fd.get(), F_GETFL) | O_NONBLOCK);
    return std::unique_ptr<ControlServer>(
        new ControlServer("(socket activation)", std::move(fd), true, std::move(handler)));
  }
  FS_ASSIGN_OR_RETURN(auto fd, Listen(path));
  auto s = std::unique_ptr<ControlServer>(
      new ControlServer(path, std::move(fd), false, std::move(handler)));
  if (!s->wake_.valid()) return ErrnoStatus("control socket: eventfd", errno);
  return s;
}

void ControlServer::Start() {
  beat_ns_.store(NowNs(), std::memory_order_relaxed);
  thread_ = std::thread([this] { Loop(); });
}

void ControlServer::Stop() {
  // relaxed: the eventfd write below wakes the poll; the flag is re-read after it.
  stop_.store(true, std::memory_order_relaxed);
  std::uint64_t one = 1;
  if (wake_.valid()) (void)!::write(wake_.get(), &one, sizeof one);
  if (thread_.joinable()) thread_.join();
}

void ControlServer::Loop() {
  std::array<Client, kMaxClients> clients;
  for (Client& c : clients) c.buffer.reserve(ipc::kMaxRequestBytes);
  std::array<pollfd, kMaxClients + 2> fds;
  char chunk[1024];
  auto has_request = [](const Client& c) {
    return c.fd.valid() && c.buffer.find('\n') != std::string::npos;
  };
  while (!stop_.load(std::memory_order_relaxed)) {
    beat_ns_.store(NowNs(), std::memory_order_relaxed);
    std::size_t n = 0, open = 0;
    bool buffered = false;  // a complete request waits: do not sleep in poll
    fds[n++] = {wake_.get(), POLLIN, 0};
    for (const Client& c : clients) {
      open += c.fd.valid();
      buffered = buffered || has_request(c);
    }
    // All slots taken: new connections wait in the listen backlog.
    fds[n++] = {open < clients.size() ? listen_.get() : -1, POLLIN, 0};
    for (const Client& c : clients)
      fds[n++] = {c.fd.valid() && !c.eof ? c.fd.get() : -1, POLLIN, 0};
    if (::poll(fds.data(), n, buffered ? 0 : 500) < 0 && errno != EINTR) break;
    const auto now = Clock::now();
    if (fds[1].revents & POLLIN) {
      UniqueFd fd(::accept4(listen_.get(), nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK));
      if (fd.valid()) {
        timeval tv{1, 0};  // a reader that does not read: give up on it
        ::setsockopt(fd.get(), SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
        for (Client& c : clients)
          if (!c.fd.valid()) {
            c.fd = std::move(fd);
            c.buffer.clear();
            c.last_activity = now;
            c.eof = false;
            break;
          }
      }
    }
    for (std::size_t i = 0; i < clients.size(); ++i) {
      Client& c = clients[i];
      if (!c.fd.valid()) continue;
      const std::size_t room = ipc::kMaxRequestBytes - c.buffer.size();
      if (!c.eof && (fds[i + 2].revents & (POLLIN | POLLHUP | POLLERR)) && room > 0) {
        ssize_t got = ::recv(c.fd.get(), chunk, std::min(sizeof chunk, room), 0);
        if (got < 0 && errno != EAGAIN && errno != EINTR) {
          c.fd.Reset();
          continue;
        }
        if (got == 0) c.eof = true;
        if (got > 0) {
          c.buffer.append(chunk, static_cast<std::size_t>(got));  // within the reserve
          c.last_activity = now;
        }
      }
      // One request per client per turn, with a beat after each: a client
      // that sends many (a reload flood) neither starves the others nor
      // keeps the watchdog from hearing this thread (issue 21).
      const std::size_t end = c.buffer.find('\n');
      if (end == std::string::npos) {
        if (c.eof) {
          c.fd.Reset();
        } else if (c.buffer.size() + 1 >= ipc::kMaxRequestBytes) {
          refused_.fetch_add(1, std::memory_order_relaxed);
          (void)SendAll(
              c.fd.get(),
              ipc::EncodeControlError(
                  {"bad_request",
                   "request longer than " + std::to_string(ipc::kMaxRequestBytes - 1) + " bytes"}));
          c.fd.Reset();
        } else if (now - c.last_activity > kIdleTimeout) {
          c.fd.Reset();
        }
        continue;
      }
      ipc::ControlRequest req;
      ipc::ControlError err;
      std::string answer;
      if (!ipc::ParseControlRequest(std::string_view(c.buffer).substr(0, end), req, err)) {
        refused_.fetch_add(1, std::memory_order_relaxed);
        answer = ipc::EncodeControlError(err);
      } else {
        Reply r = handler_(req);
        served_.fetch_add(1, std::memory_order_relaxed);
        answer = r.ok ? ipc::EncodeControlOk(r.result) : ipc::EncodeControlError(r.error);
      }
      beat_ns_.store(NowNs(), std::memory_order_relaxed);
      c.buffer.erase(0, end + 1);
      c.last_activity = Clock::now();
      if (!SendAll(c.fd.get(), answer)) c.fd.Reset();
    }
  }
}

}  // namespace framescope::daemon
