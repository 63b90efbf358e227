// Running the real `lumenfarm` binary from the end-to-end tests.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace lumenfarm::test {

struct Result {
    int code;  // the exit status; 124 when `timeout_s` ran out
    std::string output;
};

// Runs `lumenfarm ARGS` (through the shell) with stdout and stderr captured, killed after
// `timeout_s` seconds.
inline Result Run(const std::string& args, int timeout_s = 300) {
    namespace fs = std::filesystem;
    const fs::path log =
        fs::temp_directory_path() / ("lf_cli_" + std::to_string(getpid()) + ".log");
    const std::string cmd = "timeout " + std::to_string(timeout_s) + " " +
                            std::string(LUMENFARM_BIN) + " " + args + " > " +
                            log.string() + " 2>&1";
    const int status = std::system(cmd.c_str());
    std::ifstream in(log);
    std::stringstream ss;
    ss << in.rdbuf();
    fs::remove(log);
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ss.str()};
}

inline bool Has(const std::string& text, const std::string& part) {
    return text.find(part) != std::string::npos;
}

inline std::string ReadText(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

inline std::string Tmp(const std::string& name) {
    return (std::filesystem::temp_directory_path() / name).string();
}

inline const std::string kMixed = std::string(LUMENFARM_TEST_SCENES) + "/mixed.json";

}  // namespace lumenfarm::test
