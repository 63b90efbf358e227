#include "net/router_transport.h"

#include <arpa/inet.h>
#include <net/if.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <set>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "net/zmq_parts.h"
#include "util/usage_error.h"

namespace lumenfarm {

namespace {

namespace fs = std::filesystem;

// A Z85 key file: 40 characters, whitespace around them ignored.
std::string ReadKey(const fs::path& path) {
    std::error_code ec;
    if (!fs::is_directory(path.parent_path(), ec))
        throw std::runtime_error("--curve-keys: the folder " +
                                 path.parent_path().string() + " does not exist");
    if (!fs::exists(path, ec))
        throw std::runtime_error(path.string() + ": no such key file (lumenfarm keygen " +
                                 path.parent_path().string() + " --name " +
                                 path.stem().string() + " makes one)");
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path.string() + ": cannot read the key file");
    std::string key;
    if (!(in >> key) || key.size() != 40)
        throw std::runtime_error(path.string() + ": not a CURVE key (40 Z85 characters)");
    return key;
}

// The allowed client public keys, as 32 raw bytes each.
std::set<std::string> AuthorizedKeys(const fs::path& dir) {
    std::set<std::string> keys;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir / "authorized", ec)) {
        if (e.path().extension() != ".pub") continue;
        try {
            const std::string z85 = ReadKey(e.path());
            std::string raw(32, '\0');
            if (zmq_z85_decode(reinterpret_cast<uint8_t*>(raw.data()), z85.c_str()))
                keys.insert(raw);
        } catch (const std::exception& err) {
            spdlog::warn("{}", err.what());
        }
    }
    return keys;
}

}  // namespace

struct RouterTransport::Impl {
    zmq::context_t ctx{1};
    zmq::socket_t sock;
    std::thread zap;
    std::atomic<bool> stop{false};

    Impl() : sock(ctx, zmq::socket_type::router) {}
    ~Impl() {
        stop.store(true);
        if (zap.joinable()) zap.join();
    }

    // The ZAP handler (RFC 27): admits a CURVE client if its key is authorised.
    void StartZap(const fs::path& dir) {
        auto rep = std::make_shared<zmq::socket_t>(ctx, zmq::socket_type::rep);
        rep->set(zmq::sockopt::linger, 0);
        rep->bind("inproc://zeromq.zap.01");
        zap = std::thread([this, rep, dir] {
            while (!stop.load()) {
                zmq::pollitem_t item{rep->handle(), 0, ZMQ_POLLIN, 0};
                try {
                    zmq::poll(&item, 1, std::chrono::milliseconds(50));
                    if (!(item.revents & ZMQ_POLLIN)) continue;
                    std::vector<zmq::message_t> req;
                    do {
                        zmq::message_t m;
                        if (!rep->recv(m, zmq::recv_flags::none)) break;
                        req.push_back(std::move(m));
                    } while (req.back().more());
                    const std::string request_id =
                        req.size() > 1 ? req[1].to_string() : "";
                    bool ok = req.size() >= 7 && req[0].to_string() == "1.0" &&
                              req[5].to_string() == "CURVE" && req[6].size() == 32 &&
                              AuthorizedKeys(dir).count(req[6].to_string()) == 1;
                    if (!ok)
                        spdlog::warn(
                            "refused a connection from {}: CURVE key not authorised",
                            req.size() > 3 ? req[3].to_string() : "?");
                    const std::string reply[] = {"1.0",
                                                 request_id,
                                                 ok ? "200" : "400",
                                                 ok ? "OK" : "not authorised",
                                                 "",
                                                 ""};
                    for (size_t i = 0; i < 6; ++i)
                        rep->send(zmq::buffer(reply[i]), i < 5 ? zmq::send_flags::sndmore
                                                               : zmq::send_flags::none);
                } catch (const zmq::error_t& e) {
                    if (e.num() == ETERM) break;
                    if (e.num() != EINTR) spdlog::warn("ZAP handler: {}", e.what());
                }
            }
            rep->close();
        });
    }
};

RouterTransport::RouterTransport(const std::string& endpoint,
                                 const std::string& curve_keys)
    : impl_(std::make_unique<Impl>()) {
    if (!curve_keys.empty()) {
        if (!CurveAvailable())
            throw std::runtime_error("this libzmq has no CURVE support");
        const fs::path dir(curve_keys);
        impl_->StartZap(dir);
        impl_->sock.set(zmq::sockopt::curve_server, 1);
        impl_->sock.set(zmq::sockopt::curve_secretkey, ReadKey(dir / "coordinator.key"));
        impl_->sock.set(zmq::sockopt::zap_domain, "lumenfarm");
        spdlog::info("CURVE on: {} authorised key(s) in {}", AuthorizedKeys(dir).size(),
                     (dir / "authorized").string());
    }
    impl_->sock.set(zmq::sockopt::linger, 0);
    impl_->sock.set(zmq::sockopt::router_handover, 1);
    impl_->sock.set(zmq::sockopt::sndhwm, 64);  // per peer; beyond it sends are dropped
    impl_->sock.set(zmq::sockopt::rcvhwm, 256);
    try {
        impl_->sock.bind(endpoint);
    } catch (const zmq::error_t& e) {
        throw std::runtime_error("cannot bind " + endpoint + ": " + e.what());
    }
}

RouterTransport::~RouterTransport() = default;

std::string RouterTransport::endpoint() const {
    return impl_->sock.get(zmq::sockopt::last_endpoint);
}

