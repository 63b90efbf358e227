// Coordinator checkpoints: the state of each unfinished job on disk, so that a
// coordinator killed mid-job (SIGKILL, a lost node, a Slurm preemption) resumes it on
// restart with
// `--checkpoint DIR` and gives the same image, bit for bit, as a run never interrupted.
//
// What a job needs to go on is small and exact: its plan (scene, hash, settings, stop
// rule, the client waiting for it), the done set of iteration indices, and the
// fixed-point sum of exactly those iterations (FixedFilm: 128-bit integers, so no
// rounding is lost by saving). Leases are not saved: every iteration not in the done set
// is simply handed out again, and since an iteration is a pure function of its index the
// redone work adds the same pixels. Work summed after the last checkpoint is redone the
// same way.
//
// Files in DIR: `job-<id>.lfck` per unfinished job, and `result-<id>.lfck` per finished
// job (its Result and film, kept so that a client that asks again after a restart gets
// its answer; the newest `kKeptResults` are kept). Each is written to a temporary name,
// flushed with fsync and renamed over the old one, so a reader sees the old file or the
// new one, never a torn one. Layout (all integers little-endian):
//
//   "LFCKPT01"  u64 n  JSON header (n bytes)  u64 k  k x (u64 size, bytes)  u64 FNV-1a 64
//
// where the checksum covers everything before it. A job's sections are its done set (bit
// i of word i/64), its whole sum (dense FixedFilm) and, since the error estimate, the
// second half-sum (dense; header field "half_b_iterations"): the first half is the whole
// minus it. A checkpoint without the third section (older ones) resumes with the
// estimate starting again. A file that fails any check (magic,
// sizes, checksum, a done set that disagrees with the film) is refused with
// CheckpointError naming the file, never half-used.
#pragma once

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "coordinator/scheduler.h"

namespace lumenfarm {

class CheckpointError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

// Writes `job` to `path` atomically (temporary file, fsync, rename).
void WriteJobCheckpoint(const std::string& path, const JobView& job);
// Reads and validates a job checkpoint. Throws CheckpointError.
JobState ReadJobCheckpoint(const std::string& path);

// A checkpoint folder: unfinished jobs and kept results (the scheduler's ResultArchive).
class CheckpointStore final : public ResultArchive {
  public:
    static constexpr size_t kKeptResults = 8;

    // Creates `dir` if needed. Throws CheckpointError if it cannot.
    explicit CheckpointStore(std::string dir);

    // The unfinished jobs found in the folder, in job id order. Unreadable files are
    // logged, renamed to *.bad and skipped.
    std::vector<JobState> LoadJobs();
    // Writes the checkpoints of the scheduler's jobs and removes those of jobs no longer
    // there. Returns the bytes written.
    uint64_t Save(const Scheduler& sched, double now);
    // Removes the checkpoint of a finished job.
    void Forget(uint64_t job_id);

    void Keep(const std::string& client, const msg::Result& result,
              std::string_view frame) override;
    bool Find(const std::string& client, msg::Result& result,
              std::string& frame) override;

    const std::string& dir() const { return dir_; }

  private:
    std::string JobPath(uint64_t job_id) const;
    std::string ResultPath(uint64_t job_id) const;

    std::string dir_;
    std::map<std::string, uint64_t>
        results_;  // client routing id -> kept result's job id
};

}  // namespace lumenfarm
