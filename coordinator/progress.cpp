// Progress lines (progress.h): the one format of `render` and `submit`.
#include "coordinator/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace lumenfarm {

std::string ProgressLine(const ProgressFacts& p) {
    char buf[256];
    std::string line = "progress: job=" + std::to_string(p.job_id) +
                       (p.queued ? " state=queued" : " state=running");
    if (p.asked > 0) {
        const double pct = 100.0 * double(p.done) / double(p.asked);
        std::snprintf(buf, sizeof(buf), " iterations=%llu/%llu (%.1f%%)",
                      (unsigned long long)p.done, (unsigned long long)p.asked, pct);
    } else {
        const double pct =
            p.budget_s > 0 ? std::min(100.0, 100.0 * p.elapsed_s / p.budget_s) : 0;
        std::snprintf(buf, sizeof(buf), " seconds=%.1f/%g (%.1f%%) iterations=%llu",
                      p.elapsed_s, p.budget_s, pct, (unsigned long long)p.done);
    }
    line += buf;
    std::snprintf(buf, sizeof(buf), " it/s=%.2f", p.it_per_s);
    line += buf;
    if (p.eta_s >= 0)
        line += " eta=" + std::to_string(int64_t(std::ceil(p.eta_s))) + "s";
    else
        line += " eta=?";
    if (p.error_estimate) {
        std::snprintf(buf, sizeof(buf), " error=%.4g", *p.error_estimate);
        line += buf;
    }
    return line;
}

ProgressPacer::ProgressPacer(bool enabled, double start, bool tty, double interval_s)
    : enabled_(enabled),
      interval_(interval_s > 0 ? interval_s
                : tty          ? 1.0
                               : 5.0),
      last_(start) {}

bool ProgressPacer::Due(double now) {
    if (!enabled_ || now - last_ < interval_) return false;
    last_ = now;
    return true;
}

ProgressPacer StderrPacer(bool enabled, double start, double interval_s) {
    return ProgressPacer(enabled, start, isatty(STDERR_FILENO) == 1, interval_s);
}

void PrintProgress(const ProgressFacts& p) {
    std::fprintf(stderr, "%s\n", ProgressLine(p).c_str());
    std::fflush(stderr);
}

}  // namespace lumenfarm