void RouterTransport::Send(Packet p) {
    try {
        const auto flags = zmq::send_flags::dontwait;
        if (!impl_->sock.send(zmq::buffer(p.peer), flags | zmq::send_flags::sndmore))
            return;
        impl_->sock.send(zmq::buffer(p.header),
                         p.has_frame ? flags | zmq::send_flags::sndmore : flags);
        if (p.has_frame) {
            zmq::message_t frame = FrameMessage(p);
            impl_->sock.send(frame, flags);
        }
    } catch (const zmq::error_t& e) {
        spdlog::warn("send failed: {}", e.what());
    }
}

std::optional<Packet> RouterTransport::Receive(double timeout_s) {
    zmq::pollitem_t item{impl_->sock.handle(), 0, ZMQ_POLLIN, 0};
    try {
        zmq::poll(&item, 1, std::chrono::milliseconds(long(timeout_s * 1000)));
    } catch (const zmq::error_t& e) {
        if (e.num() == EINTR)
            return std::nullopt;  // a signal: the caller looks at its flags
        throw;
    }
    if (!(item.revents & ZMQ_POLLIN)) return std::nullopt;
    std::vector<zmq::message_t> parts = RecvParts(impl_->sock, 4);
    Packet p;
    if (parts.empty()) return std::nullopt;
    p.peer = parts[0].to_string();
    // [identity, header] or [identity, header, frame]; anything else reaches the codec as
    // an empty header and is dropped there.
    if (parts.size() == 2 || parts.size() == 3) p.header = parts[1].to_string();
    if (parts.size() == 3) {
        TakeFrame(std::move(parts[2]), p);
    }
    return p;
}

bool CurveAvailable() { return zmq_has("curve") == 1; }

void GenerateCurveKeys(const std::string& dir, const std::string& name) {
    if (!CurveAvailable()) throw std::runtime_error("this libzmq has no CURVE support");
    const fs::path d(dir);
    fs::create_directories(d);
    if (name == "coordinator") fs::create_directories(d / "authorized");
    const fs::path pub = d / (name + ".pub"), key = d / (name + ".key");
    if (fs::exists(pub) || fs::exists(key))
        throw std::runtime_error(key.string() + " exists; not overwriting a key");
    char public_z85[41] = {}, secret_z85[41] = {};
    if (zmq_curve_keypair(public_z85, secret_z85) != 0)
        throw std::runtime_error("cannot generate a CURVE key pair");
    {
        const mode_t old = umask(077);
        std::ofstream k(key);
        k << secret_z85 << "\n";
        umask(old);
        if (!k) throw std::runtime_error(key.string() + ": cannot write");
    }
    std::ofstream p(pub);
    p << public_z85 << "\n";
    if (!p) throw std::runtime_error(pub.string() + ": cannot write");
}

std::string CheckEndpoint(const std::string& flag, const std::string& e, bool bind) {
    const auto bad = [&](const std::string& why) {
        return UsageError(flag + " " + e + ": " + why +
                          "; give tcp://HOST:PORT with PORT in [1, 65535]" +
                          (bind ? " or *" : "") + ", or ipc://PATH");
    };
    if (e.rfind("ipc://", 0) == 0) {
        const std::string path = e.substr(6);
        if (path.empty()) throw bad("no socket path");
        if (path.size() > 107) throw bad("the socket path is longer than 107 bytes");
        return e;
    }
    if (e.rfind("inproc://", 0) == 0 && e.size() > 9) return e;
    if (e.rfind("tcp://", 0) != 0) throw bad("not a tcp:// or ipc:// address");
    const std::string hp = e.substr(6);
    const size_t colon = hp.rfind(':');
    if (colon == std::string::npos) throw bad("no port");
    std::string host = hp.substr(0, colon);
    const std::string port = hp.substr(colon + 1);
    if (port == "*") {
        if (!bind) throw bad("a connection needs a port number, not *");
    } else {
        const bool digits = !port.empty() && port.size() <= 5 &&
                            port.find_first_not_of("0123456789") == std::string::npos;
        if (!digits || std::stoi(port) < 1 || std::stoi(port) > 65535)
            throw bad("port '" + port + "' is outside [1, 65535]");
    }
    if (host.empty()) throw bad("no host");
    if (host == "localhost") host = "127.0.0.1";
    if (host == "*" && !bind) throw bad("a connection needs a host, not *");
    if (bind && host != "*") {
        in_addr v4{};
        in6_addr v6{};
        const bool ip =
            inet_pton(AF_INET, host.c_str(), &v4) == 1 ||
            (host.size() > 2 && host.front() == '[' && host.back() == ']' &&
             inet_pton(AF_INET6, host.substr(1, host.size() - 2).c_str(), &v6) == 1);
        if (!ip && if_nametoindex(host.c_str()) == 0)
            throw bad("'" + host +
                      "' is neither an IP address nor a network interface (a bind "
                      "takes an address: 127.0.0.1 for this machine only, * for all)");
    }
    return "tcp://" + host + ":" + port;
}

bool IsLocalEndpoint(const std::string& e) {
    return e.rfind("ipc://", 0) == 0 || e.rfind("inproc://", 0) == 0 ||
           e.rfind("tcp://127.", 0) == 0 || e.rfind("tcp://localhost:", 0) == 0 ||
           e.rfind("tcp://[::1]:", 0) == 0;
}

}  // namespace lumenfarm
