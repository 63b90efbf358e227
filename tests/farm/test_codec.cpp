// The protocol layer: every message survives a round trip, bad bytes are refused with a
// reason, the pixel frame sums exactly in any grouping, and the content hash is FNV-1a 64.
#include <random>
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "fake_transport.h"
#include "proto/codec.h"
#include "proto/content_hash.h"
#include "proto/fixed_film.h"
#include "proto/lumenfarm.pb.h"

using namespace lumenfarm;

namespace {
msg::Job SomeJob() {
    msg::Job j;
    j.job_id = 7;
    j.scene_path = "/scenes/a.json";
    j.scene_hash = 0xfeedfacecafebeefull;
    j.settings.width = 64;
    j.settings.height = 48;
    j.settings.seed = 11;
    j.settings.max_depth = 9;
    return j;
}
}  // namespace

TEST_CASE("every message survives a round trip through the codec", "[codec]") {
    msg::Hello h;
    h.worker_name = "w1";
    h.build_version = "0.1.0";
    h.device.cores = {2, 3};
    h.device.numa_node = 0;
    h.device.threads = 2;
    h.max_credits = 2;
    h.pid = 42;
    const msg::Message m1 = codec::Decode(codec::Encode({5, h}));
    CHECK(m1.session == 5);
    const auto& h2 = std::get<msg::Hello>(m1.body);
    CHECK(h2.worker_name == "w1");
    CHECK(h2.device.cores == std::vector<uint32_t>{2, 3});
    CHECK(h2.device.threads == 2);
    CHECK(h2.pid == 42);

    const auto j2 = std::get<msg::Job>(codec::Decode(codec::Encode({0, SomeJob()})).body);
    CHECK(j2.scene_hash == 0xfeedfacecafebeefull);
    CHECK(j2.settings.width == 64);
    CHECK(j2.settings.seed == 11);
    CHECK(j2.settings.max_depth == 9);

    msg::Flush f;
    f.job_id = 7;
    f.iterations = {4, 9, 1};
    f.width = 64;
    f.height = 48;
    f.rays = 1000;
    f.final = true;
    const auto f2 = std::get<msg::Flush>(codec::Decode(codec::Encode({3, f})).body);
    CHECK(f2.iterations == f.iterations);
    CHECK(f2.rays == 1000);
    CHECK(f2.final);

    const auto r2 = std::get<msg::Refusal>(
        codec::Decode(codec::Encode({0, msg::Refusal{msg::RefusalCode::kHashMismatch, "x", 7}}))
            .body);
    CHECK(r2.code == msg::RefusalCode::kHashMismatch);
    CHECK(std::get<msg::Assign>(codec::Decode(codec::Encode({0, msg::Assign{7, {1, 2}}})).body)
              .iterations == std::vector<uint64_t>{1, 2});
}

TEST_CASE("malformed, oversized and out-of-range messages are refused", "[codec]") {
    CHECK_THROWS_AS(codec::Decode("\xff\xff\xff garbage"), ProtocolError);
    CHECK_THROWS_AS(codec::Decode(std::string(codec::kMaxHeaderBytes + 1, 'a')), ProtocolError);
    CHECK_THROWS_AS(codec::Decode(""), ProtocolError);  // no body

    wire::Envelope e;
    e.set_protocol(99);
    e.mutable_heartbeat();
    CHECK_THROWS_WITH(codec::Decode(e.SerializeAsString()), Catch::Contains("protocol version"));

    msg::Flush f;
    f.job_id = 1;
    f.width = 4;
    f.height = 4;
    f.iterations = {3, 3};
    CHECK_THROWS_WITH(codec::Decode(codec::Encode({1, f})), Catch::Contains("listed twice"));
    f.iterations = {FixedFilm::kMaxIterations};
    CHECK_THROWS_WITH(codec::Decode(codec::Encode({1, f})), Catch::Contains("out of range"));
    f.iterations = {};
    CHECK_THROWS_AS(codec::Decode(codec::Encode({1, f})), ProtocolError);
    f.iterations = {1};
    f.width = 0;
    CHECK_THROWS_AS(codec::Decode(codec::Encode({1, f})), ProtocolError);

    msg::Job j = SomeJob();
    j.settings.max_depth = 0;
    CHECK_THROWS_AS(codec::Decode(codec::Encode({0, j})), ProtocolError);
    e.Clear();
    e.set_protocol(msg::kProtocolVersion);
    e.mutable_job()->set_scene_path("/a.json");
    e.mutable_job()->mutable_settings()->set_algorithm("magic");
    CHECK_THROWS_WITH(codec::Decode(e.SerializeAsString()), Catch::Contains("magic"));
}

