// HashGrid (core/hash_grid.h) against a brute-force search: every stored point within the
// radius of a query is visited exactly once and no other, for random points, points on
// the cells' boundaries, an empty grid, one point, many points in one cell and a radius
// larger than the scene; the layout is the same for any thread count, and its memory is
// as documented.
#include <tbb/task_arena.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/hash_grid.h"
#include "core/rng.h"

using namespace lumenfarm;

namespace {

// A grid over `points`, with the points stored in slot order as its callers do.
struct Built {
    HashGrid grid;
    std::vector<uint32_t> slot_of;
    std::vector<Vec3> stored;
};

void Build(Built& b, const std::vector<Vec3>& points, float radius, int threads = 2) {
    tbb::task_arena arena(threads);
    b.grid.Build(
        points.size(), [&](size_t i) -> const Vec3& { return points[i]; }, radius, arena,
        b.slot_of);
    b.stored.assign(points.size(), Vec3());
    for (size_t i = 0; i < points.size(); ++i) b.stored[b.slot_of[i]] = points[i];
}

// How often Query visits each slot from x.
std::vector<int> Visits(const Built& b, const Vec3& x) {
    std::vector<int> visits(b.stored.size(), 0);
    b.grid.Query(
        x, [&](uint32_t slot) -> const Vec3& { return b.stored[slot]; },
        [&](uint32_t slot) { ++visits.at(slot); });
    return visits;
}

// Checks that Query from x visits exactly the points within r of x, each once; returns
// how many it found.
size_t CheckQuery(const Built& b, const std::vector<Vec3>& points, const Vec3& x,
                  float r) {
    const std::vector<int> visits = Visits(b, x);
    size_t found = 0, wrong = 0;
    for (size_t i = 0; i < points.size(); ++i) {
        // The grid's own test, in the same float arithmetic: |p - x|^2 <= r^2.
        const bool within = LengthSquared(points[i] - x) <= r * r;
        const int v = visits[b.slot_of[i]];
        if (v != (within ? 1 : 0)) ++wrong;
        found += size_t(v);
    }
    INFO("query at (" << x.x << ", " << x.y << ", " << x.z << "), radius " << r);
    CHECK(wrong == 0);
    return found;
}

std::vector<Vec3> RandomPoints(size_t n, uint64_t seed, const Vec3& lo,
                               const Vec3& size) {
    Sampler s(StreamKey(seed, 0, StreamPurpose::kTest, 0));
    std::vector<Vec3> p(n);
    for (Vec3& v : p) v = lo + Vec3(s.Get1D(), s.Get1D(), s.Get1D()) * size;
    return p;
}

bool IsPermutation(std::vector<uint32_t> slots) {
    std::sort(slots.begin(), slots.end());
    for (size_t i = 0; i < slots.size(); ++i)
        if (slots[i] != i) return false;
    return true;
}

}  // namespace

TEST_CASE("hash grid: random points, every one within the radius found exactly once",
          "[hash_grid]") {
    // Uniform points plus a dense cluster, so that buckets hold from none to many points.
    std::vector<Vec3> points = RandomPoints(6000, 1, Vec3(-1, -2, 0.5f), Vec3(2, 3, 1));
    const std::vector<Vec3> cluster =
        RandomPoints(2000, 2, Vec3(0.1f, 0.1f, 1), Vec3(0.05f));
    points.insert(points.end(), cluster.begin(), cluster.end());
    for (float r : {0.02f, 0.1f, 0.4f}) {
        Built b;
        Build(b, points, r);
        CHECK(b.grid.radius() == r);
        REQUIRE(b.slot_of.size() == points.size());
        CHECK(IsPermutation(b.slot_of));
        // Queries at random places (inside and around the bounds) and at stored points.
        const std::vector<Vec3> queries =
            RandomPoints(300, 3, Vec3(-1.5f, -2.5f, 0), Vec3(3, 4, 2));
        size_t found = 0;
        for (const Vec3& x : queries) found += CheckQuery(b, points, x, r);
        for (size_t i = 0; i < points.size(); i += 97)
            found += CheckQuery(b, points, points[i], r);
        CHECK(found > 0);
    }
}

