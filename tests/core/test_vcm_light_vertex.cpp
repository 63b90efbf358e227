// The 32-byte light vertex (core/light_vertex.h): its quantised throughput and MIS
// quantities stay within their documented error, its fields round-trip, primitive
// numbers find their shapes, the surface recomputed from (point, primitive) is the one
// the ray query described, and the identity dVM = dVC / eta_VCM that lets one slot hold
// both holds along random sub-paths; BPT keeps one copy of each vertex, VCM one more.
#include <tbb/task_arena.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <string>
#include <vector>

#include "core/accel.h"
#include "core/light_vertex.h"
#include "core/rng.h"
#include "core/scene.h"
#include "core/vcm.h"

using namespace lumenfarm;

TEST_CASE("shared-exponent throughput is within 2^-11 of its largest channel",
          "[vcm][light_vertex]") {
    Sampler s(StreamKey(1, 0, StreamPurpose::kTest, 0));
    for (int i = 0; i < 20000; ++i) {
        // Magnitudes from 1e-15 to 1e15, channels independent (some zero).
        const float mag = std::pow(10.0f, 30 * s.Get1D() - 15);
        Color c(mag * s.Get1D(), mag * s.Get1D(), i % 7 == 0 ? 0.0f : mag * s.Get1D());
        const Color d = DecodeSharedExpRGB(EncodeSharedExpRGB(c));
        const float mx = MaxComponent(c);
        for (int a = 0; a < 3; ++a) {
            INFO(c[a] << " -> " << d[a]);
            // Half a step of 2^(E - 11) with mx in [2^(E-1), 2^E): at most 2^-11 mx.
            REQUIRE(std::fabs(d[a] - c[a]) <= 0x1.0p-11f * mx);
        }
    }
    CHECK(IsBlack(DecodeSharedExpRGB(EncodeSharedExpRGB(Color(0.0f)))));
    // Rounding up to the next power of two carries into the exponent.
    const Color up = DecodeSharedExpRGB(EncodeSharedExpRGB(Color(2047.9f, 2, 0)));
    CHECK(up.x == 2048.0f);
    CHECK(up.y == 2.0f);
    // Far outside the range: flushed to zero or saturated, never garbage.
    CHECK(IsBlack(DecodeSharedExpRGB(EncodeSharedExpRGB(Color(1e-25f)))));
    CHECK(MaxComponent(DecodeSharedExpRGB(EncodeSharedExpRGB(Color(1e25f)))) > 9e18f);
    const Color sat = DecodeSharedExpRGB(EncodeSharedExpRGB(Color(3e38f, 1e20f, 1)));
    CHECK(sat.x > 9e18f);
    CHECK(sat.x < 1e19f);
    CHECK(sat.y == sat.x);
}

namespace {
// EncodeSharedExpRGB as first written, with ldexp and floor: the encoder's bit tricks
// must give the same codes.
uint64_t ReferenceSharedExpRGB(const Color& c, uint64_t dither) {
    const float mx = MaxComponent(c);
    if (!(mx > 0)) return 0;
    int E;
    std::frexp(mx, &E);  // mx = f 2^E, f in [0.5, 1)
    if (!std::isnormal(mx) || E + 64 < 1) return 0;
    E = std::min(E, 63);
    double u[3], q[3];
    for (int i = 0; i < 3; ++i)
        u[i] = double((dither >> (21 * i)) & 0x1fffff) * 0x1.0p-21;
    auto quantise = [&] {
        double top = 0;
        for (int i = 0; i < 3; ++i) {
            q[i] =
                std::floor(double(std::max(c[i], 0.0f)) * std::ldexp(1.0, 11 - E) + u[i]);
            top = std::max(top, q[i]);
        }
        return top;
    };
    if (quantise() > 2047 && E < 63) {
        ++E;
        quantise();
    }
    uint64_t code = uint64_t(E + 64);
    for (int i = 0; i < 3; ++i) code |= uint64_t(std::min(q[i], 2047.0)) << (7 + 11 * i);
    return code;
}
}  // namespace

TEST_CASE("the throughput encoder gives the codes of its ldexp and floor form",
          "[vcm][light_vertex]") {
    Sampler s(StreamKey(6, 0, StreamPurpose::kTest, 0));
    for (int i = 0; i < 200000; ++i) {
        // Magnitudes from flushing to saturating, some channels zero.
        Color c;
        for (int a = 0; a < 3; ++a)
            c[a] = s.Get1D() < 0.1f ? 0.0f
                                    : std::ldexp(s.Get1D(), int(s.Get1D() * 180) - 80);
        const uint64_t dither = i % 3 ? s.Bits(uint64_t(i)) : kRoundNearest;
        INFO(c.x << " " << c.y << " " << c.z);
        REQUIRE(EncodeSharedExpRGB(c, dither) == ReferenceSharedExpRGB(c, dither));
    }
}

