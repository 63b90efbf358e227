// Every scattering model of core/bsdf.h against the properties the integrators rely on,
// one parameterised set of tests over all materials (the foundation's diffuse, conductor
// and dielectric included):
//  (a) chi-square goodness of fit of SampleBSDF's non-delta directions against PdfBSDF,
//  on
//      (cos theta, phi) cells whose expected counts are the pdf integrated numerically
//      (pbrt-v3's and Mitsuba's BSDF tests), with one extra cell for the mass the pdf
//      does not describe (delta samples, failed samples): so the pdf's total mass is
//      tested too;
//  (b) reciprocity, f(wo, wi) = f(wi, wo) for reflection and f(wo, wi) / eta_wo^2 =
//      f(wi, wo) / eta_wi^2 for refraction (Veach eq. 5.14), the adjoint f_importance(wo,
//      wi) = f_radiance(wi, wo), and pdf_dir / pdf_rev equal to PdfBSDF in both orders;
//  (c) white furnace: with white parameters no model reflects more than it receives, and
//  the
//      lossless ones (smooth and thin dielectric, mirror, white diffuse) return exactly
//      one;
//  (d) each non-delta sample's weight is f |cos| / pdf and its pdfW is PdfBSDF.
// The models include masked ones (an opacity below one): their null lobe's samples are
// delta samples, so (a) counts them in the extra cell and (b)-(d) see the model scaled by
// the opacity. Further cases test what is particular to phong, the dielectric's lobe
// scales and the opacity mask, and the scene keys of each. Significance: each chi-square
// test rejects at 1e-3 divided by the number of tests.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "core/bsdf.h"
#include "core/rng.h"
#include "core/scene.h"

using namespace lumenfarm;