TEST_CASE("hash grid: points on cell boundaries and at exactly the radius",
          "[hash_grid]") {
    // Radius 1/4: cells of side 1/4 (and a small margin) from the points' lower corner
    // (0, 0, 0). A lattice of spacing 1/4 puts points next to every cell boundary and its
    // neighbours at exactly the radius (all exact in float), which the query includes.
    const float r = 0.25f;
    std::vector<Vec3> points;
    for (int i = 0; i <= 8; ++i)
        for (int j = 0; j <= 8; ++j)
            for (int k = 0; k <= 4; ++k) points.push_back(Vec3(i, j, k) * 0.25f);
    Built b;
    Build(b, points, r);
    for (const Vec3& x : points) {
        // Itself and its (up to) 6 lattice neighbours at distance exactly r.
        const size_t found = CheckQuery(b, points, x, r);
        CHECK(found >= 4);
        CHECK(found <= 7);
    }
    // Queries on cell boundaries, on cell centres and exactly between lattice points.
    for (float x = -0.25f; x <= 2.25f; x += 0.125f)
        for (float y : {0.0f, 0.5f, 0.625f, 1.0f, 2.0f})
            for (float z : {0.0f, 0.125f, 0.5f, 1.0f})
                CheckQuery(b, points, Vec3(x, y, z), r);
}

TEST_CASE("hash grid: far from the origin, an inexact radius, points at about the radius",
          "[hash_grid]") {
    // Tens of thousands of cells across the points' bounds, whose cell coordinates round
    // by a good fraction of 2^-24 of their size, and around each query points at the
    // radius give or take a few ulps, in directions along the axes (whose neighbour cells
    // the query must not skip), along diagonals (edge and corner cells) and at random.
    const float r = 0.00123f;
    const Vec3 lo(1000.0f, -2000.0f, 500.0f), size(40.0f, 30.0f, 20.0f);
    std::vector<Vec3> dirs;
    for (int a = 0; a < 3; ++a)
        for (float sgn : {-1.0f, 1.0f}) {
            Vec3 d(0.0f);
            d[a] = sgn;
            dirs.push_back(d);
        }
    for (int i = 0; i < 8; ++i)
        dirs.push_back(Normalize(Vec3(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1)));
    Sampler rng(StreamKey(7, 3, StreamPurpose::kTest, 2));
    for (int i = 0; i < 16; ++i) {
        const float z = 1 - 2 * rng.Get1D(), phi = 6.2831853f * rng.Get1D();
        const float s = std::sqrt(std::max(0.0f, 1 - z * z));
        dirs.push_back(Vec3(s * std::cos(phi), s * std::sin(phi), z));
    }
    std::vector<Vec3> queries, points;
    for (int q = 0; q < 240; ++q) {
        // Half of the queries at random, half on multiples of r from the points' lower
        // corner: next to cell boundaries (within rounding), where a point at r across
        // one boundary is close to a second one.
        Vec3 x;
        for (int a = 0; a < 3; ++a) {
            const float u = 0.05f + 0.9f * rng.Get1D();
            x[a] = q % 2 ? lo[a] + u * size[a] : lo[a] + std::floor(u * size[a] / r) * r;
        }
        queries.push_back(x);
        for (const Vec3& d : dirs)
            for (float t : {-3e-7f, -1e-7f, 0.0f, 1e-7f, 3e-7f})
                points.push_back(x + d * (r * (1 + t)));
    }
    // Two far corners, so that the bounds span the whole box.
    points.push_back(lo);
    points.push_back(lo + size);
    Built b;
    Build(b, points, r);
    size_t found = 0;
    for (const Vec3& x : queries) found += CheckQuery(b, points, x, r);
    // Most of the points near the radius are within it.
    CHECK(found > queries.size() * dirs.size());
}

TEST_CASE("hash grid: a point at r two cells away when cell coordinates round",
          "[hash_grid]") {
    // With cells of side r and coordinates x * fl(1 / r), x = k r and the point q = x - r
    // can get coordinates that floor two apart (e.g. 3.0 and 1.9999999 for r = 0.011),
    // so that a search of x's neighbours misses q although |x - q| <= r. The queries are
    // the multiples of r for which that arithmetic does so.
    const float r = 0.011f, inv = 1 / r;
    std::vector<Vec3> queries, points = {Vec3(0.0f), Vec3(400.0f, 1.0f, 1.0f)};
    for (int k = 1; k < 30000; ++k) {
        const float x = float(k) * r, q = x - r;
        if ((x - q) * (x - q) > r * r) continue;
        if (std::floor(x * inv) - std::floor(q * inv) < 2) continue;
        queries.push_back(Vec3(x, 0.5f, 0.5f));
        points.push_back(Vec3(q, 0.5f, 0.5f));
    }
    REQUIRE(queries.size() >= 2);  // the arithmetic above found such cases
    Built b;
    Build(b, points, r);
    for (const Vec3& x : queries) CHECK(CheckQuery(b, points, x, r) >= 1);
}

