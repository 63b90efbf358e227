// The scene's content hash: FNV-1a 64 (offset basis 14695981039346656037, prime
// 1099511628211) over the scene file's bytes, exactly as stored. The coordinator hashes
// the file it was given; a worker hashes the file it loads and refuses the job if they
// differ. It covers the scene JSON only, not the meshes it names (PROTOCOL.md).
#pragma once

#include <cstdint>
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

}  // namespace lumenfarm
