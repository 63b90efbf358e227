#include "http/status_service.h"

#include <spdlog/spdlog.h>

namespace lumenfarm {

StatusService::StatusService(const HttpAddress& address, PublisherConfig config)
    : publisher_(board_, config),
      server_(std::make_unique<HttpServer>(board_, address)) {}

StatusService::~StatusService() { server_->Stop(); }

std::unique_ptr<StatusService> StartStatusService(const std::string& address) {
    if (address.empty()) return nullptr;
    auto service = std::make_unique<StatusService>(ParseHttpAddress(address));
    spdlog::info("status page on {} (metrics on {}metrics)", service->url(),
                 service->url());
    return service;
}

}  // namespace lumenfarm