namespace {

struct Model {
    std::string name;
    Material m;
};

template <class M>
Material Make(const M& model = {}) {
    Material m;
    m.model = model;
    return m;
}
// The parameters of the model a material holds.
template <class M>
M& As(Material& m) {
    return std::get<M>(m.model);
}
template <class M>
const M& As(const Material& m) {
    return std::get<M>(m.model);
}

// Sponza's vault (sponza-dabrovic/scene.xml, sp_00_svod).
Material SponzaPhong() {
    Material m = Make<Phong>();
    As<Phong>(m).diffuse_reflectance = {0.941177f, 0.866667f, 0.737255f};
    As<Phong>(m).specular_reflectance = {0.034039f, 0.032314f, 0.029333f};
    As<Phong>(m).exponent = 1.07177f;
    PrepareMaterial(m);
    return m;
}

template <class M>
Material Rough(MicrofacetType d, float alpha) {
    M model;
    model.distribution.type = d;
    model.distribution.alpha = alpha;
    if constexpr (requires { model.int_ior; }) {
        model.int_ior = 1.5f;
        model.ext_ior = 1.0f;
    }
    return Make(model);
}

// Every model with representative (coloured, not white) parameters.
std::vector<Model> AllModels() {
    using D = MicrofacetType;
    std::vector<Model> out;
    auto add = [&](std::string name, Material m) {
        PrepareMaterial(m);
        out.push_back({std::move(name), m});
    };
    Material diffuse = Make<Diffuse>();
    As<Diffuse>(diffuse).reflectance = {0.2f, 0.5f, 0.8f};
    add("diffuse", diffuse);
    Material conductor = Make<Conductor>();
    As<Conductor>(conductor).eta = {0.2f, 0.9f, 1.1f};
    As<Conductor>(conductor).k = {3.9f, 2.4f, 2.2f};
    add("conductor", conductor);
    Material glass = Make<Dielectric>();
    As<Dielectric>(glass).int_ior = 1.5f;
    As<Dielectric>(glass).ext_ior = 1.0f;
    add("dielectric", glass);
    for (D d : {D::kBeckmann, D::kGGX})
        for (float a : {0.15f, 0.5f}) {
            const std::string tag = std::string(d == D::kGGX ? "ggx" : "beckmann") +
                                    " a=" + std::to_string(a).substr(0, 4);
            Material rc = Rough<RoughConductor>(d, a);
            As<RoughConductor>(rc).eta = {0.2f, 0.9f, 1.1f};
            As<RoughConductor>(rc).k = {3.9f, 2.4f, 2.2f};
            As<RoughConductor>(rc).specular_reflectance = {0.9f, 0.8f, 0.7f};
            add("roughconductor " + tag, rc);
            add("roughdielectric " + tag, Rough<RoughDielectric>(d, a));
            Material rp = Rough<RoughPlastic>(d, a);
            As<RoughPlastic>(rp).diffuse_reflectance = {0.3f, 0.6f, 0.1f};
            add("roughplastic " + tag, rp);
        }
    Material opaque = Rough<RoughDielectric>(D::kGGX, 0.3f);
    // the scenes' "zero-transmittance" glass
    As<RoughDielectric>(opaque).specular_transmittance = Color(0.0f);
    add("roughdielectric no transmission", opaque);
    Material thin = Make<ThinDielectric>();
    As<ThinDielectric>(thin).int_ior = 1.5f;
    As<ThinDielectric>(thin).ext_ior = 1.0f;
    add("thindielectric", thin);
    Material plastic = Make<Plastic>();
    As<Plastic>(plastic).diffuse_reflectance = {0.3f, 0.6f, 0.1f};
    As<Plastic>(plastic).int_ior = 1.49f;
    add("plastic", plastic);
    As<Plastic>(plastic).nonlinear = true;
    add("plastic nonlinear", plastic);
    for (float a : {0.2f, 0.8f}) {
        Material on = Make<RoughDiffuse>();
        As<RoughDiffuse>(on).reflectance = {0.2f, 0.5f, 0.8f};
        As<RoughDiffuse>(on).alpha = a;
        add("roughdiffuse a=" + std::to_string(a).substr(0, 3), on);
    }
    // Smooth glass with one lobe switched off (living-room-2's black
    // specular_transmittance) and with coloured lobe scales.
    Material mirror_glass = glass;
    As<Dielectric>(mirror_glass).specular_transmittance = Color(0.0f);
    add("dielectric no transmission", mirror_glass);
    Material refractor = glass;
    As<Dielectric>(refractor).specular_reflectance = Color(0.0f);
    add("dielectric no reflection", refractor);
    Material tinted = glass;
    As<Dielectric>(tinted).specular_reflectance = {0.9f, 0.7f, 0.5f};
    As<Dielectric>(tinted).specular_transmittance = {0.3f, 0.6f, 0.9f};
    add("dielectric tinted", tinted);
    add("phong sponza vault", SponzaPhong());
    Material phong = Make<Phong>();
    As<Phong>(phong).diffuse_reflectance = {0.3f, 0.4f, 0.2f};
    As<Phong>(phong).specular_reflectance = {0.5f, 0.4f, 0.6f};
    for (float n : {0.0f, 30.0f, 120.0f}) {
        As<Phong>(phong).exponent = n;
        add("phong n=" + std::to_string(int(n)), phong);
    }
    // Masks over a one-sided and a two-sided non-delta model, a mixed one and delta ones.
    for (const float o : {0.35f, 0.9f}) {
        const std::string tag = " opacity " + std::to_string(o).substr(0, 4);
        Material m = diffuse;
        m.opacity = o;
        add("masked diffuse" + tag, m);
        m = phong;
        As<Phong>(m).exponent = 30;
        m.twosided = true;
        m.opacity = o;
        add("masked twosided phong" + tag, m);
        m = plastic;
        As<Plastic>(m).nonlinear = false;
        m.opacity = o;
        add("masked plastic" + tag, m);
        m = Rough<RoughDielectric>(D::kGGX, 0.3f);
        m.opacity = o;
        add("masked roughdielectric" + tag, m);
        m = glass;
        m.opacity = o;
        add("masked dielectric" + tag, m);
    }
    return out;
}

// The same models with white parameters (all reflectances and transmittances one, ideal
// mirror Fresnel for the conductors).
std::vector<Model> WhiteModels() {
    std::vector<Model> out = AllModels();
    for (Model& md : out) {
        Material& m = md.m;
        std::visit(
            [](auto& model) {
                using M = std::decay_t<decltype(model)>;
                if constexpr (requires { model.reflectance; })
                    model.reflectance = Color(1.0f);
                if constexpr (requires { model.diffuse_reflectance; })
                    model.diffuse_reflectance = Color(1.0f);
                // A dielectric's switched-off lobe stays off.
                constexpr bool glass =
                    std::is_same_v<M, RoughDielectric> || std::is_same_v<M, Dielectric>;
                if constexpr (requires { model.specular_reflectance; })
                    if (!glass || !IsBlack(model.specular_reflectance))
                        model.specular_reflectance = Color(1.0f);
                if constexpr (requires { model.specular_transmittance; })
                    if (!glass || !IsBlack(model.specular_transmittance))
                        model.specular_transmittance = Color(1.0f);
                if constexpr (requires { model.k; }) model.eta = model.k = Color(0.0f);
            },
            m.model);
        PrepareMaterial(m);
    }
    return out;
}

Vec3 Dir(float cos_theta, float phi) {
    const float s = std::sqrt(std::max(0.0f, 1 - cos_theta * cos_theta));
    return {s * std::cos(phi), s * std::sin(phi), cos_theta};
}

// The incident directions tested: front side, and the back side for transmissive models.
std::vector<Vec3> IncidentDirections(const Material& m) {
    std::vector<Vec3> out;
    for (float c : {0.95f, 0.6f, 0.2f}) out.push_back(Dir(c, 0.3f));
    if (m.IsTransmissive())
        for (float c : {-0.9f, -0.5f}) out.push_back(Dir(c, 1.1f));
    return out;
}

// Regularised upper incomplete gamma Q(a, x): series for x < a + 1, else Lentz's
// continued fraction (Numerical Recipes, section 6.2).
double GammaQ(double a, double x) {
    if (x <= 0) return 1;
    const double lg = std::lgamma(a);
    if (x < a + 1) {
        double sum = 1 / a, term = sum;
        for (int n = 1; n < 1000; ++n) {
            term *= x / (a + n);
            sum += term;
            if (std::fabs(term) < std::fabs(sum) * 1e-15) break;
        }
        return 1 - sum * std::exp(-x + a * std::log(x) - lg);
    }
    double b = x + 1 - a, c = 1e300, d = 1 / b, h = d;
    for (int i = 1; i < 1000; ++i) {
        const double an = -i * (i - a);
        b += 2;
        d = an * d + b;
        if (std::fabs(d) < 1e-300) d = 1e-300;
        c = b + an / c;
        if (std::fabs(c) < 1e-300) c = 1e-300;
        d = 1 / d;
        const double del = d * c;
        h *= del;
        if (std::fabs(del - 1) < 1e-15) break;
    }
    return std::exp(-x + a * std::log(x) - lg) * h;
}

constexpr int kCosBins = 24, kPhiBins = 48, kSub = 12;

// Expected non-delta sample fractions per (cos theta, phi) cell: the pdf integrated by a
// kSub x kSub midpoint rule (d omega = d cos d phi).
std::vector<double> IntegratePdf(const Material& m, const Vec3& wo) {
    std::vector<double> cells(kCosBins * kPhiBins, 0.0);
    const double dc = 2.0 / kCosBins, dp = 2 * M_PI / kPhiBins;
    for (int i = 0; i < kCosBins; ++i)
        for (int j = 0; j < kPhiBins; ++j) {
            double sum = 0;
            for (int a = 0; a < kSub; ++a)
                for (int b = 0; b < kSub; ++b) {
                    const double c = -1 + dc * (i + (a + 0.5) / kSub);
                    const double p = dp * (j + (b + 0.5) / kSub);
                    sum += PdfBSDF(m, wo, Dir(float(c), float(p)));
                }
            cells[size_t(i * kPhiBins + j)] = sum * dc * dp / (kSub * kSub);
        }
    return cells;
}

int CellOf(const Vec3& w) {
    const float z = std::clamp(w.z, -1.0f, 1.0f);
    int i = std::min(kCosBins - 1, int((z + 1) / 2 * kCosBins));
    float phi = std::atan2(w.y, w.x);
    if (phi < 0) phi += 2 * kPi;
    const int j = std::min(kPhiBins - 1, int(phi / (2 * kPi) * kPhiBins));
    return std::max(0, i) * kPhiBins + j;
}

// The p-value of the chi-square statistic of observed against expected counts, pooling
// cells expected to hold fewer than 5 samples into one (pbrt-v3's chi2test).
double ChiSquarePValue(const std::vector<double>& observed,
                       const std::vector<double>& expected) {
    std::vector<size_t> order(expected.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(),
              [&](size_t a, size_t b) { return expected[a] < expected[b]; });
    double pooled_obs = 0, pooled_exp = 0, chi2 = 0;
    int dof = 0;
    for (size_t idx : order) {
        if (expected[idx] < 5) {
            pooled_obs += observed[idx];
            pooled_exp += expected[idx];
            continue;
        }
        const double d = observed[idx] - expected[idx];
        chi2 += d * d / expected[idx];
        ++dof;
    }
    if (pooled_exp > 0 || pooled_obs > 0) {
        // A pooled cell that the pdf says is (nearly) empty but samples land in is a
        // failure.
        const double e = std::max(pooled_exp, 1e-3);
        chi2 += (pooled_obs - e) * (pooled_obs - e) / e;
        ++dof;
    }
    dof -= 1;
    if (dof < 1) return 1;
    return GammaQ(0.5 * dof, 0.5 * chi2);
}

int CountChiSquareTests(const std::vector<Model>& models) {
    int n = 0;
    for (const Model& md : models)
        if (!md.m.IsDelta()) n += int(IncidentDirections(md.m).size());
    return n;
}

}  // namespace

