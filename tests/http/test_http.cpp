// The status page's parts without processes: the counters the scheduler keeps, what the
// publisher makes of them, the board's PNG cache, the metrics text, the address rules and
// the server's routes (on a loopback port). The real-process test with a browser and
// promtool is test_status_page.py.
#include <httplib.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/image_io.h"
#include "core/png_writer.h"
#include "http/farm_publisher.h"
#include "http/http_server.h"
#include "http/metrics_text.h"
#include "http/status_board.h"
#include "tests/coordinator/scheduler_harness.h"

using namespace lumenfarm;
using test::Farm;

namespace {

std::string PngOf(const Film& film) {
    std::string png;
    const std::vector<unsigned char> px = ToneMapSRGB8(film.MeanRGB());
    REQUIRE(EncodePNG(film.width(), film.height(), px.data(), png));
    return png;
}

std::string ReadFile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

}  // namespace

TEST_CASE("the preview PNG is the render's PNG, byte for byte", "[http]") {
    const Film film = test::Expected(5).ToFilm();
    const std::string path =
        (std::filesystem::temp_directory_path() / "lumenfarm-test-preview.png").string();
    WritePNG(path, ImageRGB{film.width(), film.height(), film.MeanRGB()});
    const std::string file = ReadFile(path);
    std::filesystem::remove(path);
    CHECK(file.size() > 8);
    CHECK(file == PngOf(film));
    std::string out = "x";
    CHECK_FALSE(EncodePNG(0, 0, nullptr, out));
    CHECK(out.empty());
}

TEST_CASE("the scheduler counts what /metrics reports", "[http][metrics]") {
    Farm f;
    f.SubmitCount(10);
    auto a = f.Join("A"), b = f.Join("B");
    f.RenderAndFlush(a, 1);
    const Packet dup = f.FlushPacket(a, {0});  // iteration 0 again: late or duplicate
    f.sched.OnPacket(dup, f.now);
    f.Pump(a);
    // A goes silent: after 3 missed heartbeats its leases are handed out again.
    f.Advance(4, {&b});
    for (int round = 0; round < 50 && f.sched.HasJob(); ++round) f.RenderAndFlush(b, 2);
    REQUIRE_FALSE(f.sched.HasJob());
    const FarmMetrics& m = f.sched.metrics();
    CHECK(m.jobs_submitted == 1);
    CHECK(m.jobs_done == 1);
    CHECK(m.jobs_failed == 0);
    CHECK(m.iterations_summed == 10);  // exactly once each, whatever was dropped
    CHECK(m.worker_iterations.at("A") + m.worker_iterations.at("B") == 10);
    CHECK(m.iterations_requeued >= 1);
    CHECK(m.sessions_timed_out == 1);
    CHECK(m.dropped.at("late_or_duplicate_flush") == 1);
    CHECK(m.frames_summed == m.flushes_accepted);
    CHECK(m.flush_bytes_received > 0);
    CHECK(m.receive_seconds >= 0);
}

