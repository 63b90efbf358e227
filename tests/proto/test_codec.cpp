// The protocol layer: every message survives a round trip, bad bytes are refused with a
// reason, the pixel frame sums exactly in any grouping, and the content hash is
// FNV-1a 64.
#include <tbb/task_arena.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "core/integrator.h"
#include "proto/codec.h"
#include "proto/content_hash.h"
#include "proto/fixed_film.h"
#include "proto/lumenfarm.pb.h"
#include "tests/common/fake_transport.h"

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
    f.convert_seconds = 0.25;
    f.pack_seconds = 0.125;
    f.wait_seconds = 2;
    const auto f2 = std::get<msg::Flush>(codec::Decode(codec::Encode({3, f})).body);
    CHECK(f2.iterations == f.iterations);
    CHECK(f2.rays == 1000);
    CHECK(f2.final);
    CHECK(f2.convert_seconds == 0.25);
    CHECK(f2.pack_seconds == 0.125);
    CHECK(f2.wait_seconds == 2);

    const auto r2 = std::get<msg::Refusal>(
        codec::Decode(
            codec::Encode({0, msg::Refusal{msg::RefusalCode::kHashMismatch, "x", 7}}))
            .body);
    CHECK(r2.code == msg::RefusalCode::kHashMismatch);
    CHECK(std::get<msg::Assign>(
              codec::Decode(codec::Encode({0, msg::Assign{7, {1, 2}}})).body)
              .iterations == std::vector<uint64_t>{1, 2});
}

TEST_CASE("malformed, oversized and out-of-range messages are refused", "[codec]") {
    CHECK_THROWS_AS(codec::Decode("\xff\xff\xff garbage"), ProtocolError);
    CHECK_THROWS_AS(codec::Decode(std::string(codec::kMaxHeaderBytes + 1, 'a')),
                    ProtocolError);
    CHECK_THROWS_AS(codec::Decode(""), ProtocolError);  // no body

    wire::Envelope e;
    e.set_protocol(99);
    e.mutable_heartbeat();
    CHECK_THROWS_WITH(codec::Decode(e.SerializeAsString()),
                      Catch::Contains("protocol version"));

    msg::Flush f;
    f.job_id = 1;
    f.width = 4;
    f.height = 4;
    f.iterations = {3, 3};
    CHECK_THROWS_WITH(codec::Decode(codec::Encode({1, f})),
                      Catch::Contains("listed twice"));
    f.iterations = {FixedFilm::kMaxIterations};
    CHECK_THROWS_WITH(codec::Decode(codec::Encode({1, f})),
                      Catch::Contains("out of range"));
    f.iterations = {};
    CHECK_THROWS_AS(codec::Decode(codec::Encode({1, f})), ProtocolError);
    f.iterations = {1};
    // The durations a worker reports are checked: NaN, infinite or negative is refused.
    for (const double bad : {std::numeric_limits<double>::quiet_NaN(),
                             std::numeric_limits<double>::infinity(), -1.0}) {
        msg::Flush g = f;
        g.convert_seconds = bad;
        CHECK_THROWS_WITH(codec::Decode(codec::Encode({1, g})),
                          Catch::Contains("convert_seconds"));
        g = f;
        g.pack_seconds = bad;
        CHECK_THROWS_WITH(codec::Decode(codec::Encode({1, g})),
                          Catch::Contains("pack_seconds"));
        g = f;
        g.wait_seconds = bad;
        CHECK_THROWS_WITH(codec::Decode(codec::Encode({1, g})),
                          Catch::Contains("wait_seconds"));
        g = f;
        g.render_seconds = bad;
        CHECK_THROWS_WITH(codec::Decode(codec::Encode({1, g})),
                          Catch::Contains("render_seconds"));
    }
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
    for (uint64_t i = 40; i-- > 0;)
        (i % 3 ? a : b).AddIteration(test::IterationFilm(i, w, h));
    grouped.Merge(b);
    grouped.Merge(a);
    CHECK(grouped.iterations() == 40);
    CHECK(grouped.sums() == forward.sums());

    // Against a plain double sum the difference is far below 1e-6 relative.
    Film dbl(w, h);
    for (uint64_t i = 0; i < 40; ++i) dbl.Merge(test::IterationFilm(i, w, h));
    const Film back = forward.ToFilm();
    for (size_t k = 0; k < dbl.sums().size(); ++k)
        CHECK(std::fabs(back.sums()[k] - dbl.sums()[k]) <=
              1e-12 * std::fabs(dbl.sums()[k]));

    // The frame round-trips, and a wrong size or an impossible value is refused.
    FixedFilm parsed;
    REQUIRE(FixedFilm::FromFrame(forward.Frame(), w, h, 40, parsed));
    CHECK(parsed.sums() == forward.sums());
    CHECK_FALSE(FixedFilm::FromFrame(forward.Frame().substr(1), w, h, 40, parsed));
    CHECK_FALSE(FixedFilm::FromFrame(forward.Frame(), w + 1, h, 40, parsed));
    std::string huge(FixedFilm::MaxFrameBytes(w, h), '\x7f');
    CHECK_FALSE(FixedFilm::FromFrame(huge, w, h, 1, parsed));
    // The dense layout of checkpoints too.
    REQUIRE(FixedFilm::FromDense(forward.dense(), w, h, 40, parsed));
    CHECK(parsed.sums() == forward.sums());
    CHECK_FALSE(FixedFilm::FromDense(forward.dense().substr(16), w, h, 40, parsed));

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
    CHECK_THROWS_WITH(HashFile("/nonexistent/x.json"),
                      Catch::Contains("/nonexistent/x.json"));
}

