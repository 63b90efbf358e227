// The coordinator's HTTP server (cpp-httplib, Debian's libcpp-httplib-dev): the status
// page and its data, read from a StatusBoard that the coordinator's loop fills.
//
//   GET /                      the status page (http/status_page.h)
//   GET /api/status            the status as JSON (http/farm_publisher.h)
//   GET /jobs/ID/preview.png   job ID's newest image, tone-mapped as the render's PNG
//   GET /metrics               Prometheus text format (http/metrics_text.h)
//
// Anything else is 404. The server runs on threads of its own (a small pool), with
// SIGINT and SIGTERM blocked there so that they reach the loop; Stop (or the destructor)
// closes the listening socket and joins them, waiting at most the keep-alive timeout for
// an open connection.
#pragma once

#include <memory>
#include <string>
#include <thread>

#include "http/status_board.h"

namespace lumenfarm {

// Where to listen: HOST:PORT, HOST an IPv4 address, [IPv6] or localhost (127.0.0.1);
// PORT 0-65535, 0 for any free one.
struct HttpAddress {
    std::string host;
    int port = 0;
};

// Throws std::invalid_argument saying what is wrong with `text`.
HttpAddress ParseHttpAddress(const std::string& text);
// 127.0.0.0/8 or ::1.
bool IsLoopback(const HttpAddress& address);

class HttpServer {
  public:
    // Binds now, and throws std::runtime_error naming the address if it cannot; then
    // serves until Stop.
    HttpServer(StatusBoard& board, const HttpAddress& address);
    ~HttpServer();
    HttpServer(const HttpServer&) = delete;
    HttpServer& operator=(const HttpServer&) = delete;

    int port() const { return port_; }
    // http://HOST:PORT/ (IPv6 hosts in brackets).
    std::string url() const;
    void Stop();

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    std::string host_;
    int port_ = 0;
    std::thread thread_;
};

}  // namespace lumenfarm