TEST_CASE("dithered throughput is unbiased and within 2^-10 of its largest channel",
          "[vcm][light_vertex]") {
    // A throughput that is the same at every vertex (a diffuse bounce sampled by its
    // cosine weighs its albedo), so rounding to nearest would be a fixed bias: its green
    // channel sits 0.3 of a step above a multiple, its blue 0.7.
    const float step = 0x1.0p-10f;  // 2^(E - 11) for E = 1
    const Color c(1.5f, 100 * step + 0.3f * step, 7 * step + 0.7f * step);
    Sampler s(StreamKey(5, 0, StreamPurpose::kTest, 0));
    const int n = 40000;
    double sum[3] = {0, 0, 0};
    for (int i = 0; i < n; ++i) {
        const Color d = DecodeSharedExpRGB(EncodeSharedExpRGB(c, s.Bits(uint64_t(i))));
        for (int a = 0; a < 3; ++a) {
            REQUIRE(std::fabs(d[a] - c[a]) <= 0x1.0p-10f * MaxComponent(c));
            sum[a] += d[a];
        }
    }
    // Each decoded channel is one of two multiples, so its mean errs by at most
    // step / 2 / sqrt(n) per standard deviation: allow five.
    const double tol = 5 * 0.5 * step / std::sqrt(double(n));
    for (int a = 0; a < 3; ++a) {
        INFO("channel " << a << ": mean " << sum[a] / n << " exact " << c[a]);
        CHECK(std::fabs(sum[a] / n - c[a]) < tol);
    }
    // Rounding to nearest misses by 0.3 of a step, far outside that tolerance.
    const Color nearest = DecodeSharedExpRGB(EncodeSharedExpRGB(c));
    CHECK(std::fabs(nearest.y - c.y) > 20 * tol);
    CHECK(std::fabs(nearest.z - c.z) > 20 * tol);
}

TEST_CASE("20-bit MIS quantities are within 2^-13 relative", "[vcm][light_vertex]") {
    Sampler s(StreamKey(2, 0, StreamPurpose::kTest, 0));
    for (int i = 0; i < 20000; ++i) {
        const double v = std::pow(10.0, 60 * s.Get1Dd() - 30);
        const double d = DecodeMis20(EncodeMis20(v));
        INFO(v << " -> " << d);
        REQUIRE(std::fabs(d - v) <= 0x1.0p-13 * v * 1.0001);
    }
    CHECK(DecodeMis20(EncodeMis20(0.0)) == 0.0f);
    CHECK(DecodeMis20(EncodeMis20(std::nan(""))) == 0.0f);
    CHECK(std::isfinite(DecodeMis20(EncodeMis20(1e300))));
    CHECK(DecodeMis20(EncodeMis20(1e300)) > 0.99e30f);
}

TEST_CASE("light vertex fields round-trip", "[vcm][light_vertex]") {
    const Vec3 wo = Normalize(Vec3(0.3f, -0.5f, 0.8f));
    for (int length : {1, 2, 255, 4097, 65535}) {
        const LightVertex v =
            LightVertex::Make(Vec3(1.5f, -2, 1e6f), 123456789u, wo,
                              Color(0.25f, 3.0f, 0.0f), 1234.5, 6.5e-7, length);
        CHECK(v.p.x == 1.5f);
        CHECK(v.p.z == 1e6f);
        CHECK(v.prim == 123456789u);
        CHECK(v.length() == length);
        CHECK(Length(Cross(v.wo(), wo)) < 1e-4f);
        CHECK(v.beta().x == Approx(0.25f).epsilon(1e-3));
        CHECK(v.beta().y == Approx(3.0f).epsilon(1e-3));
        CHECK(v.beta().z == 0.0f);
        CHECK(v.dVCM() == Approx(1234.5).epsilon(2e-4));
        CHECK(v.dVC_or_dVM() == Approx(6.5e-7).epsilon(2e-4));
    }
}

TEST_CASE("primitive numbers find their shapes", "[vcm][light_vertex]") {
    // Empty shapes, one-triangle shapes and shapes spanning many table blocks.
    const int tris[] = {0, 5, 5000, 1, 0, 1, 1, 10000, 0, 3, 9000};
    std::vector<Shape> shapes;
    for (int n : tris) {
        Shape s;
        s.mesh.positions = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
        s.mesh.indices.assign(3 * size_t(n), 0);
        shapes.push_back(s);
    }
    Shape sphere;
    sphere.kind = Shape::Kind::kSphere;
    sphere.radius = 1;
    shapes.push_back(sphere);
    const PrimitiveTable table(shapes);
    size_t wrong = 0, total = 0;
    for (size_t si = 0; si < shapes.size(); ++si)
        for (uint32_t p = 0; p < shapes[si].primitive_count(); ++p) {
            const uint32_t index = table.Index(int(si), p);
            CHECK(index == total);
            wrong += table.ShapeOf(index) != int(si);
            ++total;
        }
    CHECK(wrong == 0);
}