TEST_CASE("fixed-point rounding is round-to-nearest-even of x 2^56 at every magnitude",
          "[codec]") {
    // The fast conversion must equal the plain libm one: nearbyint(ldexp(x, 56)) as
    // Int128.
    std::mt19937_64 rng(56);
    std::uniform_real_distribution<double> mant(-1, 1);
    std::uniform_int_distribution<int> expo(-70, 31);
    lumenfarm::Film one(64, 64);
    std::vector<double> values;
    for (size_t i = 0; i < one.sums().size(); ++i) {
        double x = std::ldexp(mant(rng), expo(rng));
        if (i % 97 == 0)
            x = std::ldexp(double(int64_t(rng() % 1000)) + 0.5, -56);  // exact ties
        if (i % 101 == 0) x = std::ldexp(1.0, 31) * (i % 2 ? -1 : 1);  // huge
        one.sums()[i] = x;
        values.push_back(x);
    }
    lumenfarm::FixedFilm sum(64, 64);
    sum.AddIteration(one);
    // The worker's parallel pass rounds the same, in its narrow (|x| < 2^7) and wide
    // paths. Both versions of the narrow path (vector where the CPU has it, scalar) are
    // checked.
    lumenfarm::FlushFilm flush(64, 64), scalar(64, 64);
    scalar.set_vectorized(false);
    tbb::task_arena arena(2);
    lumenfarm::Film copy = one;
    flush.AddIterationAndClear(one, arena);
    scalar.AddIterationAndClear(copy, arena);
    CHECK(scalar.ToFixed().sums() == flush.ToFixed().sums());
    const lumenfarm::FixedFilm fused = flush.ToFixed();
    for (size_t i = 0; i < values.size(); ++i) {
        const lumenfarm::Int128 want = lumenfarm::Int128(
            std::nearbyint(std::ldexp(values[i], lumenfarm::FixedFilm::kFractionBits)));
        INFO("value " << values[i]);
        CHECK((sum.sums()[i] == want));
        CHECK((fused.sums()[i] == want));
        CHECK(one.sums()[i] == 0);
    }

    // Values below 2^7 keep every block narrow: the narrow paths round the same. 65x63x3
    // = 12285 values, so the last block ends in a part the vector loop leaves to scalar
    // code.
    lumenfarm::Film small(65, 63);
    std::uniform_int_distribution<int> small_expo(-70, 6);
    std::vector<double> xs;
    for (size_t i = 0; i < small.sums().size(); ++i) {
        double x = std::ldexp(mant(rng), small_expo(rng));
        if (i % 89 == 0)
            x = std::ldexp(double(int64_t(rng() % 1000)) - 499.5, -56);  // ties
        if (i + 1 == small.sums().size()) x = std::ldexp(2.5, -56);  // a tie in the tail
        small.sums()[i] = x;
        xs.push_back(x);
    }
    lumenfarm::Film small_copy = small;
    lumenfarm::FlushFilm vec(65, 63), sca(65, 63);
    sca.set_vectorized(false);
    vec.AddIterationAndClear(small, arena);
    sca.AddIterationAndClear(small_copy, arena);
    CHECK(vec.wide_blocks() == 0);
    CHECK(sca.wide_blocks() == 0);
    const lumenfarm::FixedFilm v_sums = vec.ToFixed(), s_sums = sca.ToFixed();
    for (size_t i = 0; i < xs.size(); ++i) {
        const lumenfarm::Int128 want = lumenfarm::Int128(
            std::nearbyint(std::ldexp(xs[i], lumenfarm::FixedFilm::kFractionBits)));
        INFO("value " << xs[i]);
        CHECK((v_sums.sums()[i] == want));
        CHECK((s_sums.sums()[i] == want));
        CHECK(small.sums()[i] == 0);
        CHECK(small_copy.sums()[i] == 0);
    }
}

