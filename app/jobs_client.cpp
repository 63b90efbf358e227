// The job-control clients (jobs_client.h): one request, one answer, bounded in time.
#include "app/jobs_client.h"

#include <signal.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <stdexcept>

#include "coordinator/job_list.h"
#include "coordinator/local_render.h"
#include "net/dealer_transport.h"
#include "proto/codec.h"

namespace lumenfarm {

namespace {

double Now() {
    return std::chrono::duration<double>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

// Sends `request` and waits up to `timeout_s` for a message of type Reply; none on a
// stop signal.
template <class Reply>
std::optional<Reply> Ask(const std::string& coordinator, const std::string& curve_keys,
                         const msg::Body& request, double timeout_s) {
    std::random_device rd;
    const std::string identity =
        "ctl-" + std::to_string(getpid()) + "-" + std::to_string(rd());
    DealerTransport net(coordinator, identity, curve_keys);
    net.Send(Packet{"", codec::Encode(msg::Message{0, request}), "", false});
    const double until = Now() + timeout_s;
    while (Now() < until) {
        if (g_stop_requested.load()) return std::nullopt;
        auto p = net.Receive(0.1);
        if (!p) continue;
        try {
            msg::Message m = codec::Decode(p->header);
            if (auto* r = std::get_if<Reply>(&m.body)) return std::move(*r);
        } catch (const ProtocolError& e) {
            spdlog::warn("dropped a malformed message: {}", e.what());
        }
    }
    throw std::runtime_error("no answer from a coordinator at " + coordinator +
                             " within " + std::to_string(timeout_s) +
                             " s (--wait-s): check the address, that a coordinator is "
                             "running there" +
                             (curve_keys.empty()
                                  ? ", and whether it uses CURVE (--curve-keys)"
                                  : ", and that this client's key is authorised there"));
}

}  // namespace

int RunJobs(const std::string& coordinator, bool json, double timeout_s,
            const std::string& curve_keys) {
    const auto reply =
        Ask<msg::JobsReply>(coordinator, curve_keys, msg::JobsRequest{}, timeout_s);
    if (!reply) return 128 + SIGINT;
    const nlohmann::json doc = nlohmann::json::parse(reply->json, nullptr, false);
    if (doc.is_discarded() || !doc.is_object())
        throw std::runtime_error("the coordinator's job list is not JSON");
    if (json)
        std::printf("%s\n", doc.dump(2).c_str());
    else
        std::fputs(JobsTable(doc).c_str(), stdout);
    return 0;
}

int RunCancel(const std::string& coordinator, uint64_t id, double timeout_s,
              const std::string& curve_keys) {
    const auto reply =
        Ask<msg::CancelReply>(coordinator, curve_keys, msg::Cancel{id}, timeout_s);
    if (!reply) return 128 + SIGINT;
    if (!reply->ok) {
        std::fprintf(stderr, "lumenfarm: cancel: %s\n", reply->reason.c_str());
        return 1;
    }
    std::printf("%s\n", reply->reason.c_str());
    return 0;
}

}  // namespace lumenfarm
