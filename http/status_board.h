// What the status page serves, published by the coordinator's loop and read by the HTTP
// threads (http/http_server.h).
//
// The loop is the only code that touches the Scheduler. A few times a second it leaves
// here what the page needs as plain values (http/farm_publisher.h): the status JSON, the
// metrics text, and for each job its mean image as of a scheduler version. The HTTP
// threads only read them, under one mutex held for a copy. A job's PNG is tone-mapped
// and encoded at most once per published image, by the first request that wants it (in
// an HTTP thread, never in the loop), and served from that cache until a newer image is
// published. The newest kMaxPreviews jobs keep their images.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace lumenfarm {

class StatusBoard {
  public:
    static constexpr size_t kMaxPreviews = 8;

    void PublishText(std::string status_json, std::string metrics_text);
    // The mean radiance (interleaved linear RGB, width x height) of job `job_id` as of
    // `version`; an older version than the one held is ignored.
    void PublishPreview(uint64_t job_id, uint64_t version, int width, int height,
                        std::vector<float> mean_rgb);

    std::string status_json() const;
    std::string metrics_text() const;
    // The PNG of the job's newest image (the render's own tone mapping,
    // core/png_writer.h), or null when the job has none.
    std::shared_ptr<const std::string> PreviewPng(uint64_t job_id);
    // The version of the job's newest image (0: none).
    uint64_t preview_version(uint64_t job_id) const;
    // How many PNGs were encoded so far (a repeated request encodes nothing).
    uint64_t encodes() const;

  private:
    struct Preview {
        uint64_t version = 0;
        int width = 0, height = 0;
        std::shared_ptr<const std::vector<float>> rgb;
        uint64_t png_version = 0;  // of the image `png` was made from
        std::shared_ptr<const std::string> png;
    };
    mutable std::mutex mu_;
    std::mutex encode_mu_;  // one encoder at a time; never held with mu_ while waiting
    std::string status_json_ = "{}", metrics_text_;
    std::map<uint64_t, Preview> previews_;  // by job id
    uint64_t encodes_ = 0;
};

}  // namespace lumenfarm