namespace {
// A film whose value k is v(k) in every channel, as one iteration.
template <class F>
Film ValueFilm(int w, int h, F v) {
    Film f(w, h);
    for (size_t k = 0; k < f.sums().size(); ++k) f.sums()[k] = v(k);
    f.AddIterations(1);
    return f;
}
}  // namespace

TEST_CASE("the wire frame is narrow where the sums fit 64 bits and exact everywhere",
          "[codec]") {
    // 300x20x3 = 18000 values: 5 blocks, the last one short. Block 2 holds one value that
    // needs more than 64 bits after 2 iterations (2 * 100 * 2^56 > 2^63); a negative one
    // tests the sign.
    const int w = 300, h = 20;
    const size_t n = 3 * size_t(w) * size_t(h), nb = FixedFilm::Blocks(n);
    REQUIRE(nb == 5);
    const auto v = [&](size_t k) {
        if (k == 2 * FixedFilm::kBlockValues + 7) return 100.0;
        if (k == 4 * FixedFilm::kBlockValues + 3) return -0.25;
        return 0.001 * double(k % 97) + 1e-9;
    };
    FlushFilm worker(w, h), scalar(w, h);
    scalar.set_vectorized(false);
    FixedFilm plain(w, h);
    tbb::task_arena arena(2);
    for (int i = 0; i < 3; ++i) {
        Film one = ValueFilm(w, h, v), copy = one;
        plain.AddIteration(one);
        worker.AddIterationAndClear(one, arena);
        scalar.AddIterationAndClear(copy, arena);
        CHECK(worker.wide_blocks() == (i == 0 ? 0u : 1u));  // 200 * 2^56 > 2^63
        CHECK(scalar.wide_blocks() == (i == 0 ? 0u : 1u));
    }
    CHECK(worker.ToFixed().sums() == plain.sums());
    CHECK(scalar.ToFixed().sums() == plain.sums());
    const std::string frame = plain.Frame();
    const size_t table = 8;  // 5 width bytes, padded to 8
    CHECK(frame.size() ==
          table + (n - FixedFilm::kBlockValues) * 8 + FixedFilm::kBlockValues * 16);
    for (size_t k = 0; k < nb; ++k) CHECK(int(frame[k]) == (k == 2 ? 16 : 8));
    for (size_t k = nb; k < table; ++k) CHECK(frame[k] == 0);
    // The worker's flush packs the same bytes and leaves its film clear.
    std::string taken =
        "stale bytes from an earlier, longer frame" + std::string(400000, 'x');
    worker.TakeFrame(taken, arena);
    CHECK(taken == frame);
    CHECK(worker.iterations() == 0);
    CHECK(worker.wide_blocks() == 0);
    const FixedFilm cleared = worker.ToFixed();
    for (const Int128 x : cleared.sums()) CHECK((x == 0));
    // After its flush the film is narrow again: only new sums count.
    Film small = ValueFilm(w, h, [](size_t) { return 0.5; });
    worker.AddIterationAndClear(small, arena);
    std::string again;
    worker.TakeFrame(again, arena);
    CHECK(again.size() == FixedFilm::MinFrameBytes(w, h));

    // The coordinator adds it exactly, into a film of more iterations too.
    FixedFilm sum(w, h);
    REQUIRE(sum.ValidFrame(frame, 3));
    sum.AddFrame(frame, 3);
    CHECK(sum.sums() == plain.sums());
    CHECK(sum.iterations() == 3);
    sum.AddFrame(frame, 3);
    FixedFilm twice;
    REQUIRE(FixedFilm::FromFrame(sum.Frame(), w, h, 6, twice));
    for (size_t k = 0; k < n; ++k) CHECK((twice.sums()[k] == 2 * plain.sums()[k]));

    // Malformed frames are refused: a width other than 8 or 16, a table that does not
    // match the size, padding that is not zero, a wide value out of range, no iterations.
    std::string bad = frame;
    bad[1] = 12;
    CHECK_FALSE(sum.ValidFrame(bad, 3));
    bad = frame;
    bad[0] = 16;  // claims a wide block 0, but the bytes are those of a narrow one
    CHECK_FALSE(sum.ValidFrame(bad, 3));
    bad = frame;
    bad[6] = 1;
    CHECK_FALSE(sum.ValidFrame(bad, 3));
    CHECK_FALSE(sum.ValidFrame(frame.substr(0, frame.size() - 8), 3));
    CHECK_FALSE(sum.ValidFrame(frame + std::string(8, '\0'), 3));
    CHECK_FALSE(sum.ValidFrame(std::string(4, char(8)), 3));
    CHECK_FALSE(sum.ValidFrame(frame, 0));
    bad = frame;
    const size_t wide_at = table + 2 * FixedFilm::kBlockValues * 8 + 7 * 16;
    const Int128 too_big = (Int128(1) << 88) * 3 + 1;
    std::memcpy(bad.data() + wide_at, &too_big, sizeof(too_big));
    CHECK_FALSE(sum.ValidFrame(bad, 3));
    CHECK(sum.ValidFrame(bad, 4));  // four iterations can reach it
    // A frame for another size.
    CHECK_FALSE(FixedFilm::FromFrame(frame, w, h + 1, 3, twice));

    // The worker's pass clamps like AddIteration and refuses NaN and infinity.
    FlushFilm c(w, h);
    Film big = ValueFilm(w, h, [](size_t k) { return k == 9000 ? 1e30 : 1.0; });
    CHECK(c.AddIterationAndClear(big, arena) == 1);
    CHECK((c.ToFixed().sums()[9000] == Int128(1) << 88));
    for (const double x : big.sums()) CHECK(x == 0);
    for (const double bad_value : {std::numeric_limits<double>::quiet_NaN(),
                                   -std::numeric_limits<double>::infinity()}) {
        Film nan = ValueFilm(w, h, [&](size_t k) { return k == 77 ? bad_value : 1.0; });
        FlushFilm d(w, h);
        CHECK_THROWS_AS(d.AddIterationAndClear(nan, arena), std::invalid_argument);
        for (const double x : nan.sums()) CHECK(x == 0);
    }
}

