#include "proto/content_hash.h"

#include <openssl/evp.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <vector>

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

struct Sha256::Ctx {
    EVP_MD_CTX* md = nullptr;
};

Sha256::Sha256() : ctx_(std::make_unique<Ctx>()) {
    ctx_->md = EVP_MD_CTX_new();
    if (!ctx_->md || EVP_DigestInit_ex(ctx_->md, EVP_sha256(), nullptr) != 1)
        throw std::runtime_error("OpenSSL cannot start a SHA-256");
}

Sha256::~Sha256() { EVP_MD_CTX_free(ctx_->md); }

void Sha256::Update(std::string_view bytes) {
    if (EVP_DigestUpdate(ctx_->md, bytes.data(), bytes.size()) != 1)
        throw std::runtime_error("OpenSSL SHA-256 update failed");
}

Sha256Digest Sha256::Final() {
    Sha256Digest d{};
    unsigned int n = 0;
    if (EVP_DigestFinal_ex(ctx_->md, d.data(), &n) != 1 || n != d.size())
        throw std::runtime_error("OpenSSL SHA-256 final failed");
    return d;
}

Sha256Digest Sha256Of(std::string_view bytes) {
    Sha256 h;
    h.Update(bytes);
    return h.Final();
}

Sha256Digest Sha256File(const std::string& path, uint64_t* size) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path + ": cannot open");
    Sha256 h;
    std::vector<char> buf(size_t(1) << 20);
    uint64_t total = 0;
    while (in.read(buf.data(), std::streamsize(buf.size())) || in.gcount() > 0) {
        h.Update(std::string_view(buf.data(), size_t(in.gcount())));
        total += uint64_t(in.gcount());
    }
    if (in.bad()) throw std::runtime_error(path + ": cannot read");
    if (size) *size = total;
    return h.Final();
}

std::string DigestHex(const Sha256Digest& d) {
    static const char* const kDigits = "0123456789abcdef";
    std::string s;
    s.reserve(64);
    for (const uint8_t b : d) {
        s.push_back(kDigits[b >> 4]);
        s.push_back(kDigits[b & 15]);
    }
    return s;
}

bool DigestFromHex(std::string_view hex, Sha256Digest& out) {
    if (hex.size() != 64) return false;
    const auto nibble = [](char c) -> int {
        if (c >= '0' && c <= '9') return c - '0';
        if (c >= 'a' && c <= 'f') return c - 'a' + 10;
        return -1;
    };
    for (size_t i = 0; i < 32; ++i) {
        const int hi = nibble(hex[2 * i]), lo = nibble(hex[2 * i + 1]);
        if (hi < 0 || lo < 0) return false;
        out[i] = uint8_t(hi * 16 + lo);
    }
    return true;
}

}  // namespace lumenfarm