TEST_CASE("a light vertex's surface is the one its ray hit", "[vcm][light_vertex]") {
    // A bumpy, textured triangle fan with vertex normals and a sphere, hit by random
    // rays.
    std::vector<Shape> shapes(2);
    TriangleMesh& m = shapes[0].mesh;
    const int n = 12;
    m.positions.push_back(Vec3(0, 0, 0));
    m.normals.push_back(Vec3(0, 0, 1));
    m.uvs.push_back(Vec2(0.5f, 0.5f));
    for (int i = 0; i <= n; ++i) {
        const float a = 6.2831853f * float(i) / n;
        m.positions.push_back(Vec3(3 * std::cos(a), 3 * std::sin(a), 0.3f * (i % 3)));
        m.normals.push_back(Normalize(Vec3(std::cos(a), std::sin(a), 2.0f)));
        m.uvs.push_back(Vec2(4 * std::cos(a), 7 * std::sin(a)));
    }
    for (int i = 0; i < n; ++i)
        m.indices.insert(m.indices.end(), {0u, uint32_t(i + 1), uint32_t(i + 2)});
    shapes[1].kind = Shape::Kind::kSphere;
    shapes[1].center = Vec3(0, 0, 5);
    shapes[1].radius = 1;
    shapes[1].flip_normals = true;
    const Accel accel(shapes);
    const PrimitiveTable table(shapes);
    Sampler s(StreamKey(3, 0, StreamPurpose::kTest, 0));
    int hits[2] = {0, 0};
    for (int i = 0; i < 2000; ++i) {
        Ray r;
        r.o = Vec3(6 * s.Get1D() - 3, 6 * s.Get1D() - 3, 10);
        const bool to_sphere = i % 4 == 0;
        const Vec3 target = to_sphere ? Vec3(0, 0, 5) : Vec3(r.o.x, r.o.y, 0);
        r.d = Normalize(target + Vec3(s.Get1D() - 0.5f, s.Get1D() - 0.5f, 0) - r.o);
        const SurfaceHit hit = accel.Intersect(r);
        if (!hit.valid()) continue;
        ++hits[hit.shape];
        const LightVertex v = LightVertex::Make(hit.p, table.Index(hit.shape, hit.prim),
                                                -r.d, Color(1.0f), 1, 1, 1);
        const VertexSurface sf = RestoreSurface(shapes, table, v);
        REQUIRE(sf.shape == hit.shape);
        CHECK(sf.p_error.x == hit.p_error.x);
        CHECK(Length(sf.ng - hit.ng) < 1e-5f);
        CHECK(Length(sf.ns - hit.ns) < 1e-5f);
        CHECK(std::fabs(sf.uv.x - hit.uv.x) < 1e-4f);
        CHECK(std::fabs(sf.uv.y - hit.uv.y) < 1e-4f);
    }
    CHECK(hits[0] > 800);
    CHECK(hits[1] > 200);
}

TEST_CASE("dVM stays dVC / eta_VCM along light sub-paths", "[vcm][light_vertex]") {
    mis::Factors k;
    k.light_paths = 786432;
    k.vm_weight = 3.14159 * 0.01 * k.light_paths;
    k.vc_weight = 1 / k.vm_weight;
    Sampler s(StreamKey(4, 0, StreamPurpose::kTest, 0));
    for (int path = 0; path < 200; ++path) {
        mis::State st = mis::LightStart(s.Get1Dd() + 0.1, s.Get1Dd() + 0.01, s.Get1Dd(),
                                        path % 5 == 0, k);
        for (int i = 0; i < 8; ++i) {
            mis::AfterSegment(st, 10 * s.Get1Dd() + 0.01, s.Get1Dd() + 1e-3);
            INFO("path " << path << " vertex " << i);
            REQUIRE(st.dVM == Approx(st.dVC * k.vc_weight).epsilon(1e-12).margin(1e-300));
            mis::AfterScatter(st, s.Get1Dd(), s.Get1Dd() + 0.05, s.Get1Dd() + 0.05,
                              s.Get1D() < 0.2f, k);
        }
    }
}

TEST_CASE(
    "BPT stores each light vertex once in 32 bytes; VCM adds merging's copy and the grid",
    "[vcm][light_vertex]") {
    // The photon-map bytes the report gives, against the vertices counted: BPT connects
    // to vertices where the light pass stored them, with no per-iteration copy.
    const Scene scene = LoadScene(std::string(LUMENFARM_SCENES) + "/cornell-box.json");
    RenderSettings st;
    st.width = 64;
    st.height = 48;
    st.seed = 3;
    for (Algorithm a : {Algorithm::kBPT, Algorithm::kVCM}) {
        INFO(AlgorithmName(a));
        st.algorithm = a;
        RenderContext ctx(scene, st);
        auto integ = MakeIntegrator(ctx);
        tbb::task_arena arena(2);
        Film film(st.width, st.height);
        integ->RunIteration(0, film, arena);
        const uint64_t n = integ->stats().light_vertices.load();
        const uint64_t bytes = integ->stats().photon_map_bytes.load();
        REQUIRE(n > uint64_t(st.width * st.height));  // more than one per path here
        if (a == Algorithm::kBPT) {
            CHECK(bytes == 32 * n);
        } else {
            uint64_t buckets = 128;
            while (buckets < n) buckets *= 2;
            // The slot-ordered copy: positions (12 bytes) and merge records (28).
            CHECK(bytes == (32 + 12 + 28) * n + 4 * (buckets + 1));
        }
    }
}