TEST_CASE("the coordinator's 64-bit staging sums fold into its exact sums", "[codec]") {
    // Frames of one iteration whose narrow values are near 2^62 (and -2^62): the staging
    // sums overflow on the second frame already, block by block, and must fold exactly.
    const int w = 300, h = 20;
    const size_t n = 3 * size_t(w) * size_t(h);
    FixedFilm one(w, h);
    one.AddIteration(ValueFilm(w, h, [](size_t k) {
        return k % 3 == 0 ? 64.0 : k % 3 == 1 ? -63.75 : 1e-3 * double(k % 1000);
    }));
    const std::string frame = one.Frame();
    REQUIRE(frame.size() == FixedFilm::MinFrameBytes(w, h));  // every block narrow
    FixedFilm sum(w, h);
    for (int r = 1; r <= 10; ++r) {
        REQUIRE(sum.ValidFrame(frame, 1));
        sum.AddFrame(frame, 1);
        if (r == 3 || r == 4) {  // reading in the middle folds; adding goes on after it
            for (size_t k = 0; k < n; ++k) CHECK((sum.sums()[k] == r * one.sums()[k]));
        }
    }
    CHECK(sum.iterations() == 10);
    FixedFilm ten(w, h);
    for (int r = 0; r < 10; ++r) ten.Merge(one);
    CHECK(sum.sums() == ten.sums());
    sum.AddFrame(frame, 1);
    FixedFilm from_dense;  // the checkpoint's layout holds the staged part too
    REQUIRE(FixedFilm::FromDense(sum.dense(), w, h, 11, from_dense));
    ten.Merge(one);
    CHECK(from_dense.sums() == ten.sums());
    sum.AddFrame(frame, 1);
    const Film img = sum.ToFilm();
    ten.Merge(one);
    CHECK(img.sums() == ten.ToFilm().sums());
    sum.AddFrame(frame, 1);
    CHECK(sum.Frame() == [&] {
        ten.Merge(one);
        return ten.Frame();
    }());
    sum.Clear();
    for (const Int128 x : sum.sums()) CHECK((x == 0));
}