TEST_CASE("hash grid: an empty grid and a single point", "[hash_grid]") {
    Built empty;
    Build(empty, {}, 0.1f);
    CHECK(empty.slot_of.empty());
    CHECK(Visits(empty, Vec3(0, 0, 0)).empty());
    size_t visited = 0;
    empty.grid.Query(
        Vec3(0, 0, 0), [&](uint32_t) -> const Vec3& { return empty.stored.at(0); },
        [&](uint32_t) { ++visited; });
    CHECK(visited == 0);

    const std::vector<Vec3> one = {Vec3(1, 2, 3)};
    Built b;
    Build(b, one, 0.5f);
    CHECK(b.slot_of == std::vector<uint32_t>{0});
    CHECK(CheckQuery(b, one, Vec3(1, 2, 3), 0.5f) == 1);
    CHECK(CheckQuery(b, one, Vec3(1.5f, 2, 3), 0.5f) == 1);  // exactly at the radius
    CHECK(CheckQuery(b, one, Vec3(1, 2, 3.51f), 0.5f) == 0);
    CHECK(CheckQuery(b, one, Vec3(0.75f, 1.75f, 2.75f), 0.5f) == 1);  // another cell
    CHECK(CheckQuery(b, one, Vec3(-100, 2, 3), 0.5f) == 0);
}

TEST_CASE("hash grid: many points in one cell come out once each, in index order",
          "[hash_grid]") {
    // 3000 points in a cube much smaller than a cell (and inside one), and a few far
    // away.
    std::vector<Vec3> points = RandomPoints(3000, 4, Vec3(5.3f, 5.3f, 5.3f), Vec3(0.01f));
    points.push_back(Vec3(0, 0, 0));
    points.push_back(Vec3(9, 9, 9));
    Built b;
    Build(b, points, 1.0f);
    CHECK(CheckQuery(b, points, Vec3(5.005f, 5.005f, 5.005f), 1.0f) == 3000);
    CHECK(CheckQuery(b, points, Vec3(5.9f, 5, 5), 1.0f) == 3000);
    CHECK(CheckQuery(b, points, Vec3(0.5f, 0, 0), 1.0f) == 1);
    // A bucket's points keep their index order, so the order of a query's visits (and of
    // the sums over them) does not depend on the build's threads.
    for (size_t i = 1; i < 3000; ++i) CHECK(b.slot_of[i] == b.slot_of[i - 1] + 1);
}

TEST_CASE("hash grid: a radius larger than the scene finds everything", "[hash_grid]") {
    const std::vector<Vec3> points = RandomPoints(500, 5, Vec3(0, 0, 0), Vec3(1, 1, 1));
    Built b;
    Build(b, points, 10.0f);
    CHECK(CheckQuery(b, points, Vec3(0.5f, 0.5f, 0.5f), 10.0f) == points.size());
    CHECK(CheckQuery(b, points, Vec3(-5, 5, 0), 10.0f) == points.size());
    CHECK(CheckQuery(b, points, Vec3(0, 0, 10.5f), 10.0f) > 0);
    CHECK(CheckQuery(b, points, Vec3(0, 0, 11.5f), 10.0f) == 0);
    CHECK(CheckQuery(b, points, Vec3(100, 0, 0), 10.0f) == 0);
}

TEST_CASE("hash grid: the same layout with 1 and 2 threads, and when rebuilt",
          "[hash_grid][determinism]") {
    // Enough points for several radix-sort blocks (4096 points each at least).
    const std::vector<Vec3> points = RandomPoints(20000, 6, Vec3(0, 0, 0), Vec3(4, 1, 2));
    Built one, two;
    Build(one, points, 0.05f, 1);
    Build(two, points, 0.05f, 2);
    CHECK(one.slot_of == two.slot_of);
    // A grid rebuilt over fewer points (its scratch kept) is the grid built afresh.
    const std::vector<Vec3> fewer(points.begin(), points.begin() + 700);
    Built fresh;
    Build(fresh, fewer, 0.05f);
    Build(two, fewer, 0.05f);
    CHECK(two.slot_of == fresh.slot_of);
    for (size_t i = 0; i < fewer.size(); i += 7) CheckQuery(two, fewer, fewer[i], 0.05f);
}

