// Image files: linear-RGB OpenEXR (the product) and a tone-mapped sRGB PNG (the preview).
// The only file that includes OpenEXR and libpng (STYLE.md rule 7).
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace lumenfarm {

struct ImageRGB {
    int width = 0, height = 0;
    std::vector<float> rgb;  // interleaved, row-major, top row first
};

class ImageError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// Writes 32-bit float R, G, B channels (no alpha). Throws ImageError naming the file.
void WriteEXR(const std::string& path, const ImageRGB& image);
// Reads the R, G, B channels of an EXR's data window (missing channels are an error).
ImageRGB ReadEXR(const std::string& path);
// 8-bit sRGB PNG of exposure-scaled, clamped linear values.
void WritePNG(const std::string& path, const ImageRGB& image, float exposure = 1.0f);

}  // namespace lumenfarm