TEST_CASE("chi-square: sampled directions follow PdfBSDF for every model",
          "[bsdf][models]") {
    const std::vector<Model> models = AllModels();
    const double alpha = 1e-3 / CountChiSquareTests(models);
    const int n = 40000;
    uint64_t config = 0;
    for (const Model& md : models) {
        if (md.m.IsDelta()) continue;  // nothing for the pdf to describe
        for (const Vec3& wo : IncidentDirections(md.m)) {
            ++config;
            const std::vector<double> pdf_cells = IntegratePdf(md.m, wo);
            std::vector<double> observed(pdf_cells.size() + 1, 0.0);
            std::vector<double> expected(pdf_cells.size() + 1, 0.0);
            double pdf_mass = 0;
            for (size_t c = 0; c < pdf_cells.size(); ++c) {
                expected[c] = pdf_cells[c] * n;
                pdf_mass += pdf_cells[c];
            }
            // The last cell: samples the pdf does not describe (delta lobes, failures).
            expected.back() = std::max(0.0, 1 - pdf_mass) * n;
            Sampler s(StreamKey(7, config, StreamPurpose::kTest, 0));
            for (int k = 0; k < n; ++k) {
                const float ul = s.Get1D(), u1 = s.Get1D(), u2 = s.Get1D();
                const BSDFSample bs =
                    SampleBSDF(md.m, wo, ul, u1, u2, TransportMode::kRadiance);
                if (!bs.valid() || bs.delta)
                    observed.back() += 1;
                else
                    observed[size_t(CellOf(bs.wi))] += 1;
            }
            const double p = ChiSquarePValue(observed, expected);
            INFO(md.name << " wo.z = " << wo.z << " pdf mass " << pdf_mass
                         << " p = " << p);
            CHECK(p > alpha);
        }
    }
}

TEST_CASE("reciprocity and the adjoint, with pdfs consistent in both orders",
          "[bsdf][models]") {
    Sampler s(StreamKey(11, 0, StreamPurpose::kTest, 0));
    for (const Model& md : AllModels()) {
        const Material& m = md.m;
        if (m.IsDelta()) continue;
        int nonzero = 0;
        for (int k = 0; k < 2000; ++k) {
            const Vec3 wo = SampleUniformSphere(s.Get1D(), s.Get1D());
            const Vec3 wi = SampleUniformSphere(s.Get1D(), s.Get1D());
            float pd, pr, pd2, pr2;
            const Color f = EvalBSDF(m, wo, wi, pd, pr, TransportMode::kRadiance);
            const Color b = EvalBSDF(m, wi, wo, pd2, pr2, TransportMode::kRadiance);
            const Color f_imp = EvalBSDF(m, wo, wi, TransportMode::kImportance);
            INFO(md.name << " wo " << wo.x << " " << wo.y << " " << wo.z << " wi " << wi.x
                         << " " << wi.y << " " << wi.z);
            CHECK(pd == PdfBSDF(m, wo, wi));
            CHECK(pr == PdfBSDF(m, wi, wo));
            CHECK(pd2 == pr);
            CHECK(pr2 == pd);
            if (MaxComponent(f) < 1e-6f && MaxComponent(b) < 1e-6f) continue;
            ++nonzero;
            // Generalised reciprocity: f(wo, wi) / eta_wo^2 = f(wi, wo) / eta_wi^2.
            // (Refraction only: a mask's null lobe does not change the medium.)
            const bool refracts = m.Is<RoughDielectric>();
            const float eta =
                refracts ? As<RoughDielectric>(m).int_ior / As<RoughDielectric>(m).ext_ior
                         : 1.0f;
            const auto eta_of = [&](const Vec3& w) {
                return refracts && w.z < 0 ? eta : 1.0f;
            };
            const float e_o = eta_of(wo), e_i = eta_of(wi);
            for (int c = 0; c < 3; ++c) {
                CHECK(f[c] / (e_o * e_o) ==
                      Approx(b[c] / (e_i * e_i)).epsilon(2e-3).margin(1e-4));
                CHECK(f_imp[c] == Approx(b[c]).epsilon(2e-3).margin(1e-4));
            }
        }
        INFO(md.name);
        CHECK(nonzero > 100);
    }
}

TEST_CASE("white furnace: no model creates energy and the lossless ones conserve it",
          "[bsdf][models]") {
    const int n = 20000;
    uint64_t config = 0;
    for (const Model& md : WhiteModels()) {
        const Material& m = md.m;
        // Mitsuba's plastics use fitted (plastic) or tabulated (roughplastic) internal
        // reflectances; their albedo is one only up to that approximation. The complete
        // Oren-Nayar model (Mitsuba 0.6) is not energy conserving: for white rho its
        // interreflection term C4 lifts the albedo to 1.021 at cos theta = 0.05 for
        // alpha = 0.2 (an independent quadrature gives the same), so it gets that margin.
        double model_tolerance = 0;
        if (m.Is<Plastic>() || m.Is<RoughPlastic>()) model_tolerance = 3e-3;
        if (m.Is<RoughDiffuse>()) model_tolerance = 0.025;
        // (Masked models: their own test below, since a one-sided one loses o from the
        // back.)
        const bool both_lobes = m.Is<Dielectric>() &&
                                !IsBlack(As<Dielectric>(m).specular_reflectance) &&
                                !IsBlack(As<Dielectric>(m).specular_transmittance);
        const bool lossless = !m.IsMasked() && ((m.Is<Dielectric>() && both_lobes) ||
                                                m.Is<ThinDielectric>() ||
                                                m.Is<Conductor>() || m.Is<Diffuse>());
        std::vector<Vec3> dirs;
        for (float c : {1.0f, 0.9f, 0.7f, 0.5f, 0.3f, 0.15f, 0.05f})
            dirs.push_back(Dir(c, 0.7f));
        if (m.IsTransmissive())
            for (float c : {-0.95f, -0.8f, -0.6f, -0.3f}) dirs.push_back(Dir(c, 2.0f));
        for (const Vec3& wo : dirs) {
            Sampler s(StreamKey(13, ++config, StreamPurpose::kTest, 0));
            double sum = 0, sum2 = 0;
            for (int k = 0; k < n; ++k) {
                const float ul = s.Get1D(), u1 = s.Get1D(), u2 = s.Get1D();
                // Importance transport: a refraction neither gains nor loses (Veach 5.2).
                const BSDFSample bs =
                    SampleBSDF(m, wo, ul, u1, u2, TransportMode::kImportance);
                const double w = bs.valid() ? double(bs.weight.y) : 0.0;
                sum += w;
                sum2 += w * w;
            }
            const double mean = sum / n;
            const double se = std::sqrt(std::max(0.0, sum2 / n - mean * mean) / n);
            INFO(md.name << " wo.z = " << wo.z << " albedo " << mean << " +- " << se);
            CHECK(mean <= 1 + 3 * se + model_tolerance + 1e-6);
            if (lossless) CHECK(mean == Approx(1).margin(1e-5));
        }
    }
}

