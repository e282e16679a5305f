#include "train/process_launch.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>

#include "core/error.h"

extern char** environ;

namespace sw {

int free_tcp_port() {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  SW_CHECK(fd >= 0, "socket() failed: ", std::strerror(errno));
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    ::close(fd);
    SW_THROW(Error, "bind() failed: ", std::strerror(errno));
  }
  socklen_t len = sizeof(addr);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  ::close(fd);
  return ntohs(addr.sin_port);
}

std::string self_executable() { return std::filesystem::read_symlink("/proc/self/exe").string(); }

int launch_processes(const std::vector<std::string>& argv, int nproc, int master_port,
                     const std::map<std::string, std::string>& extra_env) {
  SW_CHECK(!argv.empty(), "launch: empty command");
  SW_CHECK(nproc >= 1, "launch: --nproc must be at least 1, got ", nproc);
  std::vector<pid_t> pids;
  for (int r = 0; r < nproc; ++r) {
    std::map<std::string, std::string> env;
    for (char** e = environ; *e; ++e) {
      std::string kv(*e);
      auto eq = kv.find('=');
      if (eq != std::string::npos) env[kv.substr(0, eq)] = kv.substr(eq + 1);
    }
    env["RANK"] = std::to_string(r);
    env["LOCAL_RANK"] = std::to_string(r);
    env["WORLD_SIZE"] = std::to_string(nproc);
    env["LOCAL_WORLD_SIZE"] = std::to_string(nproc);
    if (!env.count("MASTER_ADDR")) env["MASTER_ADDR"] = "127.0.0.1";
    env["MASTER_PORT"] = std::to_string(master_port);
    for (const auto& [k, v] : extra_env) env[k] = v;
    std::vector<std::string> env_strings;
    for (const auto& [k, v] : env) env_strings.push_back(k + "=" + v);
    std::vector<char*> envp, args;
    for (auto& s : env_strings) envp.push_back(s.data());
    envp.push_back(nullptr);
    std::vector<std::string> argv_copy = argv;
    for (auto& s : argv_copy) args.push_back(s.data());
    args.push_back(nullptr);
    pid_t pid = 0;
    int rc = posix_spawn(&pid, args[0], nullptr, nullptr, args.data(), envp.data());
    if (rc != 0) {
      for (pid_t p : pids) ::kill(p, SIGTERM);
      SW_THROW(Error, "launch: cannot start ", argv[0], ": ", std::strerror(rc));
    }
    pids.push_back(pid);
  }
  int first_failure = 0;
  size_t remaining = pids.size();
  while (remaining > 0) {
    int status = 0;
    pid_t done = ::waitpid(-1, &status, 0);
    if (done < 0) break;
    bool ours = false;
    for (pid_t p : pids) ours = ours || p == done;
    if (!ours) continue;
    --remaining;
    int code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
    if (code != 0 && first_failure == 0) {
      first_failure = code;
      for (pid_t p : pids)
        if (p != done) ::kill(p, SIGTERM);
    }
  }
  return first_failure;
}

}  // namespace sw