namespace {
// The worker's sink, counting the tiles it is told of.
struct TileRounder : FlushTileSink {
    std::atomic<int> tiles{0};
    void TileDone(Film& film, FilmTile& tile) override {
        FlushTileSink::TileDone(film, tile);
        ++tiles;
    }
};
}  // namespace

TEST_CASE("rounding tile by tile as tiles finish gives the whole-film pass's sums",
          "[codec]") {
    // 300x20: rows of 900 values, so rows cross the 4096-value blocks at odd places;
    // 16x16 tiles leave short tiles at the right and bottom edges, and a 4096 tile is
    // rendered in strips. Values of 2^7 and more (widening a block mid-iteration), a
    // clamp, sums that overflow 64 bits after a few iterations (widening at the
    // iteration's end), and "splats" added to the film directly before the tiles, in some
    // rows only.
    const int w = 300, h = 20;
    for (const int tile : {16, 4096}) {
        INFO("tile size " << tile);
        std::mt19937_64 rng(7);
        std::uniform_real_distribution<double> unit(0, 1);
        tbb::task_arena arena(2);
        FlushFilm tiled(w, h), whole(w, h);
        FixedFilm plain(w, h);
        TileRounder sink;
        sink.set_sum(&tiled);
        for (int it = 0; it < 6; ++it) {
            std::vector<double> values(3 * size_t(w) * size_t(h));
            for (size_t k = 0; k < values.size(); ++k) {
                double x = unit(rng) * 4;
                if (k % 1777 == 5) x = 200 + 1000 * unit(rng);        // wide at once
                if (k % 4001 == 11) x = 40 + it;                      // wide after 3 or 4
                if (k % 2999 == 17) x = -std::ldexp(unit(rng), -60);  // tiny, negative
                if (it == 2 && k == 12345) x = 1e12;                  // clamped
                // Colours are floats: keep values a float holds (GCC 12.2 at -O2 drops a
                // double -> float -> double round trip in the SLP vectorizer).
                values[k] = double(float(x));
            }
            std::vector<Color> splats;
            for (int y = 0; y < h; ++y)
                for (int x = 0; x < w; ++x)
                    splats.push_back(
                        y % 3 == 1 && x % 5 == it
                            ? Color(float(unit(rng)), 300.0f, float(unit(rng)))
                            : Color(0.0f));
            Film one(w, h), copy(w, h);
            one.set_tile_sink(&sink);
            sink.tiles = 0;
            // The integrator: splats first, then its tile loop, each pixel once.
            for (int y = 0; y < h; ++y)
                for (int x = 0; x < w; ++x)
                    if (splats[size_t(y * w + x)].x != 0) {
                        one.Add(x, y, splats[size_t(y * w + x)]);
                        copy.Add(x, y, splats[size_t(y * w + x)]);
                    }
            const auto pixel = [&](int x, int y) {
                const size_t p = 3 * (size_t(y) * size_t(w) + size_t(x));
                return Color(float(values[p]), float(values[p + 1]),
                             float(values[p + 2]));
            };
            ForEachTile(one, tile, arena, [&](FilmTile& t) {
                for (int y = t.y0(); y < t.y1(); ++y)
                    for (int x = t.x0(); x < t.x1(); ++x) t.Add(x, y, pixel(x, y));
            });
            CHECK(sink.tiles >= ((w + tile - 1) / tile) * ((h + tile - 1) / tile));
            for (int y = 0; y < h; ++y)
                for (int x = 0; x < w; ++x) copy.Add(x, y, pixel(x, y));
            Film plain_one = copy;
            const uint64_t clamped_tiled = tiled.EndIteration(one, arena);
            const uint64_t clamped_whole = whole.AddIterationAndClear(copy, arena);
            CHECK(clamped_tiled == clamped_whole);
            CHECK(clamped_tiled == (it == 2 ? 1u : 0u));
            plain.AddIteration(plain_one);
            for (const double x : one.sums()) REQUIRE(x == 0);
            REQUIRE(tiled.ToFixed().sums() == plain.sums());
            REQUIRE(whole.ToFixed().sums() == plain.sums());
            CHECK(tiled.wide_blocks() == whole.wide_blocks());
        }
        CHECK(tiled.wide_blocks() > 0);
        CHECK(tiled.iterations() == 6);
        std::string a, b;
        tiled.TakeFrame(a, arena);
        whole.TakeFrame(b, arena);
        CHECK(a == b);

        // Without a sink the same tiles are added to the film: the same bits as adding
        // each pixel directly.
        Film direct(w, h), through(w, h);
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                direct.Add(x, y, Color(0.25f, 1.0f / 3.0f, 7.0f));
                through.Add(x, y, Color(0.25f, 1.0f / 3.0f, 7.0f));
                direct.Add(x, y, Color(float(x) / 7.0f, float(y) * 1e-3f, 1e-7f));
            }
        ForEachTile(through, tile, arena, [&](FilmTile& t) {
            for (int y = t.y0(); y < t.y1(); ++y)
                for (int x = t.x0(); x < t.x1(); ++x)
                    t.Add(x, y, Color(float(x) / 7.0f, float(y) * 1e-3f, 1e-7f));
        });
        CHECK(through.sums() == direct.sums());
    }

    // An integrator that writes without ForEachTile reports no tiles: the end of the
    // iteration finds the count short and takes the whole film.
    const int w2 = 300, h2 = 20;
    tbb::task_arena arena(2);
    TileRounder sink;
    Film flat(w2, h2);
    flat.set_tile_sink(&sink);
    for (int y = 0; y < h2; ++y)
        for (int x = 0; x < w2; ++x) flat.Add(x, y, Color(1.5f, 300.0f, -2.0f));
    FixedFilm want(w2, h2);
    want.AddIteration(flat);
    FlushFilm fresh(w2, h2);
    sink.set_sum(&fresh);
    CHECK(fresh.EndIteration(flat, arena) == 0);
    CHECK(sink.tiles == 0);
    CHECK(fresh.ToFixed().sums() == want.sums());
    for (const double x : flat.sums()) CHECK(x == 0);
}

