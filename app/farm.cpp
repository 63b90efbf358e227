#include "app/farm.h"

#include <signal.h>
#include <spdlog/spdlog.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "coordinator/checkpoint.h"
#include "coordinator/job_list.h"
#include "coordinator/outputs.h"
#include "coordinator/progress.h"
#include "coordinator/report.h"
#include "core/scene.h"
#include "http/status_service.h"
#include "net/dealer_transport.h"
#include "net/router_transport.h"
#include "proto/asset_manifest.h"
#include "proto/codec.h"
#include "proto/content_hash.h"
#include "worker/device.h"

namespace lumenfarm {

namespace {

using Clock = std::chrono::steady_clock;
double Now() {
    return std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
}

std::string FormatSeconds(double s) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%g s", s);
    return buf;
}

// One child process running `lumenfarm worker`.
pid_t SpawnWorker(const std::string& self, const std::vector<std::string>& args) {
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    const pid_t parent = getpid();
    const pid_t pid = fork();
    if (pid < 0) throw std::runtime_error("cannot start a worker process");
    if (pid == 0) {
        // The worker dies with us, and leaves SIGINT to us: we drain it over the wire.
        prctl(PR_SET_PDEATHSIG, SIGKILL);
        if (getppid() != parent) _exit(1);
        signal(SIGINT, SIG_IGN);
        execv(self.c_str(), argv.data());
        _exit(127);
    }
    return pid;
}

void Pump(Transport& net, Scheduler& sched, double seconds) {
    const double until = Now() + seconds;
    do {
        if (auto p = net.Receive(0.02)) sched.OnPacket(*p, Now());
        sched.Tick(Now());
    } while (Now() < until);
}

}  // namespace

JobPlan MakeJobPlan(const RenderJob& job) {
    if (job.iterations == 0 && job.time_budget <= 0 && job.target_error <= 0)
        throw std::invalid_argument(
            "give a stop rule: --iterations N, --time SECONDS or --target-error E");
    ValidateSettings(job.settings);
    JobPlan plan;
    plan.job.scene_path =
        std::filesystem::absolute(job.scene_path).lexically_normal().string();
    // A regular file under the scene size limit, before a byte of it is read.
    CheckInputFile(job.scene_path, InputKind::kScene, FileAccess{});
    plan.job.scene_hash = HashFile(job.scene_path);
    // Every file the scene names, found here and hashed, before anything is sent: a
    // missing one is an error naming it.
    plan.job.manifest = BuildManifest(plan.job.scene_path);
    plan.job.settings = job.settings;
    if (job.settings.width <= 0) {
        const CameraDesc camera = LoadSceneCamera(plan.job.scene_path);
        plan.job.settings.width = camera.width;
        plan.job.settings.height = camera.height;
    }
    ValidateSettings(plan.job.settings);
    plan.iterations = job.iterations;
    plan.time_budget_s = job.time_budget;
    plan.priority = job.priority;
    plan.target_error = job.target_error;
    plan.target_rmse = job.target_rmse;
    plan.snapshot_at = job.snapshot_at;
    plan.snapshot_dir = job.snapshot_dir;
    return plan;
}

// The embedded farm's endpoint: a Unix socket in a fresh directory only this user can
// enter (mode 0700), removed when the render ends. Local by nature, and cheaper than TCP
// on loopback for the frames; TCP on 127.0.0.1 where no such directory can be made.
class PrivateSocketDir {
  public:
    PrivateSocketDir() {
        const char* const bases[] = {std::getenv("XDG_RUNTIME_DIR"),
                                     std::getenv("TMPDIR"), "/tmp"};
        for (const char* b : bases) {
            if (!b || !*b) continue;
            std::string t = std::string(b) + "/lumenfarm-XXXXXX";
            // A Unix socket path is at most 107 bytes.
            if (t.size() + std::strlen("/farm") >= 100) continue;
            if (mkdtemp(t.data())) {
                dir_ = t;
                break;
            }
        }
    }
    ~PrivateSocketDir() {
        if (dir_.empty()) return;
        std::error_code ec;
        std::filesystem::remove_all(dir_, ec);
    }
    std::string endpoint() const {
        return dir_.empty() ? "tcp://127.0.0.1:*" : "ipc://" + dir_ + "/farm";
    }

