// Helpers shared by the test tiers: temp dirs, child processes, skips.
#pragma once
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <gyrod/client.h>

namespace gyrod::test {

// A test that needs something absent: report SKIPPED with the reason and exit
// 77, which CTest records as skipped (SKIP_RETURN_CODE), never as a pass.
[[noreturn]] inline void skip(const std::string& reason) {
    std::printf("SKIPPED: %s\n", reason.c_str());
    std::fflush(stdout);
    std::_Exit(77);
}

inline bool sanitized() {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
    return true;
#else
    return false;
#endif
}

// The argv that runs `command` (VAR=value words first, as /usr/bin/env takes
// them) with `library` (a test shim, libfaketime) preloaded. ASan wants its
// runtime first in the link order and refuses to start otherwise; the shims
// only wrap libc calls, which ASan intercepts behind them, so that check is
// turned off. TSan has no such switch: there the test is skipped.
inline std::vector<std::string> preloaded(const std::string& library, const std::vector<std::string>& command) {
#if defined(__SANITIZE_THREAD__)
    skip("a preloaded library cannot come before the TSan runtime");
#endif
    std::vector<std::string> argv = {"/usr/bin/env", "LD_PRELOAD=" + library};
#if defined(__SANITIZE_ADDRESS__)
    const char* options = std::getenv("ASAN_OPTIONS");
    argv.push_back(std::string("ASAN_OPTIONS=") + (options && *options ? std::string(options) + ":" : "") +
                   "verify_asan_link_order=0");
#endif
    argv.insert(argv.end(), command.begin(), command.end());
    return argv;
}

// A statistical sweep (hundreds of sim boots, fixed seeds) computes the same
// figures in every build on this machine: no -ffast-math, no FMA contraction.
// Its gates are judged in the release build, which runs it whole. A sanitizer
// looks for memory errors, races and undefined behaviour, which a tenth of
// the boots shows as well, so a sanitized build runs that tenth, unjudged.
inline int sweep_size(int n) { return sanitized() ? std::max(2, n / 10) : n; }
inline bool judges_sweep() {
    if (sanitized()) std::printf("(a sanitized build: a tenth of the sweep, its gates judged in the release build)\n");
    return !sanitized();
}

class TempDir {
public:
    TempDir() {
        char tmpl[] = "/tmp/gyrod-test-XXXXXX";
        path_ = ::mkdtemp(tmpl);
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(path_, ec);
    }
    const std::string& path() const { return path_; }
    std::string operator/(const std::string& name) const { return path_ + "/" + name; }

private:
    std::string path_;
};

// A child process, killed (SIGTERM, then SIGKILL) when it goes out of scope.
class Process {
public:
    Process(const std::vector<std::string>& argv, const std::string& log_path) {
        pid_ = ::fork();
        if (pid_ == 0) {
            FILE* f = std::fopen(log_path.c_str(), "w");
            if (f) {
                ::dup2(fileno(f), 1);
                ::dup2(fileno(f), 2);
            }
            std::vector<char*> args;
            for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
            args.push_back(nullptr);
            ::execv(args[0], args.data());
            std::_Exit(127);
        }
    }
    ~Process() { stop(); }
    pid_t pid() const { return pid_; }
    // SIGTERM and wait; returns the exit status (or -1).
    int stop(int sig = SIGTERM) {
        if (pid_ <= 0) return exit_code_;
        ::kill(pid_, sig);
        for (int i = 0; i < 100; ++i) {
            int st = 0;
            if (::waitpid(pid_, &st, WNOHANG) == pid_) {
                pid_ = -1;
                exit_code_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
                return exit_code_;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
        }
        ::kill(pid_, SIGKILL);
        int st = 0;
        ::waitpid(pid_, &st, 0);
        pid_ = -1;
        exit_code_ = 128 + SIGKILL;
        return exit_code_;
    }
    bool running() {
        if (pid_ <= 0) return false;
        int st = 0;
        if (::waitpid(pid_, &st, WNOHANG) == pid_) {
            pid_ = -1;
            exit_code_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
            return false;
        }
        return true;
    }

private:
    pid_t pid_ = -1;
    int exit_code_ = -1;
};

// Connects, retrying while the daemon starts (on an emulated board under
// load that can take many seconds; a daemon up at once costs nothing).
inline client::Result<client::Connection> connect_when_up(const std::string& socket, double timeout_s = 60.0) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    for (;;) {
        auto c = client::Connection::connect(socket);
        if (c.ok()) return c;
        if (std::chrono::steady_clock::now() > until) return c.error();
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
}

inline std::string read_file(const std::string& path) {
    FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return {};
    std::string s;
    char buf[4096];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) s.append(buf, n);
    std::fclose(f);
    return s;
}

// Where ../shared/data lives: $GYROD_DATA_DIR, else beside the checkout.
inline std::string shared_data_dir() {
    if (const char* env = std::getenv("GYROD_DATA_DIR")) return env;
    return GYROD_DEFAULT_DATA_DIR;
}

}  // namespace gyrod::test
