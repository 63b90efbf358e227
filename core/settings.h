// What a render job asks of an integrator: the algorithm and its parameters. Plain values
// without the renderer behind them, so that the wire protocol and the report can carry
// them without linking Embree.
#pragma once

#include <cstdint>
#include <string>

namespace lumenfarm {

// The user-facing algorithms, plus the pure modes of the VCM integrator that exist for
// testing: light tracing (lt) and bidirectional photon mapping (bpm, merging only).
enum class Algorithm { kPT, kBPT, kVCM, kLT, kBPM };
Algorithm ParseAlgorithm(const std::string& name);  // throws std::invalid_argument
const char* AlgorithmName(Algorithm a);

struct RenderSettings {
    Algorithm algorithm = Algorithm::kPT;
    int width = 0, height = 0;  // 0: the scene camera's resolution
    uint64_t seed = 0;
    int max_depth = 64;  // maximum number of path segments (1: emitters seen directly)
    int rr_depth = 5;    // Russian roulette from this many segments on
    int tile_size = 16;
    // Vertex merging (VCM, BPM): the radius of iteration i (1-based) is
    // r_i = radius * scene_radius * i^((alpha - 1) / 2), scene_radius being half the
    // diagonal of the scene's bounds.
    float radius = 0.003f;
    float alpha = 0.75f;
};

// Validates settings against the scene (throws std::invalid_argument with a reason).
void ValidateSettings(const RenderSettings& settings);

}  // namespace lumenfarm
