// The job list (job_list.h): JSON for the wire and scripts, a table for people.
#include "coordinator/job_list.h"

#include <cmath>
#include <cstdio>

namespace lumenfarm {

const char* JobStateName(JobStateKind state) {
    static const char* const kNames[] = {"queued", "running", "done", "failed",
                                         "cancelled"};
    return kNames[int(state)];
}

nlohmann::json JobsJson(const std::vector<JobSummary>& jobs) {
    nlohmann::json list = nlohmann::json::array();
    for (const JobSummary& j : jobs) {
        nlohmann::json e = {{"id", j.id},
                            {"state", JobStateName(j.state)},
                            {"priority", j.priority},
                            {"done", j.done},
                            {"asked", j.asked},
                            {"budget_s", j.budget_s},
                            {"elapsed_s", j.elapsed_s},
                            {"it_per_s", j.it_per_s},
                            {"eta_s", nullptr},
                            {"client", j.client},
                            {"scene", j.scene},
                            {"error", j.error}};
        if (j.eta_s >= 0) e["eta_s"] = j.eta_s;
        if (j.error_estimate) e["error_estimate"] = *j.error_estimate;
        list.push_back(std::move(e));
    }
    return nlohmann::json{{"jobs", list}};
}

namespace {

template <class T>
T Get(const nlohmann::json& e, const char* key, T fallback) {
    const auto it = e.find(key);
    if (it == e.end() || it->is_null()) return fallback;
    try {
        return it->get<T>();
    } catch (const nlohmann::json::exception&) {
        return fallback;
    }
}

// "120/1024" for a count, "12.0/60 s" for a time budget.
std::string Work(const nlohmann::json& e) {
    char buf[64];
    const auto asked = Get<uint64_t>(e, "asked", 0);
    if (asked > 0)
        std::snprintf(buf, sizeof(buf), "%llu/%llu",
                      (unsigned long long)Get<uint64_t>(e, "done", 0),
                      (unsigned long long)asked);
    else
        std::snprintf(buf, sizeof(buf), "%.1f/%g s (%llu it)",
                      Get<double>(e, "elapsed_s", 0), Get<double>(e, "budget_s", 0),
                      (unsigned long long)Get<uint64_t>(e, "done", 0));
    return buf;
}

}  // namespace

std::string JobsTable(const nlohmann::json& doc) {
    std::string out;
    char buf[512];
    std::snprintf(buf, sizeof(buf), "%-6s %-9s %8s %-22s %8s %8s %-8s %s\n", "ID",
                  "STATE", "PRIORITY", "WORK", "IT/S", "ETA", "ERROR", "CLIENT");
    out += buf;
    const auto it = doc.find("jobs");
    if (it == doc.end() || !it->is_array()) return out;
    for (const nlohmann::json& e : *it) {
        const double eta = Get<double>(e, "eta_s", -1);
        const std::string eta_text =
            eta >= 0 ? std::to_string(int64_t(std::ceil(eta))) + "s" : "-";
        std::string est = "-";
        if (e.contains("error_estimate")) {
            std::snprintf(buf, sizeof(buf), "%.4g", Get<double>(e, "error_estimate", 0));
            est = buf;
        }
        std::string client = Get<std::string>(e, "client", "");
        if (client.empty()) client = "(embedded)";
        std::snprintf(buf, sizeof(buf), "%-6llu %-9s %8d %-22s %8.2f %8s %-8s %s\n",
                      (unsigned long long)Get<uint64_t>(e, "id", 0),
                      Get<std::string>(e, "state", "?").c_str(),
                      Get<int>(e, "priority", 0), Work(e).c_str(),
                      Get<double>(e, "it_per_s", 0), eta_text.c_str(), est.c_str(),
                      client.c_str());
        out += buf;
    }
    return out;
}

ProgressFacts FactsOf(const JobSummary& j) {
    ProgressFacts p;
    p.job_id = j.id;
    p.queued = j.state == JobStateKind::kQueued;
    p.done = j.done;
    p.asked = j.asked;
    p.budget_s = j.budget_s;
    p.elapsed_s = j.elapsed_s;
    p.it_per_s = j.it_per_s;
    p.eta_s = j.eta_s;
    p.error_estimate = j.error_estimate;
    return p;
}

}  // namespace lumenfarm
