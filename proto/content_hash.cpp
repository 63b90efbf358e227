#include "proto/content_hash.h"

#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace lumenfarm {

uint64_t Fnv1a64(std::string_view bytes, uint64_t h) {
    for (const char c : bytes) {
        h ^= uint64_t(static_cast<unsigned char>(c));
        h *= 1099511628211ull;
    }
    return h;
}

uint64_t HashFile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path + ": cannot open the scene file");
    std::ostringstream ss;
    ss << in.rdbuf();
    if (in.bad()) throw std::runtime_error(path + ": cannot read the scene file");
    return Fnv1a64(ss.str());
}

std::string HashHex(uint64_t hash) {
    char buf[17];
    std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(hash));
    return buf;
}

}  // namespace lumenfarm
