#pragma once
// Runs transport_peer (or any program) as a child process with its stdout on a pipe, so a test can
// wait for its "ready" line instead of sleeping.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "ciid/transport/participant.hpp"

extern char** environ;

namespace ciid::test {

class PeerProcess {
 public:
  // merge_stderr: the child's stderr goes to the same pipe (to check its error messages).
  explicit PeerProcess(std::vector<std::string> args, bool merge_stderr = false) {
    int fds[2];
    if (pipe(fds) != 0) throw std::runtime_error("pipe failed");
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
    if (merge_stderr) posix_spawn_file_actions_adddup2(&actions, fds[1], STDERR_FILENO);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int rc = posix_spawn(&pid_, argv[0], &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    close(fds[1]);
    out_ = fds[0];
    if (rc != 0) throw std::runtime_error("posix_spawn " + args[0] + " failed");
  }
  // SIGTERM first, SIGKILL only if the child has not exited 10 s later. A peer killed with SIGKILL
  // leaves its Fast DDS shared-memory ports behind, and deleting this process's participant within
  // about a second of that death crashed in SharedMemTransport::delete_input_channel (Fast DDS 2.9:
  // 4 of 60 runs here, 0 of 60 with a clean exit or with 3 s between the kill and the teardown).
  ~PeerProcess() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      if (!wait_for_exit(std::chrono::seconds(10))) {
        kill(pid_, SIGKILL);
        waitpid(pid_, nullptr, 0);
      }
    }
    if (out_ >= 0) close(out_);
  }
  PeerProcess(const PeerProcess&) = delete;
  PeerProcess& operator=(const PeerProcess&) = delete;

  pid_t pid() const { return pid_; }

  // Next line of the child's stdout (without '\n'), or nullopt on timeout / end of file.
  std::optional<std::string> read_line(std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      if (auto pos = buffer_.find('\n'); pos != std::string::npos) {
        std::string line = buffer_.substr(0, pos);
        buffer_.erase(0, pos + 1);
        return line;
      }
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now());
      if (left.count() <= 0) return std::nullopt;
      pollfd p{out_, POLLIN, 0};
      if (poll(&p, 1, static_cast<int>(left.count())) <= 0) continue;
      char chunk[256];
      const ssize_t n = read(out_, chunk, sizeof chunk);
      if (n <= 0) return std::nullopt;
      buffer_.append(chunk, static_cast<std::size_t>(n));
    }
  }
  // Reads lines until one starts with prefix; returns it, or nullopt on timeout.
  std::optional<std::string> wait_for_line(const std::string& prefix, std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      auto line = read_line(
          std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now()));
      if (!line) return std::nullopt;
      if (line->rfind(prefix, 0) == 0) return line;
    }
    return std::nullopt;
  }

  void signal(int sig) { kill(pid_, sig); }
  // Everything the child writes until it closes its output (or timeout).
  std::string read_all(std::chrono::milliseconds timeout) {
    std::string all;
    while (auto line = read_line(timeout)) all += *line + "\n";
    all += buffer_;
    buffer_.clear();
    return all;
  }
  // Waits up to timeout for the child to exit; its exit status (or -signal), nullopt if it did not.
  std::optional<int> wait_for_exit(std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
      }
      if (std::chrono::steady_clock::now() >= end) return std::nullopt;
      usleep(5000);
    }
  }
  // Waits for the child to exit; returns its exit status (or -signal).
  int wait() {
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
  }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  std::string buffer_;
};

// A DDS domain and topic namespace for this test process: concurrent ctest processes (each runs
// one test case) then never see each other's traffic.
inline std::uint32_t test_domain() { return 20 + static_cast<std::uint32_t>(getpid()) % 200; }
inline std::string test_namespace() { return "t" + std::to_string(getpid()); }
// Participant options on this process's domain and namespace, named `name` in discovery.
inline ciid::transport::ParticipantOptions test_participant(const char* name) {
  ciid::transport::ParticipantOptions o;
  o.domain = test_domain();
  o.ns = test_namespace();
  o.name = name;
  return o;
}

}  // namespace ciid::test