TEST_CASE("the publisher's status, preview and metrics follow the scheduler",
          "[http][publisher]") {
    Farm f;
    StatusBoard board;
    FarmPublisher pub(board, PublisherConfig{0.0, 0.0, 5, 8});
    f.SubmitCount(6);
    auto a = f.Join("A"), b = f.Join("B");
    pub.Update(f.sched, f.now);
    CHECK(board.PreviewPng(1) == nullptr);  // nothing summed yet
    f.RenderAndFlush(a, 2);
    f.now += 1;
    pub.Update(f.sched, f.now);
    const nlohmann::json s = nlohmann::json::parse(board.status_json());
    REQUIRE(s["workers"].size() == 2);
    CHECK(s["workers"][0].contains("host"));
    CHECK(s["workers"][0]["iterations_per_s"].get<double>() > 0);  // A's 2 in 1 s
    CHECK(s["job"]["id"] == 1);
    CHECK(s["job"]["preview"] == "/jobs/1/preview.png");
    CHECK(s["previews"]["1"]["version"] == 2);
    const auto png = board.PreviewPng(1);
    REQUIRE(png);
    FixedFilm two(test::kW, test::kH);
    for (const uint64_t i : {0, 1})
        two.AddIteration(test::IterationFilm(i, test::kW, test::kH));
    CHECK(*png == PngOf(two.ToFilm()));
    const std::string metrics = board.metrics_text();
    CHECK(metrics.find("lumenfarm_iterations_summed_total 2\n") != std::string::npos);
    CHECK(metrics.find("lumenfarm_jobs{state=\"running\"} 1\n") != std::string::npos);
    CHECK(metrics.find("lumenfarm_workers{state=\"ready\"} 2\n") != std::string::npos);
    for (int round = 0; round < 50 && f.sched.HasJob(); ++round) {
        f.RenderAndFlush(a, 1);
        f.RenderAndFlush(b, 1);
    }
    const auto o = f.sched.TakeOutcome();
    REQUIRE(o);
    pub.OnOutcome(*o);
    pub.Update(f.sched, f.now);
    const nlohmann::json done = nlohmann::json::parse(board.status_json());
    CHECK(done["job"].is_null());
    REQUIRE(done["finished"].size() == 1);
    CHECK(done["finished"][0]["state"] == "done");
    CHECK(done["finished"][0]["preview"] == "/jobs/1/preview.png");
    CHECK(*board.PreviewPng(1) == PngOf(o->film.ToFilm()));  // what the client writes
}

TEST_CASE("a preview is encoded once per published image", "[http][board]") {
    StatusBoard board;
    const Film film = test::Expected(3).ToFilm();
    board.PublishPreview(7, 3, film.width(), film.height(), film.MeanRGB());
    const auto first = board.PreviewPng(7);
    REQUIRE(first);
    CHECK(board.PreviewPng(7) == first);  // the same cached bytes
    CHECK(board.encodes() == 1);
    const Film older = test::Expected(2).ToFilm();
    board.PublishPreview(7, 2, older.width(), older.height(), older.MeanRGB());
    CHECK(board.PreviewPng(7) == first);  // an older image is ignored
    const Film newer = test::Expected(4).ToFilm();
    board.PublishPreview(7, 4, newer.width(), newer.height(), newer.MeanRGB());
    CHECK(*board.PreviewPng(7) == PngOf(newer));
    CHECK(board.encodes() == 2);
    CHECK(board.PreviewPng(8) == nullptr);
    for (uint64_t id = 10; id < 10 + StatusBoard::kMaxPreviews; ++id)
        board.PublishPreview(id, 1, film.width(), film.height(), film.MeanRGB());
    CHECK(board.preview_version(7) == 0);  // the oldest job's image made room
    CHECK(board.preview_version(10) == 1);
}

TEST_CASE("the metrics text: every sample has its family's HELP and TYPE",
          "[http][metrics]") {
    FarmMetrics m;
    m.iterations_summed = 12;
    m.worker_iterations["odd \"name\"\\x\n"] = 12;
    m.dropped["malformed"] = 3;
    FarmGauges g;
    g.worker_rates["odd \"name\"\\x\n"] = 2.5;
    const std::string text = MetricsText(m, g);
    CHECK(text.find("lumenfarm_iterations_summed_total 12\n") != std::string::npos);
    CHECK(text.find("lumenfarm_dropped_messages_total{reason=\"malformed\"} 3\n") !=
          std::string::npos);
    CHECK(text.find("lumenfarm_dropped_messages_total{reason=\"out_of_memory\"} 0\n") !=
          std::string::npos);
    CHECK(
        text.find(
            "lumenfarm_worker_iterations_per_second{worker=\"odd \\\"name\\\"\\\\x\\n\"} "
            "2.5\n") != std::string::npos);
    std::istringstream lines(text);
    std::string line, family;
    std::set<std::string> typed;
    while (std::getline(lines, line)) {
        if (line.rfind("# TYPE ", 0) == 0) {
            family = line.substr(7, line.find(' ', 7) - 7);
            typed.insert(family);
            continue;
        }
        if (line.rfind("#", 0) == 0) continue;
        const std::string name = line.substr(0, line.find_first_of("{ "));
        CHECK(typed.count(name) == 1);
    }
    CHECK(typed.size() == 16);
}