TEST_CASE("the job-control messages survive a round trip; bad ones are refused",
          "[codec][jobs]") {
    msg::Submit sub{SomeJob(), 10, 0, -7};
    CHECK(std::get<msg::Submit>(codec::Decode(codec::Encode({0, sub})).body).priority ==
          -7);
    sub.priority = msg::kMaxPriority + 1;
    CHECK_THROWS_WITH(codec::Decode(codec::Encode({0, sub})),
                      Catch::Contains("submit.priority"));
    msg::Result r{3, 4, 8, 8, "{}", true, "", true};
    CHECK(std::get<msg::Result>(codec::Decode(codec::Encode({0, r})).body).cancelled);
    CHECK(std::holds_alternative<msg::JobsRequest>(
        codec::Decode(codec::Encode({0, msg::JobsRequest{}})).body));
    CHECK(std::get<msg::JobsReply>(
              codec::Decode(codec::Encode({0, msg::JobsReply{"{\"jobs\":[]}"}})).body)
              .json == "{\"jobs\":[]}");
    CHECK(std::get<msg::Cancel>(codec::Decode(codec::Encode({0, msg::Cancel{9}})).body)
              .job_id == 9);
    const auto c = std::get<msg::CancelReply>(
        codec::Decode(codec::Encode({0, msg::CancelReply{9, true, "gone"}})).body);
    CHECK((c.job_id == 9 && c.ok && c.reason == "gone"));
    msg::Progress p{5, "running", 12, 100, 0, 3.5, 3.4, 25.9};
    const auto p2 = std::get<msg::Progress>(codec::Decode(codec::Encode({0, p})).body);
    CHECK((p2.job_id == 5 && p2.done == 12 && p2.asked == 100 && p2.eta_s == 25.9));
    p.state = "sleeping";
    CHECK_THROWS_WITH(codec::Decode(codec::Encode({0, p})),
                      Catch::Contains("progress.state"));
    p.state = "queued";
    p.it_per_s = std::numeric_limits<double>::quiet_NaN();
    CHECK_THROWS_WITH(codec::Decode(codec::Encode({0, p})),
                      Catch::Contains("progress.it_per_s"));
    CHECK(std::string(msg::BodyName(msg::Body{msg::Progress{}})) == "Progress");
}
