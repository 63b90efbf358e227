#include "core/settings.h"

#include <stdexcept>

namespace lumenfarm {

Algorithm ParseAlgorithm(const std::string& name) {
    if (name == "pt") return Algorithm::kPT;
    if (name == "bpt") return Algorithm::kBPT;
    if (name == "vcm") return Algorithm::kVCM;
    if (name == "lt") return Algorithm::kLT;
    if (name == "bpm") return Algorithm::kBPM;
    throw std::invalid_argument("unknown algorithm '" + name +
                                "' (expected pt, bpt or vcm; lt and bpm for testing)");
}

const char* AlgorithmName(Algorithm a) {
    switch (a) {
        case Algorithm::kPT:
            return "pt";
        case Algorithm::kBPT:
            return "bpt";
        case Algorithm::kVCM:
            return "vcm";
        case Algorithm::kLT:
            return "lt";
        case Algorithm::kBPM:
            return "bpm";
    }
    return "?";
}

void ValidateSettings(const RenderSettings& s) {
    if (s.width < 0 || s.height < 0 || s.width > (1 << 15) || s.height > (1 << 15))
        throw std::invalid_argument(
            "resolution must be between 1 and 32768 pixels per side");
    if (s.max_depth < 1 || s.max_depth > 65535)
        throw std::invalid_argument("--max-depth must be between 1 and 65535 segments");
    if (s.rr_depth < 1)
        throw std::invalid_argument("Russian roulette depth must be >= 1");
    if (s.tile_size < 1 || s.tile_size > 4096)
        throw std::invalid_argument("tile size must be between 1 and 4096");
    // A radius beyond the scene merges everything with everything (quadratic work, no
    // locality), and one below ~1e-7 of it falls under float resolution of the positions.
    if (!(s.radius >= 1e-7f && s.radius <= 1.0f))
        throw std::invalid_argument(
            "--radius must be in [1e-7, 1] (a fraction of the scene's bounding radius)");
    if (!(s.alpha > 0.0f && s.alpha <= 1.0f))
        throw std::invalid_argument("--alpha must be in (0, 1]");
}

}  // namespace lumenfarm