TEST_CASE("a non-delta sample's weight is f cos / pdf and its pdf is PdfBSDF",
          "[bsdf][models]") {
    uint64_t config = 0;
    for (const Model& md : AllModels()) {
        const Material& m = md.m;
        for (const TransportMode mode :
             {TransportMode::kRadiance, TransportMode::kImportance})
            for (const Vec3& wo : IncidentDirections(m)) {
                Sampler s(StreamKey(17, ++config, StreamPurpose::kTest, 0));
                int checked = 0;
                for (int k = 0; k < 2000; ++k) {
                    const float ul = s.Get1D(), u1 = s.Get1D(), u2 = s.Get1D();
                    const BSDFSample bs = SampleBSDF(m, wo, ul, u1, u2, mode);
                    if (!bs.valid()) continue;
                    INFO(md.name << " wo.z = " << wo.z << " wi.z = " << bs.wi.z);
                    CHECK(Length(bs.wi) == Approx(1).epsilon(1e-5));
                    if (bs.delta) {
                        // Delta samples: weight and lobe probability only.
                        CHECK(bs.pdfW <= 1);
                        continue;
                    }
                    REQUIRE(!m.IsDelta());
                    const float pdf = PdfBSDF(m, wo, bs.wi);
                    CHECK(bs.pdfW == Approx(pdf).epsilon(2e-3));
                    const Color expect =
                        EvalBSDF(m, wo, bs.wi, mode) * (std::fabs(bs.wi.z) / pdf);
                    for (int c = 0; c < 3; ++c)
                        CHECK(bs.weight[c] ==
                              Approx(expect[c]).epsilon(2e-3).margin(1e-6));
                    ++checked;
                }
                // A masked model acts in a fraction `opacity` of the samples, and a
                // one-sided one not at all from the back (only its null lobe does).
                const bool refl_only = !m.Is<RoughDielectric>();
                const bool acts = !(refl_only && !m.twosided && wo.z < 0);
                INFO(md.name << " wo.z = " << wo.z);
                if (!m.IsDelta() && acts) CHECK(checked > 500 * m.opacity);
                if (!acts) CHECK(checked == 0);
            }
    }
}

TEST_CASE("delta and mixed materials: the lobe contract of bsdf.h", "[bsdf][models]") {
    for (const Model& md : AllModels()) {
        const Material& m = md.m;
        INFO(md.name);
        const Vec3 wo = Dir(0.7f, 0.4f);
        const Vec3 mirror(-wo.x, -wo.y, wo.z);
        if (m.IsDelta()) {
            // Eval and Pdf are zero everywhere, even in the mirror direction.
            CHECK(IsBlack(EvalBSDF(m, wo, mirror)));
            CHECK(PdfBSDF(m, wo, mirror) == 0);
        }
        if (m.Is<Plastic>()) {
            // Coat sample: delta, pdfW the lobe probability, reverse probability the
            // same.
            const BSDFSample c =
                SampleBSDF(m, wo, 0.0f, 0.5f, 0.5f, TransportMode::kRadiance);
            REQUIRE(c.delta);
            CHECK(c.wi.z == Approx(wo.z));
            const BSDFSample back =
                SampleBSDF(m, c.wi, 0.0f, 0.5f, 0.5f, TransportMode::kRadiance);
            CHECK(back.pdfW == Approx(c.pdfW));
            // The diffuse pdf includes the probability of choosing it (o (1 - P_coat),
            // and c.pdfW = o P_coat for a mask of opacity o).
            CHECK(PdfBSDF(m, wo, wo) == Approx((m.opacity - c.pdfW) * wo.z * kInvPi));
        }
    }
    // The zero-transmittance glass never transmits.
    Material opaque = Rough<RoughDielectric>(MicrofacetType::kGGX, 0.3f);
    As<RoughDielectric>(opaque).specular_transmittance = Color(0.0f);
    PrepareMaterial(opaque);
    Sampler s(StreamKey(19, 0, StreamPurpose::kTest, 0));
    for (int k = 0; k < 1000; ++k) {
        const BSDFSample bs = SampleBSDF(opaque, Dir(0.6f, 0), s.Get1D(), s.Get1D(),
                                         s.Get1D(), TransportMode::kRadiance);
        if (bs.valid()) CHECK(bs.wi.z > 0);
    }
    // Thin dielectric: R' = 2R / (1 + R) at normal incidence, R = 0.04.
    Material thin = Make<ThinDielectric>();
    As<ThinDielectric>(thin).int_ior = 1.5f;
    As<ThinDielectric>(thin).ext_ior = 1.0f;
    const BSDFSample t =
        SampleBSDF(thin, Vec3(0, 0, 1), 0.0f, 0, 0, TransportMode::kRadiance);
    CHECK(t.pdfW == Approx(2 * 0.04 / 1.04).epsilon(1e-4));
    const BSDFSample through =
        SampleBSDF(thin, Vec3(0, 0.6f, 0.8f), 0.999f, 0, 0, TransportMode::kRadiance);
    CHECK(through.wi.z == Approx(-0.8f));
    CHECK(through.wi.y == Approx(-0.6f));
}

namespace {
// Mean and standard error of the sampled weight (one channel) at wo.
struct Albedo {
    double mean, se;
};
Albedo EstimateAlbedo(const Material& m, const Vec3& wo, int c, uint64_t key, int n) {
    Sampler s(StreamKey(23, key, StreamPurpose::kTest, 0));
    double sum = 0, sum2 = 0;
    for (int k = 0; k < n; ++k) {
        const float ul = s.Get1D(), u1 = s.Get1D(), u2 = s.Get1D();
        const BSDFSample bs = SampleBSDF(m, wo, ul, u1, u2, TransportMode::kImportance);
        const double w = bs.valid() ? double(bs.weight[c]) : 0.0;
        sum += w;
        sum2 += w * w;
    }
    const double mean = sum / n;
    return {mean, std::sqrt(std::max(0.0, sum2 / n - mean * mean) / n)};
}
}  // namespace