  private:
    std::string dir_;
};

namespace {

// Devices: one per NUMA node by default, else the allowed cores split N ways.
std::vector<DeviceBinding> FarmDevices(int workers) {
    std::vector<DeviceBinding> devices;
    if (workers <= 0) {
        devices = NumaDevices();
    } else {
        for (auto& cores : SplitCores(AllowedCores(), workers))
            devices.push_back(DeviceBinding{cores, -1});
    }
    return devices;
}

// One `lumenfarm worker` process per device, each connecting to endpoint.
std::vector<pid_t> SpawnFarmWorkers(const std::string& self, const std::string& endpoint,
                                    const std::vector<DeviceBinding>& devices,
                                    int threads, uint64_t memory_budget_bytes) {
    std::vector<pid_t> pids;
    for (size_t k = 0; k < devices.size(); ++k) {
        std::vector<std::string> args = {"lumenfarm", "worker",
                                         "--connect", endpoint,
                                         "--name",    "local-" + std::to_string(k),
                                         "--cores",   FormatCoreList(devices[k].cores)};
        if (threads > 0) {
            args.push_back("--threads");
            args.push_back(std::to_string(threads));
        }
        if (memory_budget_bytes > 0) {  // the user's budget holds for every process
            args.push_back("--memory-budget-mib");
            args.push_back(std::to_string(memory_budget_bytes >> 20));
        }
        pids.push_back(SpawnWorker(self, args));
    }
    return pids;
}

// Reaps the worker processes that have exited (their pid becomes -1) and returns how
// many did.
size_t ReapExitedWorkers(std::vector<pid_t>& pids) {
    size_t exited = 0;
    for (pid_t& pid : pids) {
        int status = 0;
        if (pid > 0 && waitpid(pid, &status, WNOHANG) == pid) {
            spdlog::warn("worker process {} exited ({})", pid,
                         WIFSIGNALED(status)
                             ? "signal " + std::to_string(WTERMSIG(status))
                             : "code " + std::to_string(WEXITSTATUS(status)));
            pid = -1;
            ++exited;
        }
    }
    return exited;
}

// Runs the scheduler until the job has an outcome; throws when every worker has
// exited first, or when none became ready in time.
JobOutcome AwaitFarmOutcome(const RenderJob& job, const SchedulerConfig& cfg,
                            Transport& net, Scheduler& sched, std::vector<pid_t>& pids,
                            StatusService* status) {
    const double t_start = Now();
    ProgressPacer pacer = StderrPacer(job.progress, t_start, job.progress_s);
    std::optional<JobOutcome> outcome;
    size_t alive = pids.size();
    // The outcome is taken first on every pass: the rules below are about a job still
    // running, never about one that has just finished.
    while (!(outcome = sched.TakeOutcome())) {
        if (auto p = net.Receive(0.02)) sched.OnPacket(*p, Now());
        const double now = Now();
        sched.Tick(now);
        if (status) status->Update(sched, now);
        if ((outcome = sched.TakeOutcome())) break;
        if (g_stop_requested.load()) {
            g_stop_requested.store(false);
            sched.RequestStop(now);
        }
        alive -= ReapExitedWorkers(pids);
        if (alive == 0 && sched.HasJob()) {
            Pump(net, sched, 0.1);
            if ((outcome = sched.TakeOutcome())) break;
            throw std::runtime_error(
                "every worker process exited before the job finished");
        }
        // Start-up only: once a worker has been ready, a slow job is not a stuck one.
        if (sched.HasJob() && !sched.job_started() && now - t_start > cfg.ready_timeout_s)
            throw std::runtime_error("no worker became ready for the job within " +
                                     FormatSeconds(cfg.ready_timeout_s) +
                                     " (--ready-s); see the workers' messages above");
        if (pacer.Due(now))
            for (const JobSummary& j : sched.Jobs(now))
                if (j.state == JobStateKind::kRunning) PrintProgress(FactsOf(j));
    }
    return std::move(*outcome);
}

// The workers got JobEnd with shutdown; give them a moment, then make sure.
void StopFarmWorkers(Transport& net, Scheduler& sched, const std::vector<pid_t>& pids) {
    Pump(net, sched, 0.05);
    for (const pid_t pid : pids) {
        if (pid <= 0) continue;
        int status = 0;
        bool gone = false;
        for (int i = 0; i < 100 && !gone; ++i) {
            if (waitpid(pid, &status, WNOHANG) == pid)
                gone = true;
            else
                std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
        if (!gone) {
            kill(pid, SIGKILL);
            waitpid(pid, &status, 0);
        }
    }
}

// Writes what the job summed, or says why nothing was; throws on the job's errors.
RenderOutcome FinishFarmRender(const OutputPlan& outputs, const JobOutcome& outcome) {
    if (!outcome.error.empty()) {
        // Stopped by a signal before anything finished: say so, and exit as stopped.
        if (outcome.interrupted && outcome.film.iterations() == 0) {
            spdlog::error("{}", outcome.error);
            return RenderOutcome{0, outcome.seconds, true};
        }
        throw std::runtime_error(outcome.error);
    }
    if (outcome.interrupted)
        spdlog::warn("interrupted: writing the {} finished iteration(s)",
                     outcome.film.iterations());
    nlohmann::json report = JobReport(outcome);
    const std::vector<std::string> written =
        WriteOutputs(outputs, outcome.film.ToFilm(), report);
    spdlog::info("{} iterations in {:.2f} s ({:.2f} it/s) on {} worker(s); wrote {}",
                 outcome.film.iterations(), outcome.seconds,
                 double(outcome.film.iterations()) / std::max(1e-9, outcome.seconds),
                 outcome.workers.size(), JoinPaths(written));
    // Ended early without a signal (every worker refused the rest): written, but an
    // error.
    if (!outcome.stopped_because.empty() &&
        outcome.stopped_because != kTargetErrorReached)
        throw std::runtime_error(outcome.stopped_because + " (the " +
                                 std::to_string(outcome.film.iterations()) +
                                 " iteration(s) summed before were written)");
    return RenderOutcome{outcome.film.iterations(), outcome.seconds, outcome.interrupted};
}

}  // namespace

namespace {

RenderOutcome RunFarmOn(const RenderJob& job, const std::vector<DeviceBinding>& devices,
                        const SchedulerConfig& config, const std::string& self,
                        const std::string& http) {
    const OutputPlan outputs = PlanOutputs(job);  // before any work
    JobPlan plan = MakeJobPlan(job);
    SchedulerConfig cfg = config;
    cfg.shutdown_workers = true;
    const PrivateSocketDir socket_dir;
    const std::unique_ptr<StatusService> status = StartStatusService(http);
    RouterTransport net(socket_dir.endpoint());
    const std::string endpoint = net.endpoint();
    std::vector<pid_t> pids =
        SpawnFarmWorkers(self, endpoint, devices, job.threads, cfg.memory_budget_bytes);
    spdlog::info("farm: coordinator on {}, {} worker(s)", endpoint, pids.size());

    cfg.expected_workers = pids.size();  // no other worker will ever come
    Scheduler sched(cfg, net);
    sched.Submit(plan, Now());
    const JobOutcome outcome = AwaitFarmOutcome(job, cfg, net, sched, pids, status.get());
    StopFarmWorkers(net, sched, pids);
    return FinishFarmRender(outputs, outcome);
}

}  // namespace

RenderOutcome RunFarmRender(const RenderJob& job, int workers,
                            const SchedulerConfig& config, const std::string& self,
                            const std::string& http) {
    return RunFarmOn(job, FarmDevices(workers), config, self, http);
}

RenderOutcome RunFarmRenderOn(const RenderJob& job,
                              const std::vector<std::vector<int>>& devices,
                              const SchedulerConfig& config, const std::string& self,
                              const std::string& http) {
    std::vector<DeviceBinding> bindings;
    for (const std::vector<int>& cores : devices)
        bindings.push_back(DeviceBinding{cores, -1});
    return RunFarmOn(job, bindings, config, self, http);
}

std::atomic<bool> g_suspend_requested{false};

namespace {
// Session ids from the clock: a restarted coordinator never reuses one of its
// predecessor's, so a late message of an old session cannot pass as a new one's.
uint64_t SessionIdsFromClock() {
    return uint64_t(std::chrono::duration_cast<std::chrono::microseconds>(
                        std::chrono::system_clock::now().time_since_epoch())
                        .count());
}
}  // namespace

int RunCoordinator(const CoordinatorOptions& opt, const SchedulerConfig& config) {
    RouterTransport net(opt.bind, opt.curve_keys);
    spdlog::info("coordinator listening on {}", net.endpoint());
    const std::unique_ptr<StatusService> status = StartStatusService(opt.http);
    SchedulerConfig cfg = config;
    cfg.first_session_id = SessionIdsFromClock();
    Scheduler sched(cfg, net);
    std::unique_ptr<CheckpointStore> store;
    if (!opt.checkpoint_dir.empty()) {
        store = std::make_unique<CheckpointStore>(opt.checkpoint_dir);
        sched.SetArchive(store.get());
        for (JobState& s : store->LoadJobs()) sched.Resume(std::move(s), Now());
    }
    uint64_t saved_version = sched.version();
    double last_save = Now();
    const auto save = [&](double now) {
        if (!store) return;
        try {
            const auto t0 = Clock::now();
            const uint64_t bytes = store->Save(sched, now);
            spdlog::debug("checkpoint: {} film byte(s) in {:.3f} s", bytes,
                          std::chrono::duration<double>(Clock::now() - t0).count());
        } catch (const CheckpointError& e) {
            spdlog::error("checkpoint failed: {}", e.what());
        }
        saved_version = sched.version();
        last_save = now;
    };
    const auto take_outcomes = [&] {
        while (auto o = sched.TakeOutcome()) {
            if (store) store->Forget(o->plan.job.job_id);
            if (status) status->OnOutcome(*o);
        }
    };
    bool stopping = false;
    while (true) {
        const double now = Now();
        // No single message may end the coordinator: the scheduler turns the allocation
        // failures it can foresee into refusals and dropped flushes; this is the last
        // line.
        try {
            if (auto p = net.Receive(0.02)) sched.OnPacket(*p, Now());
            sched.Tick(Now());
            if (status) status->Update(sched, now);
        } catch (const std::bad_alloc&) {
            spdlog::error("out of memory handling a message; it was dropped");
        }
        take_outcomes();
        if (store && sched.version() != saved_version &&
            now - last_save >= opt.checkpoint_s)
            save(now);
        if (store && g_suspend_requested.load()) {
            save(now);
            spdlog::info("coordinator suspended: unfinished jobs are in {}",
                         store->dir());
            return 128 + SIGTERM;
        }
        if (g_stop_requested.load()) {
            // The first signal stops the running job (its final flushes are collected and
            // its client gets what is summed) and tells every queued client its job was
            // not run; a second one finishes the running job at once.
            g_stop_requested.store(false);
            const int sig = g_stop_signal.load();
            sched.Shutdown(now, std::string("the coordinator was stopped by ") +
                                    (sig == SIGTERM ? "SIGTERM" : "SIGINT"));
            stopping = true;
        }
        if (stopping && !sched.HasJob()) break;
    }
    Pump(net, sched, 0.2);  // let the last Result and JobEnds leave
    take_outcomes();
    if (store) save(Now());
    spdlog::info("coordinator stopped");
    const int sig = g_stop_signal.load();
    return sig ? 128 + sig : 0;
}

namespace {

// Where a submitted job is sent, and how long its client waits.
struct SubmitTarget {
    const std::string& coordinator;
    const std::string& curve_keys;
    double wait_s;  // give up after this much silence
    double hint_s;  // say what we are waiting for after this much silence
};

// What the client has heard from the coordinator, and when it last sent the Submit.
struct SubmitLink {
    double last_heard = Now(), last_sent = Now();
    bool heard = false, hinted = false;
};

// Say what we are waiting for, once, after a few seconds of silence.
void HintSilence(const SubmitTarget& to, SubmitLink& link, double now) {
    if (link.hinted || now - link.last_heard <= to.hint_s) return;
    link.hinted = true;
    if (!link.heard)
        spdlog::warn(
            "no answer from a coordinator at {} after {}: check the address, "
            "that "
            "a coordinator is running there and that it can be reached{}; "
            "waiting up to --wait-s {}",
            to.coordinator, FormatSeconds(to.hint_s),
            to.curve_keys.empty()
                ? ", and whether it uses CURVE (then give --curve-keys DIR)"
                : ", and that this client's key in " + to.curve_keys +
                      " is authorised there",
            FormatSeconds(to.wait_s));
    else
        spdlog::warn(
            "the coordinator at {} has been silent for {} (restarting?); "
            "waiting up to --wait-s {}",
            to.coordinator, FormatSeconds(to.hint_s), FormatSeconds(to.wait_s));
}

// A receive timed out: hint, give up after --wait-s, or send the Submit again.
void OnSubmitSilence(const SubmitTarget& to, SubmitLink& link, DealerTransport& net,
                     const std::string& submit) {
    constexpr double kResendS = 2;
    const double now = Now();
    HintSilence(to, link, now);
    if (now - link.last_heard > to.wait_s)
        throw std::runtime_error("no word from the coordinator at " + to.coordinator +
                                 " for " + FormatSeconds(to.wait_s) + " (--wait-s)");
    // Silence: the coordinator may have restarted. The same Submit from the same
    // identity is recognised (PROTOCOL.md, "Restart"), so sending it again is
    // safe.
    if (now - link.last_heard > kResendS && now - link.last_sent > kResendS) {
        net.Send(Packet{"", submit, "", false});
        link.last_sent = now;
    }
}

// Writes the job's result and returns the exit code; throws on a failed job.
int WriteSubmitResult(const msg::Result& r, const Packet& p, const OutputPlan& outputs,
                      const RenderJob& job) {
    if (!r.error.empty() && r.cancelled) {
        spdlog::error("{}", r.error);
        return kCancelledExit;
    }
    if (!r.error.empty()) throw std::runtime_error(r.error);
    FixedFilm film;
    if (!p.has_frame || !FixedFilm::FromFrame(p.frame_bytes(), int(r.width),
                                              int(r.height), r.iterations, film))
        throw std::runtime_error("the coordinator's result has a malformed pixel frame");
    nlohmann::json report = nlohmann::json::parse(r.report_json, nullptr, false);
    if (report.is_discarded()) report = nlohmann::json::object();
    report["scene"] = job.scene_path;
    const std::vector<std::string> written = WriteOutputs(outputs, film.ToFilm(), report);
    spdlog::info("job {}: {} iterations; wrote {}", r.job_id, r.iterations,
                 JoinPaths(written));
    if (report.contains("stopped_because") && report["stopped_because"].is_string() &&
        report["stopped_because"] != kTargetErrorReached)
        throw std::runtime_error(report["stopped_because"].get<std::string>() + " (the " +
                                 std::to_string(r.iterations) +
                                 " iteration(s) summed before were written)");
    if (r.cancelled) {
        spdlog::warn("job {} was cancelled: wrote its {} summed iteration(s)", r.job_id,
                     r.iterations);
        return kCancelledExit;
    }
    return r.interrupted ? 130 : 0;
}

// What a progress line shows of a Progress message.
ProgressFacts FactsOf(const msg::Progress& m) {
    ProgressFacts p;
    p.job_id = m.job_id;
    p.queued = m.state == "queued";
    p.done = m.done;
    p.asked = m.asked;
    p.budget_s = m.budget_s;
    p.elapsed_s = m.elapsed_s;
    p.it_per_s = m.it_per_s;
    p.eta_s = m.eta_s;
    return p;
}

}  // namespace

int RunSubmit(const std::string& coordinator, const RenderJob& job, double wait_s,
              const std::string& curve_keys, double hint_s,
              const std::string& client_id) {
    const OutputPlan outputs = PlanOutputs(job);  // before the job is sent
    JobPlan plan = MakeJobPlan(job);
    std::random_device rd;
    const std::string identity =
        !client_id.empty()
            ? "client-" + client_id
            : "client-" + std::to_string(getpid()) + "-" + std::to_string(rd());
    DealerTransport net(coordinator, identity, curve_keys);
    msg::Submit sub{plan.job, plan.iterations, plan.time_budget_s, plan.priority};
    sub.target_error = plan.target_error;
    sub.target_rmse = plan.target_rmse;
    sub.snapshot_at = plan.snapshot_at;
    sub.snapshot_dir = plan.snapshot_dir;
    const std::string submit = codec::Encode(msg::Message{0, sub});
    net.Send(Packet{"", submit, "", false});
    const SubmitTarget to{coordinator, curve_keys, wait_s, hint_s};
    SubmitLink link;
    ProgressPacer pacer = StderrPacer(job.progress, Now(), job.progress_s);
    uint64_t job_id = 0;
    while (true) {
        if (g_stop_requested.load()) {
            spdlog::warn(
                "interrupted: no longer waiting for job {} (it goes on at the "
                "coordinator)",
                job_id);
            return 128 + (g_stop_signal.load() ? g_stop_signal.load() : SIGINT);
        }
        auto p = net.Receive(0.1);
        if (!p) {
            OnSubmitSilence(to, link, net, submit);
            continue;
        }
        link.last_heard = Now();
        link.heard = true;
        link.hinted = false;
        msg::Message m;
        try {
            m = codec::Decode(p->header);
        } catch (const ProtocolError& e) {
            spdlog::warn("dropped a malformed message: {}", e.what());
            continue;
        }
        if (const auto* r = std::get_if<msg::Refusal>(&m.body))
            throw std::runtime_error("the coordinator refused the job: " + r->reason);
        if (const auto* a = std::get_if<msg::Accepted>(&m.body)) {
            if (a->job_id != job_id)
                spdlog::info("job {}{}", a->job_id,
                             a->resumed ? ": resumed from a checkpoint" : " accepted");
            job_id = a->job_id;
            continue;
        }
        if (const auto* pr = std::get_if<msg::Progress>(&m.body)) {
            if (pr->job_id == job_id && pacer.Due(Now())) PrintProgress(FactsOf(*pr));
            continue;
        }
        if (const auto* r = std::get_if<msg::Result>(&m.body))
            return WriteSubmitResult(*r, *p, outputs, job);
    }
}

int RunStatus(const std::string& coordinator, double timeout_s,
              const std::string& curve_keys) {
    DealerTransport net(coordinator, "status-" + std::to_string(getpid()), curve_keys);
    net.Send(Packet{"", codec::Encode(msg::Message{0, msg::StatusRequest{}}), "", false});
    const double until = Now() + timeout_s;
    while (Now() < until) {
        if (g_stop_requested.load()) return 128 + SIGINT;
        auto p = net.Receive(0.1);
        if (!p) continue;
        try {
            const msg::Message m = codec::Decode(p->header);
            if (const auto* s = std::get_if<msg::StatusReply>(&m.body)) {
                std::printf("%s\n", nlohmann::json::parse(s->json).dump(2).c_str());
                return 0;
            }
        } catch (const std::exception& e) {
            spdlog::warn("dropped a malformed message: {}", e.what());
        }
    }
    throw std::runtime_error(
        "no answer from a coordinator at " + coordinator + " within " +
        FormatSeconds(timeout_s) +
        " (--wait-s): check the address, that a coordinator is running "
        "there" +
        (curve_keys.empty() ? ", and whether it uses CURVE (--curve-keys)"
                            : ", and that this client's key is "
                              "authorised there"));
}

}  // namespace lumenfarm