TEST_CASE("status page addresses: HOST:PORT, loopback unless public", "[http][address]") {
    CHECK(ParseHttpAddress("127.0.0.1:8080").port == 8080);
    CHECK(ParseHttpAddress("localhost:0").host == "127.0.0.1");
    CHECK(ParseHttpAddress("[::1]:9").host == "::1");
    CHECK(IsLoopback(ParseHttpAddress("127.0.0.2:1")));
    CHECK(IsLoopback(ParseHttpAddress("[::1]:1")));
    CHECK_FALSE(IsLoopback(ParseHttpAddress("0.0.0.0:8080")));
    CHECK_FALSE(IsLoopback(ParseHttpAddress("192.168.1.2:8080")));
    CHECK_THROWS_WITH(ParseHttpAddress("8080"), Catch::Contains("HOST:PORT"));
    CHECK_THROWS_WITH(ParseHttpAddress("example.org:80"), Catch::Contains("IPv4"));
    CHECK_THROWS_WITH(ParseHttpAddress("127.0.0.1:65536"), Catch::Contains("0-65535"));
    CHECK_THROWS_WITH(ParseHttpAddress("127.0.0.1:8x"), Catch::Contains("0-65535"));
    CHECK_THROWS_WITH(ParseHttpAddress("127.0.0.1:"), Catch::Contains("0-65535"));
}

TEST_CASE("the server's routes on a loopback port", "[http][server]") {
    StatusBoard board;
    board.PublishText(R"({"workers":[]})", "# HELP x y\n# TYPE x gauge\nx 1\n");
    const Film film = test::Expected(2).ToFilm();
    board.PublishPreview(3, 2, film.width(), film.height(), film.MeanRGB());
    HttpServer server(board, ParseHttpAddress("127.0.0.1:0"));
    REQUIRE(server.port() > 0);
    CHECK(server.url() == "http://127.0.0.1:" + std::to_string(server.port()) + "/");
    httplib::Client client("127.0.0.1", server.port());
    const auto page = client.Get("/");
    REQUIRE(page);
    CHECK(page->status == 200);
    CHECK(page->get_header_value("Content-Type").rfind("text/html", 0) == 0);
    CHECK(page->body.find("/api/status") != std::string::npos);
    const auto status = client.Get("/api/status");
    REQUIRE(status);
    CHECK(status->body == R"({"workers":[]})");
    const auto metrics = client.Get("/metrics");
    REQUIRE(metrics);
    CHECK(
        metrics->get_header_value("Content-Type").rfind("text/plain; version=0.0.4", 0) ==
        0);
    const auto png = client.Get("/jobs/3/preview.png");
    REQUIRE(png);
    CHECK(png->status == 200);
    CHECK(png->body == PngOf(film));
    CHECK(client.Get("/jobs/4/preview.png")->status == 404);
    CHECK(client.Get("/jobs/x/preview.png")->status == 404);
    CHECK(client.Get("/elsewhere")->status == 404);
    // A second server cannot take the same port: a clear error, not a silent one.
    CHECK_THROWS_WITH(
        HttpServer(board, ParseHttpAddress("127.0.0.1:" + std::to_string(server.port()))),
        Catch::Contains("cannot listen on 127.0.0.1:"));
    const auto t0 = std::chrono::steady_clock::now();
    server.Stop();
    CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(3));
    CHECK_FALSE(client.Get("/"));
}