TEST_CASE("phong: Mitsuba 0.6's normalised lobe, lobe weights and energy scale",
          "[bsdf][models]") {
    const Material m = SponzaPhong();
    const Color d = As<Phong>(m).diffuse_reflectance,
                sp = As<Phong>(m).specular_reflectance;
    // Lobe choice by the luminance of the averages (Mitsuba 0.6 configure()).
    const auto lum = [](const Color& c) {
        return 0.212671 * c.x + 0.715160 * c.y + 0.072169 * c.z;
    };
    CHECK(As<Phong>(m).specular_sampling_weight ==
          Approx(lum(sp) / (lum(d) + lum(sp))).epsilon(1e-6));
    CHECK(As<Phong>(m).energy_scale == 1);  // 0.941 + 0.034 < 1
    CHECK_FALSE(m.IsDelta());
    CHECK_FALSE(m.IsTransmissive());
    // f = d / pi + s (n + 2) / (2 pi) cos^n alpha, alpha measured from the mirror
    // direction.
    const Vec3 wo = Dir(0.8f, 0.3f), mirror(-wo.x, -wo.y, wo.z), wi = Dir(0.5f, 2.0f);
    const double n = As<Phong>(m).exponent, ca = Dot(mirror, wi);
    REQUIRE(ca > 0);
    const Color f = EvalBSDF(m, wo, wi);
    for (int c = 0; c < 3; ++c)
        CHECK(f[c] == Approx(d[c] / M_PI + sp[c] * (n + 2) / (2 * M_PI) * std::pow(ca, n))
                          .epsilon(1e-5));
    // Symmetric in wo and wi, and one-sided: black from the back.
    CHECK(EvalBSDF(m, wi, wo).x == Approx(f.x).epsilon(1e-6));
    CHECK(IsBlack(EvalBSDF(m, -wo, -wi)));
    CHECK_FALSE(SampleBSDF(m, -wo, 0.5f, 0.5f, 0.5f, TransportMode::kRadiance).valid());
    Material two = m;
    two.twosided = true;
    CHECK(EvalBSDF(two, Vec3(wo.x, wo.y, -wo.z), Vec3(wi.x, wi.y, -wi.z)).x ==
          Approx(f.x).epsilon(1e-6));
    // At normal incidence the lobe reflects exactly s: the albedo is d + s. Sampled with
    // the lobe weights, 200k samples, within 4 standard errors.
    for (const float exponent : {1.07177f, 30.0f}) {
        Material p = m;
        As<Phong>(p).diffuse_reflectance = {0.3f, 0.3f, 0.3f};
        As<Phong>(p).specular_reflectance = {0.6f, 0.6f, 0.6f};
        As<Phong>(p).exponent = exponent;
        PrepareMaterial(p);
        const Albedo a =
            EstimateAlbedo(p, Vec3(0, 0, 1), 1, uint64_t(exponent * 100), 200000);
        INFO("n = " << exponent << " albedo " << a.mean << " +- " << a.se);
        CHECK(a.mean == Approx(0.9).margin(4 * a.se));
    }
    // d + s > 1 somewhere: both scaled by 0.99 / max(d + s) (ensureEnergyConservation).
    Material hot = Make<Phong>();
    As<Phong>(hot).diffuse_reflectance = {0.9f, 0.5f, 0.2f};
    As<Phong>(hot).specular_reflectance = {0.6f, 0.2f, 0.2f};
    PrepareMaterial(hot);
    CHECK(As<Phong>(hot).energy_scale == Approx(0.99 / 1.5));
    CHECK(EvalBSDF(hot, Vec3(0, 0, 1), Dir(0.3f, 1)).x ==
          Approx(0.99 / 1.5 * (0.9 / M_PI + 0.6 * 32 / (2 * M_PI) * std::pow(0.3, 30)))
              .epsilon(1e-5));
    CHECK(ContinuationProbability(hot) == Approx(0.99f));
    CHECK(ContinuationProbability(m) == Approx(0.941177f + 0.034039f));
}

TEST_CASE(
    "dielectric: specular_reflectance and specular_transmittance scale "
    "Mitsuba 3's lobes",
    "[bsdf][models]") {
    // Mitsuba 3 weighs reflection F R_s and transmission (1 - F) T_s (eta_t / eta_i)^-2
    // for radiance; we choose a lobe with probability P_r (F, or 1 / 0 when a scale is
    // black), so P_r weight_r and (1 - P_r) weight_t must be exactly those.
    Material glass = Make<Dielectric>();
    As<Dielectric>(glass).int_ior = 1.5f;
    As<Dielectric>(glass).ext_ior = 1.0f;
    const Color R_s(0.9f, 0.7f, 0.5f), T_s(0.3f, 0.6f, 0.9f), black(0.0f);
    struct Case {
        const char* name;
        Color R, T;
    };
    for (const Case& cs :
         {Case{"both", R_s, T_s}, Case{"no transmission", R_s, black},
          Case{"no reflection", black, T_s}, Case{"neither", black, black}}) {
        Material m = glass;
        As<Dielectric>(m).specular_reflectance = cs.R;
        As<Dielectric>(m).specular_transmittance = cs.T;
        PrepareMaterial(m);
        CHECK(m.IsDelta());
        CHECK(ContinuationProbability(m) ==
              Approx(std::max(MaxComponent(cs.R), MaxComponent(cs.T))));
        for (const float cos_o : {0.9f, 0.4f, -0.95f, -0.5f}) {  // -0.5: total reflection
            const Vec3 wo = Dir(cos_o, 0.6f);
            float cos_t, eta_it;
            const float F = FresnelDielectric(cos_o, 1.5f, cos_t, eta_it);
            const BSDFSample r = SampleBSDF(m, wo, 0.0f, 0, 0, TransportMode::kRadiance);
            const BSDFSample t =
                SampleBSDF(m, wo, 0.99999f, 0, 0, TransportMode::kRadiance);
            INFO(cs.name << " cos wo = " << cos_o << " F = " << F);
            Color expect_r = cs.R * F, expect_t = cs.T * ((1 - F) / (eta_it * eta_it));
            Color got_r(0.0f), got_t(0.0f);
            float p_r = 0;
            if (r.valid() && r.wi.z * wo.z > 0) {
                CHECK(r.delta);
                got_r = r.weight * r.pdfW;
                p_r = r.pdfW;
                // The reverse lobe probability is the forward one (bsdf.h).
                const BSDFSample back =
                    SampleBSDF(m, r.wi, 0.0f, 0, 0, TransportMode::kRadiance);
                CHECK(back.pdfW == Approx(r.pdfW));
            }
            if (t.valid() && t.wi.z * wo.z < 0) {
                CHECK(t.delta);
                got_t = t.weight * t.pdfW;
                CHECK(t.pdfW == Approx(1 - p_r).margin(1e-6));
                const BSDFSample back =
                    SampleBSDF(m, t.wi, 0.99999f, 0, 0, TransportMode::kRadiance);
                CHECK(back.pdfW == Approx(t.pdfW).epsilon(1e-4));
            }
            for (int c = 0; c < 3; ++c) {
                CHECK(got_r[c] == Approx(expect_r[c]).epsilon(1e-5).margin(1e-7));
                CHECK(got_t[c] == Approx(expect_t[c]).epsilon(1e-5).margin(1e-7));
            }
            // A black lobe is never chosen, and so no sample is spent on zero weight.
            if (IsBlack(cs.T) && !IsBlack(cs.R)) CHECK(r.pdfW == 1);
            if (IsBlack(cs.T) && !IsBlack(cs.R)) CHECK(t.wi.z * wo.z > 0);
            if (IsBlack(cs.R) && !IsBlack(cs.T) && F < 1) CHECK(t.pdfW == 1);
        }
    }
}

