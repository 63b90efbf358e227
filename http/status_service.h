// The status page as the coordinator's loop sees it: a board, the HTTP server reading it
// and the publisher filling it (http/status_board.h, http_server.h, farm_publisher.h),
// started together and stopped together (the destructor stops the server first).
#pragma once

#include <memory>
#include <string>

#include "coordinator/scheduler.h"
#include "http/farm_publisher.h"
#include "http/http_server.h"
#include "http/status_board.h"

namespace lumenfarm {

class StatusService {
  public:
    // Listens on `address` (throws std::runtime_error when it cannot).
    explicit StatusService(const HttpAddress& address, PublisherConfig config = {});
    ~StatusService();

    // On the loop's thread, every pass (it publishes only as often as configured).
    void Update(const Scheduler& sched, double now) { publisher_.Update(sched, now); }
    // On the loop's thread, for each outcome it takes from the scheduler.
    void OnOutcome(const JobOutcome& outcome) { publisher_.OnOutcome(outcome); }
    std::string url() const { return server_->url(); }

  private:
    StatusBoard board_;
    FarmPublisher publisher_;
    std::unique_ptr<HttpServer> server_;
};

// A status service on ADDRESS (HOST:PORT, see ParseHttpAddress), or null for "".
std::unique_ptr<StatusService> StartStatusService(const std::string& address);

}  // namespace lumenfarm
