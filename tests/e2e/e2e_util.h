// What the end-to-end tests share: a temporary folder per test process, running the
// lumenfarm binary, child processes that are always reaped, and image comparisons.
#pragma once

#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "core/image_io.h"

namespace lumenfarm::test {

namespace fs = std::filesystem;

inline std::string Tmp(const std::string& name) {
    const fs::path dir =
        fs::temp_directory_path() / ("lf_farm_" + std::to_string(getpid()));
    fs::create_directories(dir);
    return (dir / name).string();
}

inline int Run(const std::string& args, const std::string& log) {
    const std::string cmd =
        std::string(LUMENFARM_BIN) + " " + args + " > " + log + " 2>&1";
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

inline std::string Slurp(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// A child process of the lumenfarm binary, killed if still running at the end. `env`:
// variables set in the child (an empty value unsets one).
class Proc {
  public:
    Proc(std::vector<std::string> args, const std::string& log,
         const std::vector<std::pair<std::string, std::string>>& env = {}) {
        args.insert(args.begin(), LUMENFARM_BIN);
        pid_ = fork();
        REQUIRE(pid_ >= 0);
        if (pid_ == 0) {
            const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
            dup2(fd, 1);
            dup2(fd, 2);
            for (const auto& [k, v] : env) {
                if (v.empty())
                    unsetenv(k.c_str());
                else
                    setenv(k.c_str(), v.c_str(), 1);
            }
            std::vector<char*> argv;
            for (auto& a : args) argv.push_back(a.data());
            argv.push_back(nullptr);
            execv(LUMENFARM_BIN, argv.data());
            _exit(127);
        }
    }
    ~Proc() {
        if (pid_ > 0 && !exited_) {
            kill(pid_, SIGCONT);
            kill(pid_, SIGKILL);
            waitpid(pid_, nullptr, 0);
        }
    }
    pid_t pid() const { return pid_; }
    void Signal(int sig) {
        if (!exited_) kill(pid_, sig);  // a reaped pid may be another process now
    }
    // Waits up to `seconds`; the exit code, or -1 on timeout or a signal. Once it has
    // exited, at once (a farm's destructor waits again for a coordinator a test has
    // reaped).
    int Wait(double seconds) {
        if (exited_) return code_;
        int status = 0;
        for (double t = 0; t < seconds; t += 0.02) {
            if (waitpid(pid_, &status, WNOHANG) == pid_) {
                exited_ = true;
                code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
                return code_;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
        return -1;
    }

  private:
    pid_t pid_ = -1;
    bool exited_ = false;
    int code_ = -1;
};

inline double MaxRelDiff(const ImageRGB& a, const ImageRGB& b) {
    REQUIRE(a.rgb.size() == b.rgb.size());
    double worst = 0;
    for (size_t i = 0; i < a.rgb.size(); ++i) {
        const double x = a.rgb[i], y = b.rgb[i];
        const double scale = std::max({std::fabs(x), std::fabs(y), 1e-30});
        worst = std::max(worst, std::fabs(x - y) / scale);
    }
    return worst;
}

inline std::vector<int> Cores() {
    cpu_set_t set;
    CPU_ZERO(&set);
    sched_getaffinity(0, sizeof(set), &set);
    std::vector<int> out;
    for (int c = 0; c < CPU_SETSIZE; ++c)
        if (CPU_ISSET(c, &set)) out.push_back(c);
    return out;
}

}  // namespace lumenfarm::test
