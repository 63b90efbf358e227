// `lumenfarm compare IMAGE.exr REFERENCE.exr [--json]`: an image's error against a
// reference, with the metrics of core/error_metrics.h (RMSE, relative MSE with eps 0.01,
// max abs diff over every pixel and channel). The study uses the same function
// in-process.
#pragma once

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "core/error_metrics.h"

namespace lumenfarm {

class CompareError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

// Reads both OpenEXR files (their R, G, B) and compares them. Throws CompareError naming
// the file that is missing or unreadable, or both sizes when they differ.
ImageDifference CompareImageFiles(const std::string& image, const std::string& reference);

// {"image", "reference", "width", "height", "rmse", "rel_mse", "rel_mse_epsilon",
//  "max_abs_diff"}
nlohmann::json CompareJson(const std::string& image, const std::string& reference,
                           const ImageDifference& d);

}  // namespace lumenfarm
