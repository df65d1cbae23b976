#pragma once
// Child processes for the integration tests: spawn with arguments and extra environment, output to
// a log file, wait with a timeout (killed past it), signal, read the log.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace ciid::test {

struct Process {
  pid_t pid = -1;
  std::string log;
  int status = -1;  // exit code once waited for; 128 + signal when killed by one
};

inline Process spawn(const std::string& exe, const std::vector<std::string>& args,
                     const std::vector<std::pair<std::string, std::string>>& env, const std::string& log) {
  Process p;
  p.log = log;
  // Everything the child needs is built before fork (only async-signal-safe calls after it).
  std::vector<std::string> env_strings;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string kv = *e;
    const std::string key = kv.substr(0, kv.find('='));
    bool replaced = key == "NOTIFY_SOCKET";
    for (const auto& [k, v] : env) replaced = replaced || k == key;
    if (!replaced) env_strings.push_back(kv);
  }
  for (const auto& [k, v] : env) env_strings.push_back(k + "=" + v);
  std::vector<char*> envp;
  for (auto& e : env_strings) envp.push_back(e.data());
  envp.push_back(nullptr);
  std::vector<std::string> argv_strings{exe};
  argv_strings.insert(argv_strings.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_strings) argv.push_back(a.data());
  argv.push_back(nullptr);
  const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  p.pid = fork();
  if (p.pid == 0) {
    if (fd >= 0) {
      dup2(fd, 1);
      dup2(fd, 2);
    }
    execve(exe.c_str(), argv.data(), envp.data());
    _exit(127);
  }
  if (fd >= 0) close(fd);
  return p;
}

// Exit code, or -1 after killing the process when it did not end in time.
inline int wait_exit(Process& p, std::chrono::milliseconds timeout) {
  if (p.pid <= 0) return p.status;
  const auto end = std::chrono::steady_clock::now() + timeout;
  int status = 0;
  while (std::chrono::steady_clock::now() < end) {
    if (waitpid(p.pid, &status, WNOHANG) == p.pid) {
      p.pid = -1;
      p.status = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      return p.status;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(p.pid, SIGKILL);
  waitpid(p.pid, &status, 0);
  p.pid = -1;
  p.status = -1;
  return -1;
}

inline void terminate(Process& p) {
  if (p.pid > 0) kill(p.pid, SIGTERM);
}

inline std::string read_file(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

}  // namespace ciid::test
