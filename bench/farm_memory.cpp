// The coordinator's memory under load: a real `lumenfarm coordinator` on a loopback
// socket, one client submitting a WxH job, and N fake workers (DEALER sockets in this
// process that speak the protocol but render nothing) flushing full-size frames as fast
// as their flush credit allows. Reports the coordinator's peak RSS (VmHWM) after a first
// and after all flushes: credits bound the flushes in flight (one per worker), so the
// peak must not grow with the number of flushes. Exits 1 if the stated bound is exceeded.
//
//   bench_farm_memory [--workers N] [--flushes K] [--width W --height H]
//
// Bound (PROTOCOL.md, "Memory"): base + (N + 5) * F, F = W * H * 48 bytes (the largest
// frame, every block wide, which is what these workers send): the job's sum as the error
// estimate's two halves (2 F, and F of 64-bit staging sums), at most one frame per worker
// queued in ZeroMQ, and the one being received (the ZeroMQ message, kept as the packet's
// frame), and the result frame being sent to the client.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "net/dealer_transport.h"
#include "proto/codec.h"
#include "proto/content_hash.h"
#include "proto/fixed_film.h"

using namespace lumenfarm;

namespace {

using Clock = std::chrono::steady_clock;

uint64_t StatusKiB(pid_t pid, const char* key) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    while (std::getline(in, line))
        if (line.rfind(key, 0) == 0) return std::stoull(line.substr(std::strlen(key)));
    return 0;
}

struct FakeWorker {
    std::unique_ptr<DealerTransport> net;
    uint64_t session = 0, job = 0;
    std::vector<uint64_t> assigned;
    bool awaiting_ack = false, ended = false;
    uint64_t flushes = 0;
};

}  // namespace

