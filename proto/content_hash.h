// Content hashes.
//
// The scene's FNV-1a 64 (offset basis 14695981039346656037, prime 1099511628211) over the
// scene file's bytes, exactly as stored: the coordinator hashes the file it was given; a
// worker hashes the file it loads and refuses the job if they differ.
//
// SHA-256 (FIPS 180-4) of every file a job reads, the scene and each mesh, texture and
// environment map it names: the job's manifest (proto/asset_manifest.h), by which a
// worker finds, fetches and verifies its files (PROTOCOL.md, "Assets"). It is OpenSSL's
// (libcrypto, Debian's libssl-dev): a collision-resistant hash is what content
// addressing needs, and a well-kept library's, with its SHA-NI/AVX2 code, is both
// trustworthy and fast (tests/proto checks it against the FIPS 180-4 test vectors).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

namespace lumenfarm {

constexpr uint64_t kFnv1aBasis = 14695981039346656037ull;
// The hash of `bytes`; given the hash `h` of what came before, the hash of the whole, so
// a long input can be hashed piece by piece.
uint64_t Fnv1a64(std::string_view bytes, uint64_t h = kFnv1aBasis);
// Reads `path` and hashes it; throws std::runtime_error naming the file if it cannot be
// read.
uint64_t HashFile(const std::string& path);
std::string HashHex(uint64_t hash);

// A SHA-256 digest: 32 bytes.
using Sha256Digest = std::array<uint8_t, 32>;

// SHA-256 piece by piece: Update any number of times, then Final once.
class Sha256 {
  public:
    Sha256();
    ~Sha256();
    Sha256(const Sha256&) = delete;
    Sha256& operator=(const Sha256&) = delete;
    void Update(std::string_view bytes);
    Sha256Digest Final();

  private:
    struct Ctx;
    std::unique_ptr<Ctx> ctx_;
};

Sha256Digest Sha256Of(std::string_view bytes);
// Streams `path` through SHA-256 (1 MiB at a time); throws std::runtime_error naming the
// file if it cannot be read. `size`, if given, receives the bytes read.
Sha256Digest Sha256File(const std::string& path, uint64_t* size = nullptr);
std::string DigestHex(const Sha256Digest& d);  // 64 lowercase hex digits
// The digest of 64 hex digits; false if `hex` is not one.
bool DigestFromHex(std::string_view hex, Sha256Digest& out);

}  // namespace lumenfarm
