// Progress lines: what `render` and `submit` print while a job runs, for people and for
// farm software that parses them (README "Progress"). One plain line, key=value fields:
//
//   progress: job=3 state=running iterations=120/1024 (11.7%) it/s=4.10 eta=220s
//   progress: job=3 state=running seconds=12.0/60 (20.0%) iterations=49 it/s=4.10 eta=48s
//
// `eta=?` while unknown, `state=queued` while the job waits, and ` error=E` at the end
// once an error estimate exists. job=0 is the in-process render. The lines go to stderr,
// at most once a second when stderr is a terminal and every 5 s otherwise.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace lumenfarm {

struct ProgressFacts {
    uint64_t job_id = 0;
    bool queued = false;
    uint64_t done = 0, asked = 0;  // asked 0: a time budget
    double budget_s = 0, elapsed_s = 0, it_per_s = 0;
    double eta_s = -1;  // < 0: unknown
    std::optional<double> error_estimate;
};

// The line, without its newline.
std::string ProgressLine(const ProgressFacts& p);

// Says when the next line is due: every `interval` seconds (1 on a terminal, 5 else),
// the first one an interval after the start.
class ProgressPacer {
  public:
    ProgressPacer(bool enabled, double start, bool tty, double interval_s = 0);
    // Says so and restarts the interval when a line is due at `now`.
    bool Due(double now);
    double interval() const { return interval_; }

  private:
    bool enabled_;
    double interval_, last_;
};

// A pacer for stderr: every `interval_s` seconds, or (0) as isatty(stderr) says.
ProgressPacer StderrPacer(bool enabled, double start, double interval_s = 0);
// Prints the line on stderr.
void PrintProgress(const ProgressFacts& p);

}  // namespace lumenfarm
