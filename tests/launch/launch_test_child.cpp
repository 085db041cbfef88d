// A stand-in node for the launch tests. It accepts the flags every node gets from a launch
// file (--name, --namespace, --master, --param, --remap) and runs the actions given after
// them, in order:
//   --print-argv         print "arg: WORD" for argv[1..]
//   --print-env NAME     print "env NAME=VALUE" or "env NAME unset"
//   --say TEXT           print TEXT and a newline on stdout
//   --err TEXT           print TEXT and a newline on stderr
//   --partial TEXT       print TEXT without a newline on stdout
//   --long N             print a line of N 'x' on stdout
//   --touch FILE         create FILE
//   --crash-times N --state FILE
//                        count starts in FILE; abort while the count is <= N
//   --grandchild         fork a process that waits forever; print "grandchild PID"
//   --ignore-sigint      print "ignoring SIGINT" on SIGINT and keep running
//   --wait               print "ready", wait for SIGINT/SIGTERM, print "got SIGINT"/"got SIGTERM"
//   --exit CODE          exit with CODE now
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>

namespace {

volatile sig_atomic_t gStopSignal = 0;
volatile sig_atomic_t gIgnoreInt = 0;

void onSignal(int sig) {
  if (sig == SIGINT && gIgnoreInt) {
    const char msg[] = "ignoring SIGINT\n";
    [[maybe_unused]] ssize_t n = ::write(1, msg, sizeof msg - 1);
    return;
  }
  gStopSignal = sig;
}

void say(FILE* f, const std::string& s, bool newline) {
  std::fputs(s.c_str(), f);
  if (newline) std::fputc('\n', f);
  std::fflush(f);
}

}  // namespace

int main(int argc, char** argv) {
  struct sigaction sa {};
  sa.sa_handler = onSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  std::string stateFile;
  long crashTimes = -1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "launch_test_child: %s needs a value\n", a.c_str());
        std::exit(64);
      }
      return argv[++i];
    };
    if (a == "--name" || a == "--namespace" || a == "--master" || a == "--param" ||
        a == "--remap") {
      next();
    } else if (a == "--print-argv") {
      for (int j = 1; j < argc; ++j) say(stdout, std::string("arg: ") + argv[j], true);
    } else if (a == "--print-env") {
      const std::string name = next();
      const char* v = std::getenv(name.c_str());
      say(stdout, v ? "env " + name + "=" + v : "env " + name + " unset", true);
    } else if (a == "--say") {
      say(stdout, next(), true);
    } else if (a == "--err") {
      say(stderr, next(), true);
    } else if (a == "--partial") {
      say(stdout, next(), false);
    } else if (a == "--long") {
      say(stdout, std::string(std::stoul(next()), 'x'), true);
    } else if (a == "--touch") {
      std::ofstream(next()) << "up\n";
    } else if (a == "--state") {
      stateFile = next();
    } else if (a == "--crash-times") {
      crashTimes = std::stol(next());
      long count = 0;
      {
        std::ifstream in(stateFile);
        in >> count;
      }
      ++count;
      std::ofstream(stateFile) << count << "\n";
      if (count <= crashTimes) {
        say(stdout, "crash " + std::to_string(count), true);
        struct rlimit none {};
        setrlimit(RLIMIT_CORE, &none);
        std::abort();
      }
    } else if (a == "--grandchild") {
      std::fflush(stdout);
      pid_t pid = fork();
      if (pid == 0) {
        signal(SIGINT, SIG_IGN);
        signal(SIGTERM, SIG_IGN);
        for (;;) pause();
      }
      say(stdout, "grandchild " + std::to_string(pid), true);
    } else if (a == "--ignore-sigint") {
      gIgnoreInt = 1;
    } else if (a == "--wait") {
      sigset_t block, old;
      sigemptyset(&block);
      sigaddset(&block, SIGINT);
      sigaddset(&block, SIGTERM);
      sigprocmask(SIG_BLOCK, &block, &old);
      say(stdout, "ready", true);
      while (!gStopSignal) sigsuspend(&old);
      say(stdout, gStopSignal == SIGINT ? "got SIGINT" : "got SIGTERM", true);
      return 0;
    } else if (a == "--exit") {
      return std::atoi(next().c_str());
    } else {
      std::fprintf(stderr, "launch_test_child: unknown argument '%s'\n", a.c_str());
      return 64;
    }
  }
  return 0;
}
