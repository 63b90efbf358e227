// What the loader tests share: a scratch folder for the files a test writes, removed at
// the end, and the message of the SceneError a load throws.
#pragma once

#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>

#include "util/file_access.h"

namespace lumenfarm::test {

struct TempDir {
    std::filesystem::path path;
    explicit TempDir(const std::string& prefix = "lumenfarm_test") {
        static int counter = 0;
        path =
            std::filesystem::temp_directory_path() /
            (prefix + "_" + std::to_string(::getpid()) + "_" + std::to_string(++counter));
        std::filesystem::remove_all(path);
        std::filesystem::create_directories(path);
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    // Writes `bytes` to the file `name` in the folder; returns its path.
    std::string Write(const std::string& name, const std::string& bytes) const {
        std::ofstream(path / name, std::ios::binary) << bytes;
        return (path / name).string();
    }
    std::string operator/(const std::string& name) const {
        return (path / name).string();
    }
};

// The message of the SceneError that `f` throws (fails the test if none, or another
// type).
template <class F>
std::string ErrorOf(F&& f) {
    try {
        f();
    } catch (const SceneError& e) {
        return e.what();
    }
    FAIL("no SceneError");
    return "";
}

}  // namespace lumenfarm::test
