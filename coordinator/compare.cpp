#include "coordinator/compare.h"

#include <filesystem>

#include "core/image_io.h"

namespace lumenfarm {

namespace {
ImageRGB Read(const std::string& path, const char* what) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec))
        throw CompareError(std::string(what) + " " + path + ": no such file");
    try {
        return ReadEXR(path);
    } catch (const std::exception& e) {
        throw CompareError(std::string(what) + " " + path +
                           ": not a readable OpenEXR image (" + e.what() + ")");
    }
}
}  // namespace

ImageDifference CompareImageFiles(const std::string& image,
                                  const std::string& reference) {
    const ImageRGB a = Read(image, "image");
    const ImageRGB b = Read(reference, "reference");
    if (a.width != b.width || a.height != b.height)
        throw CompareError("the image " + image + " is " + std::to_string(a.width) + "x" +
                           std::to_string(a.height) + " but the reference " + reference +
                           " is " + std::to_string(b.width) + "x" +
                           std::to_string(b.height));
    ImageDifference d = CompareImages(a.rgb.data(), b.rgb.data(), a.rgb.size());
    d.width = a.width;
    d.height = a.height;
    return d;
}

nlohmann::json CompareJson(const std::string& image, const std::string& reference,
                           const ImageDifference& d) {
    return {{"image", image},
            {"reference", reference},
            {"width", d.width},
            {"height", d.height},
            {"rmse", d.rmse},
            {"rel_mse", d.rel_mse},
            {"rel_mse_epsilon", kRelMseEpsilon},
            {"max_abs_diff", d.max_abs_diff}};
}

}  // namespace lumenfarm
