#include "http/status_board.h"

#include "core/png_writer.h"

namespace lumenfarm {

void StatusBoard::PublishText(std::string status_json, std::string metrics_text) {
    std::lock_guard<std::mutex> lock(mu_);
    status_json_ = std::move(status_json);
    metrics_text_ = std::move(metrics_text);
}

void StatusBoard::PublishPreview(uint64_t job_id, uint64_t version, int width, int height,
                                 std::vector<float> mean_rgb) {
    auto rgb = std::make_shared<const std::vector<float>>(std::move(mean_rgb));
    std::lock_guard<std::mutex> lock(mu_);
    Preview& p = previews_[job_id];
    if (p.rgb && version <= p.version) return;
    p.version = version;
    p.width = width;
    p.height = height;
    p.rgb = std::move(rgb);
    while (previews_.size() > kMaxPreviews) previews_.erase(previews_.begin());
}

std::string StatusBoard::status_json() const {
    std::lock_guard<std::mutex> lock(mu_);
    return status_json_;
}

std::string StatusBoard::metrics_text() const {
    std::lock_guard<std::mutex> lock(mu_);
    return metrics_text_;
}

uint64_t StatusBoard::preview_version(uint64_t job_id) const {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = previews_.find(job_id);
    return it == previews_.end() ? 0 : it->second.version;
}

uint64_t StatusBoard::encodes() const {
    std::lock_guard<std::mutex> lock(mu_);
    return encodes_;
}

std::shared_ptr<const std::string> StatusBoard::PreviewPng(uint64_t job_id) {
    const auto cached = [&]() -> std::shared_ptr<const std::string> {
        const auto it = previews_.find(job_id);
        if (it == previews_.end()) return {};
        const Preview& p = it->second;
        return p.png && p.png_version == p.version ? p.png : nullptr;
    };
    {
        std::lock_guard<std::mutex> lock(mu_);
        if (!previews_.count(job_id)) return {};
        if (auto png = cached()) return png;
    }
    // Encoded outside mu_, so that status and metrics requests never wait for it; one
    // encoder at a time, and a request that waited for another finds its result.
    std::lock_guard<std::mutex> encoding(encode_mu_);
    Preview image;
    {
        std::lock_guard<std::mutex> lock(mu_);
        if (auto png = cached()) return png;
        const auto it = previews_.find(job_id);
        if (it == previews_.end()) return {};
        image = it->second;
    }
    auto png = std::make_shared<std::string>();
    const std::vector<unsigned char> pixels = ToneMapSRGB8(*image.rgb);
    if (!EncodePNG(image.width, image.height, pixels.data(), *png)) return {};
    std::lock_guard<std::mutex> lock(mu_);
    ++encodes_;
    const auto it = previews_.find(job_id);
    if (it != previews_.end() && it->second.png_version < image.version) {
        it->second.png = png;
        it->second.png_version = image.version;
    }
    return png;
}

}  // namespace lumenfarm