TEST_CASE("opacity: the null lobe, the scaled model and the delta bookkeeping",
          "[bsdf][models]") {
    Material diffuse = Make<Diffuse>();
    As<Diffuse>(diffuse).reflectance = {0.2f, 0.5f, 0.8f};
    Material masked = diffuse;
    masked.opacity = 0.3f;
    const Vec3 wo = Dir(0.6f, 0.2f), wi = Dir(0.8f, 2.5f);
    // Eval, Pdf and both MIS pdfs are the model's times o.
    float pd, pr, pd0, pr0;
    const Color f = EvalBSDF(masked, wo, wi, pd, pr, TransportMode::kRadiance);
    const Color f0 = EvalBSDF(diffuse, wo, wi, pd0, pr0, TransportMode::kRadiance);
    CHECK(f.y == Approx(0.3f * f0.y));
    CHECK(pd == Approx(0.3f * pd0));
    CHECK(pr == Approx(0.3f * pr0));
    CHECK(PdfBSDF(masked, wo, wi) == Approx(0.3f * PdfBSDF(diffuse, wo, wi)));
    CHECK(EvalBSDF(masked, wo, wi).y == Approx(f.y));
    // u_lobe >= o: the null lobe, straight through, weight one, pdfW 1 - o, delta.
    for (const Vec3& w : {wo, Vec3(-wo.x, -wo.y, -wo.z)}) {  // from either side
        const BSDFSample null =
            SampleBSDF(masked, w, 0.3f, 0.5f, 0.5f, TransportMode::kRadiance);
        REQUIRE(null.valid());
        CHECK(null.delta);
        CHECK(null.wi.x == -w.x);
        CHECK(null.wi.y == -w.y);
        CHECK(null.wi.z == -w.z);
        CHECK(null.weight.x == 1);
        CHECK(null.weight.z == 1);
        CHECK(null.pdfW == Approx(0.7f));
        // Its reverse: the same lobe with the same probability.
        const BSDFSample back =
            SampleBSDF(masked, null.wi, 0.9f, 0.5f, 0.5f, TransportMode::kRadiance);
        CHECK(back.delta);
        CHECK(back.pdfW == Approx(null.pdfW));
    }
    // u_lobe < o: the model with u_lobe / o, pdfW times o, weight unchanged.
    const auto mode = TransportMode::kRadiance;
    const BSDFSample in = SampleBSDF(masked, wo, 0.15f, 0.3f, 0.6f, mode);
    const BSDFSample ref = SampleBSDF(diffuse, wo, 0.5f, 0.3f, 0.6f, mode);
    REQUIRE(in.valid());
    CHECK_FALSE(in.delta);
    CHECK(in.wi.z == ref.wi.z);
    CHECK(in.pdfW == Approx(0.3f * ref.pdfW));
    CHECK(in.weight.z == Approx(ref.weight.z));
    // One-sided, from the back: only the null lobe acts.
    CHECK(IsBlack(EvalBSDF(masked, -wo, -wi)));
    CHECK_FALSE(
        SampleBSDF(masked, -wo, 0.1f, 0.5f, 0.5f, TransportMode::kRadiance).valid());
    // A masked surface responds on both sides (the integrators' "front-only" test).
    CHECK(masked.IsTransmissive());
    CHECK_FALSE(diffuse.IsTransmissive());
    // Delta-ness: a masked non-delta model is mixed, a masked delta one stays delta, and
    // opacity 0 leaves only the null lobe.
    CHECK_FALSE(masked.IsDelta());
    Material glass = Make<Dielectric>();
    glass.opacity = 0.5f;
    CHECK(glass.IsDelta());
    float cos_t, eta_it;
    const float F = FresnelDielectric(
        wo.z, As<Dielectric>(glass).int_ior / As<Dielectric>(glass).ext_ior, cos_t,
        eta_it);
    const BSDFSample g = SampleBSDF(glass, wo, 0.0f, 0, 0, TransportMode::kRadiance);
    CHECK(g.delta);
    CHECK(g.wi.z == Approx(wo.z));      // u_lobe / o = 0 < F: the mirror
    CHECK(g.pdfW == Approx(0.5f * F));  // o times the lobe probability
    CHECK(g.weight.x == Approx(1));
    Material clear = diffuse;
    clear.opacity = 0;
    CHECK(clear.IsDelta());
    CHECK(IsBlack(EvalBSDF(clear, wo, wi)));
    const BSDFSample c =
        SampleBSDF(clear, wo, 0.0f, 0.5f, 0.5f, TransportMode::kRadiance);
    CHECK(c.delta);
    CHECK(c.pdfW == 1);
    // Russian roulette: masked materials always survive (the null lobe's weight is one),
    // whatever the opacity, and so do materials whose opacity comes from a texture.
    Material black = Make<Diffuse>();
    As<Diffuse>(black).reflectance = Color(0.0f);
    CHECK(ContinuationProbability(black) == 0);
    black.opacity = 0.5f;
    CHECK(ContinuationProbability(black) == 1);
    Material textured = diffuse;
    textured.opacity_texture = 0;
    CHECK(textured.IsMasked());
    CHECK(ContinuationProbability(textured) == 1);
    CHECK(ContinuationProbability(diffuse) == Approx(0.8f));
    // Fixed by PrepareMaterial: a per-hit copy with other (texture) values keeps it.
    Material leaf = diffuse;
    leaf.opacity_texture = 3;
    leaf.reflectance_texture = 4;
    As<Diffuse>(leaf).reflectance =
        Color(0.9f);  // the texture's maximum, as the loader would put it
    PrepareMaterial(leaf);
    Material hit = leaf;
    hit.opacity = 1;
    As<Diffuse>(hit).reflectance = Color(0.05f);
    CHECK(ContinuationProbability(hit) == ContinuationProbability(leaf));
    Material paper = diffuse;
    paper.reflectance_texture = 4;
    As<Diffuse>(paper).reflectance = Color(0.9f);
    PrepareMaterial(paper);
    Material paper_hit = paper;
    As<Diffuse>(paper_hit).reflectance = Color(0.05f);
    CHECK(ContinuationProbability(paper_hit) == Approx(0.9f));
}

