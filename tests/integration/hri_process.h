// Runs the real `hri` binary as a child process for integration tests: `hri serve` on an
// ephemeral port (the port is read from its "listening on http(s)://" line), and one-shot
// commands (`hri verify`, `hri export`) with their output and exit code.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace hri::test {

inline std::string hri_binary() { return HRI_BINARY; }

struct CommandResult {
  int exit_code = -1;  // -1: killed by a signal
  std::string out;     // stdout and stderr, interleaved
  // The last non-empty line of the output.
  std::string last_line() const {
    size_t end = out.find_last_not_of('\n');
    if (end == std::string::npos) return "";
    size_t start = out.rfind('\n', end);
    return out.substr(start == std::string::npos ? 0 : start + 1,
                      end - (start == std::string::npos ? 0 : start + 1) + 1);
  }
};

namespace detail {
// Runs `wrapper... hri args...` (the wrapper, e.g. prlimit, may be empty).
inline pid_t spawn(const std::vector<std::string>& args, int out_fd,
                   const std::vector<std::string>& wrapper = {}) {
  std::vector<char*> argv;
  std::vector<std::string> copy = wrapper;
  copy.push_back(hri_binary());
  copy.insert(copy.end(), args.begin(), args.end());
  std::string bin = copy.front();
  for (auto& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    dup2(out_fd, STDOUT_FILENO);
    dup2(out_fd, STDERR_FILENO);
    execv(bin.c_str(), argv.data());
    _exit(127);
  }
  return pid;
}

// Reads what is available within `timeout`; false on EOF.
inline bool read_some(int fd, std::string* out, std::chrono::milliseconds timeout) {
  pollfd p{fd, POLLIN, 0};
  if (poll(&p, 1, static_cast<int>(timeout.count())) <= 0) return true;
  char buf[4096];
  ssize_t n = read(fd, buf, sizeof buf);
  if (n <= 0) return false;
  out->append(buf, static_cast<size_t>(n));
  return true;
}
}  // namespace detail

// Runs `hri ARGS...` to completion (bounded by `timeout`, then killed).
inline CommandResult run_hri(const std::vector<std::string>& args,
                             std::chrono::milliseconds timeout = std::chrono::seconds(120)) {
  int fds[2];
  if (pipe(fds) != 0) throw std::runtime_error("pipe failed");
  pid_t pid = detail::spawn(args, fds[1]);
  close(fds[1]);
  CommandResult r;
  auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline &&
         detail::read_some(fds[0], &r.out, std::chrono::milliseconds(100))) {
  }
  close(fds[0]);
  int status = 0;
  if (std::chrono::steady_clock::now() >= deadline) kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// `hri serve --port 0 ARGS...` in the background.
class HriServer {
 public:
  // `wrapper` runs before the binary, e.g. {"/usr/bin/prlimit", "--fsize=N", "--"}.
  explicit HriServer(std::vector<std::string> args, std::vector<std::string> wrapper = {}) {
    std::vector<std::string> full = {"serve", "--port", "0"};
    // Perception off unless the test names a source: the default (auto) would play the demo.
    if (std::find(args.begin(), args.end(), "--source") == args.end())
      full.insert(full.end(), {"--source", "none"});
    // Access control off unless the test asks for it (README "Access"; a deployment's default
    // is on): the tests that exercise tokens pass "--auth", "on".
    if (std::find(args.begin(), args.end(), "--auth") == args.end())
      full.insert(full.end(), {"--auth", "off"});
    full.insert(full.end(), args.begin(), args.end());
    if (pipe(fds_) != 0) throw std::runtime_error("pipe failed");
    pid_ = detail::spawn(full, fds_[1], wrapper);
    close(fds_[1]);
    auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    const std::string marker = "listening on http";  // http:// or https://
    while (std::chrono::steady_clock::now() < deadline) {
      if (!detail::read_some(fds_[0], &out_, std::chrono::milliseconds(100))) break;
      auto at = out_.find(marker);
      if (at != std::string::npos && out_.find('\n', at) != std::string::npos) {
        auto colon = out_.find(':', out_.find("://", at) + 3);
        port_ = static_cast<std::uint16_t>(std::stoi(out_.substr(colon + 1)));
        return;
      }
    }
    stop_with(SIGKILL);
    throw std::runtime_error("hri serve did not start; it said:\n" + out_);
  }
  ~HriServer() {
    if (pid_ > 0) stop_with(SIGKILL);
  }
  HriServer(const HriServer&) = delete;
  HriServer& operator=(const HriServer&) = delete;

  std::uint16_t port() const { return port_; }
  pid_t pid() const { return pid_; }

  // Sends `sig` and waits for the exit; returns the exit code (-1 when killed by the signal).
  int stop_with(int sig, std::chrono::milliseconds timeout = std::chrono::seconds(30)) {
    if (pid_ <= 0) return exit_code_;
    kill(pid_, sig);
    auto deadline = std::chrono::steady_clock::now() + timeout;
    int status = 0;
    for (;;) {
      detail::read_some(fds_[0], &out_, std::chrono::milliseconds(20));
      pid_t w = waitpid(pid_, &status, WNOHANG);
      if (w == pid_) break;
      if (std::chrono::steady_clock::now() > deadline) {
        kill(pid_, SIGKILL);
        waitpid(pid_, &status, 0);
        break;
      }
    }
    while (detail::read_some(fds_[0], &out_, std::chrono::milliseconds(10))) {
    }
    close(fds_[0]);
    pid_ = -1;
    exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return exit_code_;
  }
  const std::string& output() const { return out_; }

 private:
  pid_t pid_ = -1;
  int fds_[2] = {-1, -1};
  std::uint16_t port_ = 0;
  int exit_code_ = -1;
  std::string out_;
};

}  // namespace hri::test
