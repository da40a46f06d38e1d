#pragma once
// What the tests of the study tools share (tests/study_tools_test.cpp, eval/compare/tests,
// eval/mission/tests): run a tool through the shell and read what it wrote, and kill a tool with
// SIGKILL mid-study, once its journal holds some whole lines. POSIX only.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <thread>

namespace safeland::study::testing {

/// The whole file as text ("" when it cannot be read).
inline std::string slurp(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

/// The exit code of `shell_command` run by /bin/sh, -1 when it did not exit (a signal).
inline int shellExitCode(const std::string& shell_command) {
  const int status = std::system(shell_command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// Whole lines of a file (0 when it does not exist).
inline std::size_t lineCount(const std::filesystem::path& path) {
  std::ifstream in(path);
  return static_cast<std::size_t>(std::count(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>(), '\n'));
}

/// Run `shell_command` (end it in `exec tool ...` so that the kill reaches the tool), and kill it
/// (SIGKILL) once `journal` holds `lines` whole lines; false when it ended first.
inline bool runAndKill(const std::string& shell_command, const std::filesystem::path& journal, std::size_t lines) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", shell_command.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  int status = 0;
  for (;;) {
    if (::waitpid(pid, &status, WNOHANG) == pid) return false;
    if (lineCount(journal) >= lines) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  return WIFSIGNALED(status);
}

}  // namespace safeland::study::testing