TEST_CASE("fixed-point films sum bit-identically in any grouping and order", "[codec]") {
    const int w = 5, h = 3;
    FixedFilm forward(w, h), grouped(w, h), a(w, h), b(w, h);
    for (uint64_t i = 0; i < 40; ++i) forward.AddIteration(test::IterationFilm(i, w, h));
    for (uint64_t i = 40; i-- > 0;) (i % 3 ? a : b).AddIteration(test::IterationFilm(i, w, h));
    grouped.Merge(b);
    grouped.Merge(a);
    CHECK(grouped.iterations() == 40);
    CHECK(grouped.sums() == forward.sums());

    // Against a plain double sum the difference is far below 1e-6 relative.
    Film dbl(w, h);
    for (uint64_t i = 0; i < 40; ++i) dbl.Merge(test::IterationFilm(i, w, h));
    const Film back = forward.ToFilm();
    for (size_t k = 0; k < dbl.sums().size(); ++k)
        CHECK(std::fabs(back.sums()[k] - dbl.sums()[k]) <= 1e-12 * std::fabs(dbl.sums()[k]));

    // The frame round-trips, and a wrong size or an impossible value is refused.
    FixedFilm parsed;
    REQUIRE(FixedFilm::FromFrame(forward.frame(), w, h, 40, parsed));
    CHECK(parsed.sums() == forward.sums());
    CHECK_FALSE(FixedFilm::FromFrame(forward.frame().substr(1), w, h, 40, parsed));
    CHECK_FALSE(FixedFilm::FromFrame(forward.frame(), w + 1, h, 40, parsed));
    std::string huge(FixedFilm::FrameBytes(w, h), '\x7f');
    CHECK_FALSE(FixedFilm::FromFrame(huge, w, h, 1, parsed));

    Film bad(w, h);
    bad.sums()[4] = std::numeric_limits<double>::quiet_NaN();
    FixedFilm c(w, h);
    CHECK_THROWS_AS(c.AddIteration(bad), std::invalid_argument);
    bad.sums()[4] = std::numeric_limits<double>::infinity();
    CHECK_THROWS_AS(c.AddIteration(bad), std::invalid_argument);
    bad.sums()[4] = 1e30;
    CHECK(c.AddIteration(bad) == 1);  // clamped to 2^32, counted
}

TEST_CASE("the content hash is FNV-1a 64 of the file's bytes", "[codec]") {
    CHECK(Fnv1a64("") == 0xcbf29ce484222325ull);
    CHECK(Fnv1a64("a") == 0xaf63dc4c8601ec8cull);
    CHECK(Fnv1a64("foobar") == 0x85944171f73967e8ull);
    CHECK(HashHex(0xaf63dc4c8601ec8cull) == "af63dc4c8601ec8c");
    CHECK_THROWS_WITH(HashFile("/nonexistent/x.json"), Catch::Contains("/nonexistent/x.json"));
}

TEST_CASE("fixed-point rounding is round-to-nearest-even of x 2^56 at every magnitude",
          "[codec]") {
    // The fast conversion must equal the plain libm one: nearbyint(ldexp(x, 56)) as Int128.
    std::mt19937_64 rng(56);
    std::uniform_real_distribution<double> mant(-1, 1);
    std::uniform_int_distribution<int> expo(-70, 31);
    lumenfarm::Film one(64, 64);
    std::vector<double> values;
    for (size_t i = 0; i < one.sums().size(); ++i) {
        double x = std::ldexp(mant(rng), expo(rng));
        if (i % 97 == 0) x = std::ldexp(double(int64_t(rng() % 1000)) + 0.5, -56);  // exact ties
        if (i % 101 == 0) x = std::ldexp(1.0, 31) * (i % 2 ? -1 : 1);              // huge
        one.sums()[i] = x;
        values.push_back(x);
    }
    lumenfarm::FixedFilm sum(64, 64);
    sum.AddIteration(one);
    for (size_t i = 0; i < values.size(); ++i) {
        const lumenfarm::Int128 want =
            lumenfarm::Int128(std::nearbyint(std::ldexp(values[i], lumenfarm::FixedFilm::kFractionBits)));
        INFO("value " << values[i]);
        CHECK((sum.sums()[i] == want));
    }
}
