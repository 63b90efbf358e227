#include "http/http_server.h"

#include <arpa/inet.h>
#include <httplib.h>
#include <signal.h>

#include <chrono>
#include <stdexcept>

#include "http/status_page.h"

namespace lumenfarm {

HttpAddress ParseHttpAddress(const std::string& text) {
    const size_t colon = text.rfind(':');
    if (colon == std::string::npos || colon == 0)
        throw std::invalid_argument("'" + text +
                                    "' is not HOST:PORT (e.g. 127.0.0.1:8080)");
    HttpAddress a;
    a.host = text.substr(0, colon);
    const std::string port = text.substr(colon + 1);
    if (a.host.size() > 2 && a.host.front() == '[' && a.host.back() == ']')
        a.host = a.host.substr(1, a.host.size() - 2);
    if (a.host == "localhost") a.host = "127.0.0.1";
    unsigned char buf[16];
    if (inet_pton(AF_INET, a.host.c_str(), buf) != 1 &&
        inet_pton(AF_INET6, a.host.c_str(), buf) != 1)
        throw std::invalid_argument(
            "'" + text + "': HOST must be an IPv4 address, [IPv6] or localhost");
    size_t used = 0;
    long n = -1;
    try {
        n = std::stol(port, &used);
    } catch (const std::exception&) {
        used = 0;
    }
    if (port.empty() || used != port.size() || n < 0 || n > 65535)
        throw std::invalid_argument("'" + text +
                                    "': PORT must be 0-65535 (0: any free port)");
    a.port = int(n);
    return a;
}

bool IsLoopback(const HttpAddress& a) {
    return a.host.rfind("127.", 0) == 0 || a.host == "::1";
}

struct HttpServer::Impl {
    httplib::Server server;
};

namespace {

void NoStore(httplib::Response& res) { res.set_header("Cache-Control", "no-store"); }

void Routes(httplib::Server& server, StatusBoard& board) {
    server.Get("/", [](const httplib::Request&, httplib::Response& res) {
        NoStore(res);
        const std::string_view page = StatusPageHtml();
        res.set_content(page.data(), page.size(), "text/html; charset=utf-8");
    });
    server.Get("/api/status", [&board](const httplib::Request&, httplib::Response& res) {
        NoStore(res);
        res.set_content(board.status_json(), "application/json");
    });
    server.Get("/metrics", [&board](const httplib::Request&, httplib::Response& res) {
        NoStore(res);
        res.set_content(board.metrics_text(), "text/plain; version=0.0.4; charset=utf-8");
    });
    server.Get(R"(/jobs/(\d{1,19})/preview\.png)",
               [&board](const httplib::Request& req, httplib::Response& res) {
                   NoStore(res);
                   const uint64_t id = std::stoull(req.matches[1].str());
                   const auto png = board.PreviewPng(id);
                   if (!png) {
                       res.status = 404;
                       res.set_content("no preview for job " + std::to_string(id) + "\n",
                                       "text/plain");
                       return;
                   }
                   res.set_content(png->data(), png->size(), "image/png");
               });
    server.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
        if (res.status == 404 && res.body.empty())
            res.set_content("not found: " + req.path + "\n", "text/plain");
    });
}

}  // namespace

HttpServer::HttpServer(StatusBoard& board, const HttpAddress& address)
    : impl_(std::make_unique<Impl>()), host_(address.host) {
    httplib::Server& s = impl_->server;
    s.new_task_queue = [] { return new httplib::ThreadPool(4); };
    s.set_keep_alive_timeout(1);
    s.set_read_timeout(5);
    s.set_write_timeout(5);
    s.set_payload_max_length(1 << 16);
    // httplib's default also sets SO_REUSEPORT, with which a second coordinator on the
    // same port would share it silently; SO_REUSEADDR alone lets a restart rebind.
    s.set_socket_options([](socket_t sock) {
        int yes = 1;
        setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    });
    Routes(s, board);
    port_ = address.port == 0
                ? s.bind_to_any_port(address.host)
                : (s.bind_to_port(address.host, address.port) ? address.port : -1);
    if (port_ < 0)
        throw std::runtime_error("--http: cannot listen on " + address.host + ":" +
                                 std::to_string(address.port) +
                                 " (in use, or not an address of this machine)");
    // The server's threads leave SIGINT and SIGTERM to the loop's thread.
    sigset_t block, old;
    sigemptyset(&block);
    sigaddset(&block, SIGINT);
    sigaddset(&block, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &block, &old);
    thread_ = std::thread([this] { impl_->server.listen_after_bind(); });
    pthread_sigmask(SIG_SETMASK, &old, nullptr);
    // httplib's stop() does nothing until the server runs: wait for that (briefly), so
    // that a Stop right after this returns ends the thread.
    for (int i = 0; i < 2000 && !impl_->server.is_running(); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

HttpServer::~HttpServer() { Stop(); }

void HttpServer::Stop() {
    if (!thread_.joinable()) return;
    impl_->server.stop();
    thread_.join();
}

std::string HttpServer::url() const {
    const bool v6 = host_.find(':') != std::string::npos;
    return "http://" + (v6 ? "[" + host_ + "]" : host_) + ":" + std::to_string(port_) +
           "/";
}

}  // namespace lumenfarm
