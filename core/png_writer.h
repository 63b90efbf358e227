// The tone-mapped PNG: linear radiance to 8-bit sRGB, and an RGB PNG encoded in memory.
//
// One definition for the render's preview file (core/image_io.cpp, WritePNG) and the
// coordinator's live preview (http/), so the two are the same bytes for the same film:
// each value is scaled by the exposure, clamped to [0, 1] (NaN and negatives are black)
// and sRGB-encoded; the PNG is 8-bit RGB, libpng's default compression and filters, no
// ancillary chunks. Its own small library (lumenfarm::png, libpng only, no Embree), the
// only file besides core/image_io.cpp that includes libpng.
#pragma once

#include <string>
#include <vector>

namespace lumenfarm {

// One linear value as an 8-bit sRGB code.
unsigned char ToSRGB8(float v);
// Interleaved linear RGB to 8-bit sRGB codes, value by value, after scaling by exposure.
std::vector<unsigned char> ToneMapSRGB8(const std::vector<float>& rgb,
                                        float exposure = 1.0f);
// The PNG file of width x height 8-bit RGB pixels (3 * width * height bytes, rows top
// down). Returns false (and leaves `out` empty) when libpng fails.
bool EncodePNG(int width, int height, const unsigned char* pixels, std::string& out);

}  // namespace lumenfarm