TEST_CASE("white furnace with opacity: total = opacity * albedo + (1 - opacity)",
          "[bsdf][models]") {
    uint64_t key = 1000;
    const int n = 100000;
    for (const Model& md : AllModels()) {
        if (!md.m.IsMasked()) continue;
        Material bare = md.m;
        bare.opacity = 1;
        const float o = md.m.opacity;
        std::vector<Vec3> dirs = {Dir(0.9f, 0.4f), Dir(0.3f, 1.9f)};
        dirs.push_back(
            Dir(-0.7f, 0.8f));  // the back: a one-sided model passes 1 - o only
        for (const Vec3& wo : dirs)
            for (int c = 0; c < 3; c += 2) {
                const Albedo masked = EstimateAlbedo(md.m, wo, c, ++key, n);
                const Albedo model = EstimateAlbedo(bare, wo, c, ++key, n);
                const double expect = o * model.mean + (1 - o);
                const double se =
                    std::sqrt(masked.se * masked.se + o * o * model.se * model.se);
                INFO(md.name << " wo.z = " << wo.z << " channel " << c << " total "
                             << masked.mean << " +- " << masked.se << " model albedo "
                             << model.mean);
                CHECK(masked.mean == Approx(expect).margin(4 * se + 1e-6));
                CHECK(masked.mean <= 1 + 4 * masked.se);
            }
    }
}

TEST_CASE("scene JSON: every model's keys parse, unknown keys and bad ranges are errors",
          "[bsdf][models][scene]") {
    const auto scene = [](const std::string& material) {
        return std::string(R"({"camera": {"type": "perspective", "eye": [0,0,5],
            "target": [0,0,0], "up": [0,1,0], "fov": 40, "width": 4, "height": 4},
            "materials": {"M": )") +
               material +
               R"(}, "shapes": [{"type": "rectangle", "material": "M", "emitter":
               {"type": "area", "radiance": [1,1,1]}}]})";
    };
    const std::string origin = "/tmp/lf_test/scene.json";
    const Scene s = ParseScene(scene(R"({"type": "roughplastic", "distribution": "ggx",
        "alpha": 0.25, "int_ior": 1.5, "ext_ior": 1, "diffuse_reflectance": [0.5, 0.4, 0.3],
        "specular_reflectance": [1, 1, 1], "nonlinear": true, "twosided": true})"),
                               origin);
    const Material& m = s.materials[0];
    CHECK(m.Is<RoughPlastic>());
    CHECK(As<RoughPlastic>(m).distribution.type == MicrofacetType::kGGX);
    CHECK(As<RoughPlastic>(m).distribution.alpha == Approx(0.25f));
    CHECK(As<RoughPlastic>(m).nonlinear);
    CHECK(m.prepared);
    CHECK(As<RoughPlastic>(m).internal_reflectance >
          0.4f);  // a rough coat traps light inside
    for (const char* text :
         {R"({"type": "roughconductor", "distribution": "beckmann", "alpha": 0.1,
              "eta": [-0.05, 4.1, 4.7], "k": [0.03, 0.09, 1.3], "specular_reflectance": [1,1,1]})",
          R"({"type": "roughdielectric", "alpha": 0.2, "int_ior": 1.5,
              "specular_transmittance": [0, 0, 0]})",
          R"({"type": "thindielectric", "int_ior": 1.5, "ext_ior": 1})",
          R"({"type": "plastic", "diffuse_reflectance": [1, 1, 1], "nonlinear": true})",
          R"({"type": "roughdiffuse", "reflectance": [0.5, 0.5, 0.5], "alpha": 0.6})"})
        CHECK_NOTHROW(ParseScene(scene(text), origin));
    const auto expect_error = [&](const std::string& text, const std::string& fragment) {
        try {
            ParseScene(scene(text), origin);
            FAIL("no error for " << text);
        } catch (const SceneError& e) {
            INFO(e.what());
            CHECK(std::string(e.what()).find(fragment) != std::string::npos);
        }
    };
    expect_error(R"({"type": "roughconductor", "roughness": 0.1})",
                 "materials.M.roughness");
    expect_error(R"({"type": "roughconductor", "alpha": 3})", "materials.M.alpha");
    expect_error(R"({"type": "roughdielectric", "distribution": "phong"})",
                 "materials.M.distribution");
    expect_error(R"({"type": "thindielectric", "alpha": 0.1})", "materials.M.alpha");
    expect_error(R"({"type": "plastic", "diffuse_reflectance": [2, 0, 0]})",
                 "materials.M.diffuse_reflectance");
    expect_error(R"({"type": "plastic", "int_ior": 1, "ext_ior": 1})", "invisible");
    expect_error(R"({"type": "roughdiffuse", "alpha": -1})", "materials.M.alpha");
    expect_error(R"({"type": "velvet"})", "materials.M.type");
}

namespace {
// A one-material scene for the loader cases below.
const std::string kOrigin = "/tmp/lf_test/scene.json";
std::string MaterialScene(const std::string& material) {
    return std::string(R"({"camera": {"type": "perspective", "eye": [0,0,5],
        "target": [0,0,0], "up": [0,1,0], "fov": 40, "width": 4, "height": 4},
        "materials": {"M": )") +
           material +
           R"(}, "shapes": [{"type": "rectangle", "material": "M", "emitter":
           {"type": "area", "radiance": [1,1,1]}}]})";
}
Material LoadMaterial(const std::string& text) {
    return ParseScene(MaterialScene(text), kOrigin).materials[0];
}
// The error names the file and contains `fragment` (the JSON path and what is wrong).
void ExpectMaterialError(const std::string& text, const std::string& fragment) {
    try {
        ParseScene(MaterialScene(text), kOrigin);
        FAIL("no error for " << text);
    } catch (const SceneError& e) {
        INFO(text << " -> " << e.what());
        CHECK(std::string(e.what()).find(fragment) != std::string::npos);
        CHECK(std::string(e.what()).find(kOrigin) != std::string::npos);
    }
}
}  // namespace

TEST_CASE("scene JSON: dielectric specular_reflectance and specular_transmittance",
          "[bsdf][models][scene]") {
    // living-room-2's glass.
    const Material mirror_glass = LoadMaterial(R"({"type": "dielectric", "int_ior": 1.5,
        "ext_ior": 1, "specular_transmittance": [0, 0, 0]})");
    CHECK(mirror_glass.Is<Dielectric>());
    CHECK(IsBlack(As<Dielectric>(mirror_glass).specular_transmittance));
    CHECK(As<Dielectric>(mirror_glass).specular_reflectance.x == 1);
    CHECK(As<Dielectric>(
              LoadMaterial(
                  R"({"type": "dielectric", "specular_reflectance": [0.5, 0.5, 0.5]})"))
              .specular_reflectance.z == Approx(0.5f));
    const Material def = LoadMaterial(R"({"type": "dielectric"})");
    CHECK(As<Dielectric>(def).specular_reflectance.y == 1);
    CHECK(As<Dielectric>(def).specular_transmittance.y == 1);
    ExpectMaterialError(
        R"({"type": "dielectric", "specular_transmittance": [0, 0, -0.1]})",
        "materials.M.specular_transmittance");
    ExpectMaterialError(R"({"type": "dielectric", "specular_reflectance": [1, 2, 1]})",
                        "materials.M.specular_reflectance: component 1");
    ExpectMaterialError(R"({"type": "dielectric", "specular_transmittance": 0})",
                        "materials.M.specular_transmittance");
    ExpectMaterialError(R"({"type": "dielectric", "alpha": 0.1})",
                        "materials.M.alpha: unknown key");
}

