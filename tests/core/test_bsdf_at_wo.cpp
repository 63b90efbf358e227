// BSDFAtWo (a BSDF at one fixed direction, for merging's many photons) and the models'
// fused EvalPdfs (in EvalBSDF with pdfs, and in EvalBSDFPdf for next-event estimation)
// against the separate evaluations: EvalBSDF without pdfs (the model's Eval), PdfBSDF
// both ways (its Pdf). Bit for bit: merging and connections must give the
// images the separate calls gave.
#include <catch2/catch.hpp>
#include <cstring>
#include <string>
#include <vector>

#include "core/bsdf.h"
#include "core/bsdf_inline.h"
#include "core/rng.h"

using namespace lumenfarm;

namespace {

template <class M>
Material Rough(MicrofacetType type, float alpha) {
    Material m;
    M model;
    model.distribution.type = type;
    model.distribution.alpha = alpha;
    m.model = model;
    return m;
}

bool SameBits(float a, float b) { return std::memcmp(&a, &b, sizeof(float)) == 0; }
bool SameBits(const Color& a, const Color& b) {
    return SameBits(a.x, b.x) && SameBits(a.y, b.y) && SameBits(a.z, b.z);
}

std::vector<std::pair<std::string, Material>> Materials() {
    std::vector<std::pair<std::string, Material>> out;
    for (MicrofacetType t : {MicrofacetType::kBeckmann, MicrofacetType::kGGX})
        for (float a : {0.05f, 0.3f, 0.9f}) {
            const std::string tag =
                (t == MicrofacetType::kGGX ? "ggx " : "beckmann ") + std::to_string(a);
            Material rp = Rough<RoughPlastic>(t, a);
            std::get<RoughPlastic>(rp.model).diffuse_reflectance = {0.3f, 0.6f, 0.1f};
            std::get<RoughPlastic>(rp.model).nonlinear = a > 0.5f;
            out.emplace_back("roughplastic " + tag, rp);
            Material rc = Rough<RoughConductor>(t, a);
            std::get<RoughConductor>(rc.model).eta = {0.2f, 0.9f, 1.1f};
            std::get<RoughConductor>(rc.model).k = {3.9f, 2.4f, 2.2f};
            out.emplace_back("roughconductor " + tag, rc);
            out.emplace_back("roughdielectric " + tag, Rough<RoughDielectric>(t, a));
        }
    out.emplace_back("diffuse", Material{});
    Material pl;
    pl.model = Plastic{};
    out.emplace_back("plastic", pl);
    Material ph;
    ph.model = Phong{};
    out.emplace_back("phong", ph);
    Material rd;
    rd.model = RoughDiffuse{};
    out.emplace_back("roughdiffuse", rd);
    // The adapters: two-sided, and a mask, around the fused model.
    const size_t n = out.size();
    for (size_t i = 0; i < n; ++i) {
        Material two = out[i].second;
        two.twosided = true;
        out.emplace_back(out[i].first + " twosided", two);
        Material masked = two;
        masked.opacity = 0.37f;
        out.emplace_back(out[i].first + " twosided masked", masked);
    }
    for (auto& [name, m] : out) PrepareMaterial(m);
    return out;
}

}  // namespace

TEST_CASE("BSDFAtWo and the fused evaluations give the bits of Eval and the Pdfs",
          "[bsdf]") {
    int nonzero = 0;
    for (const auto& [name, m] : Materials()) {
        INFO(name);
        for (int i = 0; i < 400; ++i) {
            Sampler s(StreamKey(0, 0, StreamPurpose::kTest, uint64_t(i)));
            const Vec3 wo = SampleUniformSphere(s.Get1D(), s.Get1D());
            const TransportMode mode =
                i % 2 ? TransportMode::kImportance : TransportMode::kRadiance;
            const BSDFAtWo at(m, wo, mode);
            for (int j = 0; j < 8; ++j) {
                const Vec3 wi = SampleUniformSphere(s.Get1D(), s.Get1D());
                const Color f = EvalBSDF(m, wo, wi, mode);
                const float dir = PdfBSDF(m, wo, wi), rev = PdfBSDF(m, wi, wo);
                float d1, r1, d2, r2, d3;
                const Color f1 = at.Eval(wi, d1, r1);
                const Color f2 = EvalBSDF(m, wo, wi, d2, r2, mode);
                const Color f3 = bsdf_inline::EvalBSDFPdf(m, wo, wi, d3, mode);
                INFO("wo " << wo.x << " " << wo.y << " " << wo.z << " wi " << wi.x << " "
                           << wi.y << " " << wi.z);
                REQUIRE(SameBits(f1, f));
                REQUIRE(SameBits(d1, dir));
                REQUIRE(SameBits(r1, rev));
                REQUIRE(SameBits(f2, f));
                REQUIRE(SameBits(d2, dir));
                REQUIRE(SameBits(r2, rev));
                REQUIRE(SameBits(f3, f));
                // Its pdf is only promised where f is not black.
                if (!IsBlack(f)) REQUIRE(SameBits(d3, dir));
                nonzero += !IsBlack(f) && dir > 0 && rev > 0;
            }
        }
    }
    CHECK(nonzero > 10000);  // the comparisons were not all of zeros
}
