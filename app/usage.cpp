// The usage texts (usage.h), one block per verb.
#include "app/usage.h"

#include <cstring>
#include <iterator>

namespace lumenfarm {

namespace {

constexpr const char* kFarmFlags =
    R"(farm flags: --heartbeat-ms MS (1000) --lease-ms MS (60000) --flush-ms MS (1000)
            --credits C (2) --drain-s S (30) --refused-s S (10) --ready-s S (120)
            --memory-budget-mib M (what the machine has)
--lease-ms bounds one iteration, counted from when the worker can start it; --drain-s how
long a stop waits for final flushes after a draining worker's last progress; --refused-s how
long a job that every connected worker refused waits for another before it fails (the next
job then runs); --ready-s how long `render --workers` waits for its first ready worker.
)";

struct Verb {
    const char* name;
    const char* usage;
    bool farm_flags;
};

constexpr Verb kVerbs[] = {
    {"render",
     R"(usage: lumenfarm render SCENE.json [--algo pt|bpt|vcm] [--iterations N | --time SECONDS]
                   [--width W --height H] [--seed S] [--max-depth D] [--rr-depth D]
                   [--radius R] [--alpha A]
                   [--workers N | --devices LIST:LIST... | --in-process] [--threads T]
                   [--out|-o IMAGE.exr|.png] [--report REPORT.json] [--no-progress]
                   [--progress-s S] [--http HOST:PORT [--public]] [farm flags]
                   [--target-error E [--target-rmse]]
                   [--snapshot-at T1,T2,...|pow2:K --snapshot-dir DIR]

Renders SCENE.json and writes IMAGE.exr (linear RGB, mean radiance), a tone-mapped PNG
beside it and a JSON report (--out IMAGE.png: the PNG only); every output is checked before
the render starts. Without a stop rule it renders 64 iterations. By default it starts a
local coordinator and one worker process per NUMA node; --workers N splits the allowed
cores into N devices (--threads T threads each); --devices 0-2:3 runs one worker per
colon-separated core list (devices of unequal size); --workers 0 or --in-process renders in
this process. SIGINT/SIGTERM stop after the current iteration(s) and write what is summed.
--target-error E stops once the live error estimate (from two half-sums of the iterations)
is below E: its relative MSE (eps 0.01), or its RMSE with --target-rmse; with --iterations
or --time, whichever comes first. --snapshot-at writes the running image at those seconds
since the job's start (pow2:K: 1, 2, 4, ..., 2^K) into --snapshot-dir as snapshot-NNN.exr,
listed in snapshots.json (for submit: a path on the coordinator's machine).
--algo also takes lt (light tracing) and bpm (merging only), the pure modes of VCM.
--radius is the VCM merge radius of the first iteration as a fraction of the scene's
bounding radius (default 0.003); --alpha its reduction rate (default 0.75).
Progress lines on stderr (README "Progress"), once a second on a terminal, every 5 s
otherwise (--progress-s S: every S s; --no-progress: none):
progress: job=ID state=running iterations=D/N (P%) it/s=R eta=Ts
--http HOST:PORT: the farm's status page while it renders (see `coordinator`); not with
--in-process.
)",
     true},
    {"coordinator",
     R"(usage: lumenfarm coordinator [--bind ADDR] [--public] [--checkpoint DIR [--checkpoint-s S]]
                   [--curve-keys DIR] [--assets PATH] [--http HOST:PORT] [farm flags]

Binds ADDR (default tcp://127.0.0.1:5555; a non-loopback address needs --public) and
renders the jobs that `submit` sends with the workers that connect, one at a time: highest
--priority first, first come first served within one priority; a running job is never
preempted. `jobs` lists them, `cancel` ends one.
--checkpoint DIR: write each unfinished job (its exact sums and done set) to DIR every
--checkpoint-s S (5) and resume the jobs found there on start; SIGTERM then writes them and
exits without finishing (SIGINT still finishes the job with what is summed).
--curve-keys DIR: ZeroMQ CURVE. The coordinator uses DIR/coordinator.key and admits only the
public keys in DIR/authorized/*.pub (workers and clients, `jobs` and `cancel` included).
--assets PATH: where it finds the files of a job's manifest (the scene's folder first, then
these colon-separated folders; default LUMENFARM_ASSETS), which it must read to take the
job and serves to workers that lack them (README "Farm", PROTOCOL.md "Assets").
--http HOST:PORT: serve a status page with live previews on http://HOST:PORT/, its data on
/api/status, job ID's image on /jobs/ID/preview.png and Prometheus metrics on /metrics
(HOST an IPv4 address, [IPv6] or localhost; PORT 0: any free port, logged); a non-loopback
HOST needs --public. No authentication: keep it on loopback or behind a proxy.
)",
     true},
    {"worker",
     R"(usage: lumenfarm worker --connect ADDR [--cores LIST | --numa-node K] [--threads T]
                   [--name NAME] [--credits C] [--curve-keys DIR] [--assets PATH]
                   [--serve DIR[:DIR...]] [--memory-budget-mib M] [--stop-s S]
                   [--cache DIR] [--fetch-stall-s S]

Binds to one device (default: the first NUMA node's allowed cores) and serves the
coordinator at ADDR, reconnecting with back-off.
--serve DIRS: the only folders whose files (scene, meshes, textures) it opens (default: the
job's scene folder and the folders of --assets or LUMENFARM_ASSETS); every input must be a
regular file (scenes at most 64 MiB, assets 2 GiB), else the worker refuses the job and sits
it out. --memory-budget-mib M: a job whose buffers need more is refused. --stop-s S (10): on
SIGINT/SIGTERM how long to wait for the iteration in hand and the final flush.
--curve-keys DIR: uses DIR/coordinator.pub and its DIR/client.key, DIR/client.pub.
A job's files that it lacks, or has with other bytes, are fetched from the coordinator by
SHA-256 into --cache DIR (default $XDG_CACHE_HOME/lumenfarm or ~/.cache/lumenfarm), each
checked again before use; --fetch-stall-s S (30): a fetch with no chunk for S s refuses the
job.
)",
     false},
    {"submit",
     R"(usage: lumenfarm submit --coordinator ADDR SCENE.json [render flags] [--out|-o IMAGE.exr]
                   [--priority P] [--no-progress] [--progress-s S] [--wait-s S] [--hint-s S]
                   [--curve-keys DIR] [--client-id ID]

Sends the job and waits for its result. --priority P (0, in [-1000, 1000]): higher runs
first; within one priority, first come first served; a running job is not preempted.
While it waits it prints progress lines on stderr (once a second on a terminal, every 5 s
otherwise; --progress-s S: every S s; --no-progress: none): progress: job=ID state=queued|running iterations=D/N (P%)
it/s=R eta=Ts. While the coordinator is silent it sends the job again every 2 s (a
restarted coordinator recognises it) and gives up after --wait-s S (60) of silence; after
--hint-s S (5) of silence it says what it waits for. Render flags: --algo --iterations --time
--width --height --seed --max-depth --rr-depth --radius --alpha --report. Exit 3 when the job
was cancelled (`lumenfarm cancel`; what was summed is written).
--client-id ID (letters, digits, '.', '_', '-'; at most 64) names the client to the
coordinator, so that a submit started again with the same ID (a requeued batch job) gets
its job back from a checkpointed coordinator instead of starting a second one.
Before sending, it lists the scene and every file it names (found in the scene's folder,
then LUMENFARM_ASSETS) with its SHA-256; a missing one is an error naming it.
)",
     false},
    {"jobs",
     R"(usage: lumenfarm jobs --coordinator ADDR [--json] [--wait-s S] [--curve-keys DIR]

Lists the coordinator's jobs on stdout: the running one, the queued ones in the order they
will run, then the last finished ones (newest first): id, state (queued, running, done,
failed, cancelled), priority, iterations done/asked (or seconds of the time budget), it/s,
ETA, error estimate where one exists, and the client. --json: the JSON document (PROTOCOL.md,
"Job control"). --wait-s S (5): how long to wait for the answer.
)",
     false},
    {"cancel",
     R"(usage: lumenfarm cancel ID --coordinator ADDR [--wait-s S] [--curve-keys DIR]

Cancels job ID: a queued one is removed and its client told; a running one stops like a
stop request (the final flushes are collected) and its client gets the partial result,
marked cancelled, with the exact iteration count. Cancelling a stopping job again finishes
it at once. Exit 0 when done, 1 when there is no such queued or running job.
)",
     false},
    {"status",
     R"(usage: lumenfarm status --coordinator ADDR [--wait-s S] [--curve-keys DIR]

Prints the coordinator's status JSON on stdout (workers, the running job). --wait-s S (5).
)",
     false},
    {"keygen", R"(usage: lumenfarm keygen DIR [--name NAME]

Writes a CURVE key pair DIR/NAME.key, DIR/NAME.pub (default NAME: client; `--name
coordinator` also makes DIR/authorized/). Authorise a client by copying its client.pub into
the coordinator's authorized/ as NAME.pub.
)",
     false},
    {"study", R"(usage: lumenfarm study PLAN.json --out DIR [--references DIR] [--dry-run]

Runs the experiment plan PLAN.json (docs/study.md) with this binary's own `render` as child
processes, one progress line per run with the time left, and writes DIR/runs.csv,
DIR/errors.csv and the plots (tools/plot_study.py, python3-matplotlib). References are
cached in --references DIR (default: the plan's reference.dir, else DIR/../references).
--dry-run checks the plan, prints the runs planned and their budgets, renders nothing.
SIGINT/SIGTERM stop after the run in hand and keep the CSVs written so far.
)",
     false},
    {"compare", R"(usage: lumenfarm compare IMAGE.exr REFERENCE.exr [--json]

Prints the RMSE, the relative MSE (eps 0.01) and the largest absolute difference of IMAGE
against REFERENCE over every pixel and channel (--json: one JSON object).
)",
     false},
    {"help", R"(usage: lumenfarm help [VERB]

Prints VERB's usage (every verb's without one). `lumenfarm VERB --help` and `-h` do too.
)",
     false},
};

constexpr const char* kCommon = R"(
lumenfarm --version prints the version. Logs go to stderr, data (status, jobs, reports) to
stdout or files.
Exit codes: 0 done; 1 error; 2 bad command line; 3 `submit` whose job was cancelled; 130
after SIGINT, 143 after SIGTERM (and `submit` 130 when its job was stopped with part of it
summed).
)";

}  // namespace

const char* VerbUsage(const std::string& verb) {
    static std::string texts[std::size(kVerbs)];
    for (size_t i = 0; i < std::size(kVerbs); ++i) {
        if (verb != kVerbs[i].name) continue;
        if (texts[i].empty())
            texts[i] = std::string(kVerbs[i].usage) +
                       (kVerbs[i].farm_flags ? std::string("\n") + kFarmFlags : "");
        return texts[i].c_str();
    }
    return nullptr;
}

std::string FullUsage() {
    std::string out;
    for (const Verb& v : kVerbs) out += std::string(VerbUsage(v.name)) + "\n";
    return out + kCommon;
}

const char* VerbNames() {
    return "render coordinator worker submit jobs cancel status keygen study compare "
           "help";
}

}  // namespace lumenfarm