TEST_CASE("scene JSON: phong keys, defaults and bad values", "[bsdf][models][scene]") {
    // Mitsuba 0.6's defaults (0.5, 0.2, 30), and Sponza's vault.
    const Material def = LoadMaterial(R"({"type": "phong"})");
    CHECK(def.Is<Phong>());
    CHECK(As<Phong>(def).diffuse_reflectance.y == Approx(0.5f));
    CHECK(As<Phong>(def).specular_reflectance.y == Approx(0.2f));
    CHECK(As<Phong>(def).exponent == 30);
    CHECK_FALSE(def.twosided);
    CHECK(def.prepared);
    const Material vault = LoadMaterial(R"({"type": "phong",
        "diffuse_reflectance": [0.941177, 0.866667, 0.737255],
        "specular_reflectance": [0.034039, 0.032314, 0.029333], "exponent": 1.07177})");
    CHECK(As<Phong>(vault).exponent == Approx(1.07177f));
    CHECK(As<Phong>(vault).specular_sampling_weight ==
          Approx(As<Phong>(SponzaPhong()).specular_sampling_weight));
    CHECK(LoadMaterial(R"({"type": "phong", "twosided": true})").twosided);
    ExpectMaterialError(R"({"type": "phong", "alpha": 0.1})",
                        "materials.M.alpha: unknown key");
    ExpectMaterialError(R"({"type": "phong", "reflectance": [1, 1, 1]})",
                        "materials.M.reflectance");
    ExpectMaterialError(R"({"type": "phong", "exponent": -1})",
                        "materials.M.exponent: value -1");
    ExpectMaterialError(R"({"type": "phong", "exponent": "high"})",
                        "materials.M.exponent: expected a number");
    ExpectMaterialError(R"({"type": "phong", "specular_reflectance": [0, 1.5, 0]})",
                        "materials.M.specular_reflectance");
    ExpectMaterialError(R"({"type": "phong", "nonlinear": true})",
                        "materials.M.nonlinear");
}

TEST_CASE("scene JSON: opacity on every material type", "[bsdf][models][scene]") {
    CHECK(LoadMaterial(R"({"type": "diffuse", "reflectance": [1, 1, 1]})").opacity == 1);
    // living-room-2's lampshade and blind, and every other type.
    CHECK(LoadMaterial(
              R"({"type": "diffuse", "reflectance": [1, 1, 1], "opacity": 0.893289})")
              .opacity == Approx(0.893289f));
    for (const char* text :
         {R"({"type": "diffuse", "reflectance": [1, 1, 1], "twosided": true,
              "opacity": 0.978132})",
          R"({"type": "conductor", "opacity": 0.5})",
          R"({"type": "dielectric", "opacity": 0.5})",
          R"({"type": "roughconductor", "opacity": 0.5})",
          R"({"type": "roughdielectric", "opacity": 0.5})",
          R"({"type": "thindielectric", "opacity": 0.5})",
          R"({"type": "plastic", "opacity": 0.5})",
          R"({"type": "roughplastic", "opacity": 0.5})",
          R"({"type": "roughdiffuse", "opacity": 0.5})",
          R"({"type": "phong", "opacity": 0})"}) {
        INFO(text);
        const Material m = LoadMaterial(text);
        CHECK(m.opacity < 1);
        CHECK(m.IsMasked());
        CHECK(m.IsTransmissive());
    }
    ExpectMaterialError(
        R"({"type": "diffuse", "reflectance": [1, 1, 1], "opacity": 1.5})",
        "materials.M.opacity: value 1.5 outside [0, 1]");
    ExpectMaterialError(R"({"type": "plastic", "opacity": -0.1})", "materials.M.opacity");
    ExpectMaterialError(R"({"type": "conductor", "opacity": [0.5, 0.5, 0.5]})",
                        "materials.M.opacity: expected a number");
    ExpectMaterialError(
        R"({"type": "roughdiffuse", "opacity": {"type": "bitmap", "file": "a.png"}})",
        "materials.M.opacity.file: file 'a.png' not found");
    ExpectMaterialError(R"({"type": "roughdiffuse", "opacity": {"type": "checker"}})",
                        "materials.M.opacity.type: unknown texture type 'checker'");
    ExpectMaterialError(R"({"type": "phong", "opacity": "half"})", "materials.M.opacity");
}

TEST_CASE("roughplastic's coat transmittance is Mitsuba 3's eval_transmittance",
          "[bsdf][models]") {
    // Mitsuba 3.9 tabulates t(mu) = E[(1 - F(w.m)) G1(w_t, m)] over the normals m visible
    // from w (w_t refracted), not 1 - R(mu): the refracted ray's masking loses energy
    // too. Recomputed here by quadrature over m in spherical coordinates, independently
    // of the samplers the material uses. (Checked against mitsuba 3.9.1's roughplastic
    // eval: GGX 0.15 / 0.4 and Beckmann 0.15, nonlinear or not, within 0.3%.)
    for (MicrofacetType type : {MicrofacetType::kGGX, MicrofacetType::kBeckmann}) {
        Material material = Make<RoughPlastic>();
        RoughPlastic& m = As<RoughPlastic>(material);
        m.distribution.type = type;
        m.distribution.alpha = 0.15f;
        m.int_ior = 1.5f;
        m.ext_ior = 1.0f;
        PrepareMaterial(material);
        for (int i : {3, 10, 32, 63}) {
            const float mu =
                std::max(1e-6f, float(i) / float(kRoughTransmittanceRes - 1));
            const Vec3 w(std::sqrt(1 - mu * mu), 0, mu);
            double t = 0;
            const int nt = 1200, np = 240;
            for (int a = 0; a < nt; ++a) {
                const double th = (a + 0.5) / nt * (kPi / 2);
                for (int b = 0; b < np; ++b) {
                    const double ph = (b + 0.5) / np * 2 * kPi;
                    const Vec3 h(float(std::sin(th) * std::cos(ph)),
                                 float(std::sin(th) * std::sin(ph)), float(std::cos(th)));
                    const float dot_w = Dot(w, h);
                    if (dot_w <= 0) continue;
                    const double dw = std::sin(th) * (kPi / 2 / nt) * (2 * kPi / np);
                    const double visible =
                        m.distribution.G1(w, h) * dot_w * m.distribution.D(h) / w.z;
                    float cos_t, eta_it;
                    const float F = FresnelDielectric(dot_w, 1.5f, cos_t, eta_it);
                    if (F >= 1) continue;
                    const Vec3 wt = Normalize(-w / eta_it + h * (dot_w / eta_it + cos_t));
                    if (wt.z >= 0) continue;
                    t += visible * (1 - F) * m.distribution.G1(wt, h) * dw;
                }
            }
            INFO("type " << int(type) << " mu " << mu);
            CHECK(m.external_transmittance[size_t(i)] == Approx(t).margin(2e-3));
        }
    }
}