TEST_CASE("hash grid: memory is 4 bytes per bucket, scratch 16 bytes per point",
          "[hash_grid]") {
    // Buckets: the power of two at or above the point count (at least 128: two
    // blocks of 4x4x4 cells), plus one end
    // offset. Scratch: two 8-byte keys per point and 2048 digit counts per radix-sort
    // block, blocks of max(4096, ceil(n / 64)) points.
    struct Case {
        size_t n, buckets;
    };
    for (const Case c :
         {Case{1, 128}, Case{2, 128}, Case{3, 128}, Case{100, 128}, Case{1000, 1024},
          Case{1024, 1024}, Case{5000, 8192}, Case{300000, 524288}}) {
        INFO(c.n << " points");
        const std::vector<Vec3> points =
            RandomPoints(c.n, 7, Vec3(0, 0, 0), Vec3(1, 1, 1));
        Built b;
        Build(b, points, 0.01f);
        CHECK(b.grid.bytes() == 4 * (c.buckets + 1));
        const size_t block = std::max<size_t>(4096, (c.n + 63) / 64);
        const size_t blocks = (c.n + block - 1) / block;
        CHECK(b.grid.scratch_bytes() == 16 * c.n + 4 * 2048 * blocks);
    }
    Built empty;
    Build(empty, {}, 0.01f);
    CHECK(empty.grid.bytes() == 4 * 129);
    CHECK(empty.grid.scratch_bytes() == 0);
}

TEST_CASE("hash grid: the prefetching query announces each visit, in the same order",
          "[hash_grid]") {
    // More points within range of one query than the query's batch of hits, so that
    // batches are flushed mid-bucket as well as at the end.
    std::vector<Vec3> points = RandomPoints(3000, 4, Vec3(0), Vec3(1));
    const std::vector<Vec3> cluster = RandomPoints(500, 5, Vec3(0.5f), Vec3(0.01f));
    points.insert(points.end(), cluster.begin(), cluster.end());
    Built b;
    Build(b, points, 0.05f);
    for (const Vec3& x :
         {Vec3(0.505f), Vec3(0.2f, 0.7f, 0.3f), Vec3(0.5f, 0.5f, 0.56f)}) {
        std::vector<uint32_t> plain, visited, announced;
        auto position = [&](uint32_t slot) -> const Vec3& { return b.stored[slot]; };
        b.grid.Query(x, position, [&](uint32_t s) { plain.push_back(s); });
        b.grid.Query(
            x, position,
            [&](uint32_t s) {
                // Announced before its visit, and not long before: within one batch.
                REQUIRE(announced.size() > visited.size());
                CHECK(announced[visited.size()] == s);
                CHECK(announced.size() - visited.size() <= 64);
                visited.push_back(s);
            },
            [&](uint32_t s) { announced.push_back(s); });
        CHECK(visited == plain);
        CHECK(announced == plain);
        // With bucket prefetches: the same visits and announcements, and a bucket's
        // first slot announced before any of its visits (so each visit's bucket was).
        std::vector<uint32_t> visited2, announced2, buckets;
        b.grid.Query(
            x, position,
            [&](uint32_t s) {
                CHECK(std::any_of(buckets.begin(), buckets.end(),
                                  [&](uint32_t f) { return f <= s; }));
                visited2.push_back(s);
            },
            [&](uint32_t s) { announced2.push_back(s); },
            [&](uint32_t s) {
                CHECK(visited2.empty());  // all before the range tests
                CHECK(s < b.stored.size());
                buckets.push_back(s);
            });
        CHECK(visited2 == plain);
        CHECK(announced2 == plain);
        CHECK(!buckets.empty());
    }
    std::vector<uint32_t> n;
    b.grid.Query(
        Vec3(0.505f), [&](uint32_t s) -> const Vec3& { return b.stored[s]; },
        [&](uint32_t s) { n.push_back(s); });
    CHECK(n.size() > 64);  // the cluster's query flushed batches mid-way
}