int main(int argc, char** argv) {
    int workers = 16, width = 1024, height = 768;
    uint64_t flushes = 256;
    for (int i = 1; i + 1 < argc; i += 2) {
        const std::string a = argv[i];
        if (a == "--workers")
            workers = std::stoi(argv[i + 1]);
        else if (a == "--flushes")
            flushes = std::stoull(argv[i + 1]);
        else if (a == "--width")
            width = std::stoi(argv[i + 1]);
        else if (a == "--height")
            height = std::stoi(argv[i + 1]);
        else {
            std::fprintf(stderr, "unknown option %s\n", a.c_str());
            return 2;
        }
    }
    const std::string sock = "/tmp/lf_mem_" + std::to_string(getpid()) + ".sock";
    const std::string addr = "ipc://" + sock;
    const pid_t coord = fork();
    if (coord == 0) {
        const int fd = open("/dev/null", O_WRONLY);
        dup2(fd, 1);
        dup2(fd, 2);
        execl(LUMENFARM_BIN, "lumenfarm", "coordinator", "--bind", addr.c_str(),
              "--heartbeat-ms", "1000", "--lease-ms", "60000",
              static_cast<char*>(nullptr));
        _exit(127);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const uint64_t base_kib = StatusKiB(coord, "VmRSS:");

    // The job: the Cornell box at WxH; the fake workers never load it.
    const std::string scene = std::string(LUMENFARM_SCENES) + "/cornell-box.json";
    msg::Submit sub;
    sub.job.scene_path = scene;
    sub.job.scene_hash = HashFile(scene);
    sub.job.settings.width = width;
    sub.job.settings.height = height;
    sub.iterations = flushes;
    DealerTransport client(addr, "memory-client");
    client.Send(Packet{"", codec::Encode({0, sub}), "", false});

    // The frame of one iteration whose every value is v.
    const auto uniform_frame = [&](double v) {
        Film f(width, height);
        std::fill(f.sums().begin(), f.sums().end(), v);
        f.AddIterations(1);
        FixedFilm fixed(width, height);
        fixed.AddIteration(f);
        return fixed.Frame();
    };
    // Every value 1000.0: a valid frame of the largest kind (every block wide, 48 bytes
    // per pixel: 1000 * 2^56 does not fit 64 bits).
    const std::string frame = uniform_frame(1000.0);
    const double F = double(frame.size());
    // The first flush is narrow (every value 1.0), so the coordinator's 64-bit staging
    // sums exist for all the wide ones after it.
    const std::string narrow = uniform_frame(1.0);

    std::vector<FakeWorker> ws(static_cast<size_t>(workers));
    for (int k = 0; k < workers; ++k) {
        ws[size_t(k)].net =
            std::make_unique<DealerTransport>(addr, "fake-" + std::to_string(k));
        msg::Hello h;
        h.worker_name = "fake-" + std::to_string(k);
        h.device.threads = 1;
        h.max_credits = 1;
        ws[size_t(k)].net->Send(Packet{"", codec::Encode({0, h}), "", false});
    }
    const auto t0 = Clock::now();
    uint64_t sent = 0, hwm_first = 0, received_result = 0;
    bool done = false;
    while (!done && Clock::now() - t0 < std::chrono::seconds(300)) {
        bool busy = false;
        for (FakeWorker& w : ws) {
            while (auto p = w.net->Receive(0)) {
                busy = true;
                const msg::Message m = codec::Decode(p->header);
                if (const auto* wel = std::get_if<msg::Welcome>(&m.body))
                    w.session = wel->session;
                if (const auto* j = std::get_if<msg::Job>(&m.body)) {
                    w.job = j->job_id;
                    w.net->Send(
                        Packet{"", codec::Encode({w.session, msg::JobReady{w.job, 0}}),
                               "", false});
                }
                if (const auto* a = std::get_if<msg::Assign>(&m.body))
                    w.assigned.insert(w.assigned.end(), a->iterations.begin(),
                                      a->iterations.end());
                if (std::holds_alternative<msg::FlushAck>(m.body)) w.awaiting_ack = false;
                if (std::holds_alternative<msg::JobEnd>(m.body)) w.ended = true;
            }
            if (w.session && !w.awaiting_ack && !w.assigned.empty()) {
                const uint64_t i = w.assigned.front();
                w.assigned.erase(w.assigned.begin());
                w.net->Send(Packet{"",
                                   codec::Encode({w.session, msg::Rendered{w.job, i, 0}}),
                                   "", false});
                msg::Flush f;
                f.job_id = w.job;
                f.iterations = {i};
                f.width = uint32_t(width);
                f.height = uint32_t(height);
                w.net->Send(Packet{"", codec::Encode({w.session, f}),
                                   sent == 0 ? narrow : frame, true});
                w.awaiting_ack = true;
                ++w.flushes;
                ++sent;
                busy = true;
                if (sent == uint64_t(workers) * 2) hwm_first = StatusKiB(coord, "VmHWM:");
            }
        }
        if (auto p = client.Receive(busy ? 0 : 0.002)) {
            const msg::Message m = codec::Decode(p->header);
            if (const auto* r = std::get_if<msg::Result>(&m.body)) {
                received_result = r->iterations;
                done = true;
            }
        }
    }
    const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    const uint64_t hwm_end = StatusKiB(coord, "VmHWM:");
    kill(coord, SIGKILL);
    waitpid(coord, nullptr, 0);
    unlink(sock.c_str());

    const double mib = 1024.0 * 1024.0;
    const double bound = 64 * mib + (workers + 5) * F;
    std::printf(
        "workers,width,height,flushes,seconds,frame_MiB,base_RSS_MiB,"
        "peak_RSS_after_%d_flushes_MiB,peak_RSS_end_MiB,bound_MiB\n",
        workers * 2);
    std::printf("%d,%d,%d,%llu,%.2f,%.1f,%.1f,%.1f,%.1f,%.1f\n", workers, width, height,
                static_cast<unsigned long long>(sent), secs, F / mib, base_kib / 1024.0,
                hwm_first / 1024.0, hwm_end / 1024.0, bound / mib);
    if (received_result != flushes) {
        std::fprintf(stderr, "the job did not finish: %llu of %llu iterations\n",
                     static_cast<unsigned long long>(received_result),
                     static_cast<unsigned long long>(flushes));
        return 1;
    }
    if (double(hwm_end) * 1024 > bound) {
        std::fprintf(stderr, "coordinator peak RSS over the bound\n");
        return 1;
    }
    return 0;
}
