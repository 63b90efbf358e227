// The scene loader: scenes/FORMAT.md's JSON into a Scene, strictly. Each JSON object is
// read through a Reader that knows its path ("shapes[2].emitter") and the keys it may
// hold; every value is checked (type, range, finiteness) where it is read, so a message
// can always name the file and the field.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>

#include "core/image_io.h"
#include "core/scene.h"
#include "core/sky.h"

namespace lumenfarm {

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

std::string Fmt(double d) {
    std::ostringstream s;
    s << d;
    return s.str();
}

class Reader {
  public:
    Reader(const json& j, std::string origin, std::string where,
           std::initializer_list<const char*> allowed)
        : j_(j), origin_(std::move(origin)), where_(std::move(where)) {
        if (!j_.is_object()) Fail("expected an object");
        std::set<std::string> ok(allowed.begin(), allowed.end());
        for (auto it = j_.begin(); it != j_.end(); ++it)
            if (!ok.count(it.key())) Fail(it.key(), "unknown key");
    }
    // An object whose keys are names (a map), not a fixed vocabulary.
    struct AnyKeys {};
    Reader(const json& j, std::string origin, std::string where, AnyKeys)
        : j_(j), origin_(std::move(origin)), where_(std::move(where)) {
        if (!j_.is_object()) Fail("expected an object");
    }

    [[noreturn]] void Fail(const std::string& what) const {
        throw SceneError(origin_ + ": " + (where_.empty() ? "(top level)" : where_) +
                         ": " + what);
    }
    [[noreturn]] void Fail(const std::string& key, const std::string& what) const {
        throw SceneError(origin_ + ": " + Path(key) + ": " + what);
    }
    std::string Path(const std::string& key) const {
        return where_.empty() ? key : where_ + "." + key;
    }
    bool Has(const char* key) const { return j_.contains(key); }
    const json& Raw(const char* key) const {
        if (!Has(key)) Fail(key, "missing");
        return j_.at(key);
    }

    float Number(const char* key, float lo, float hi) const {
        const json& v = Raw(key);
        if (!v.is_number()) Fail(key, "expected a number");
        const double d = v.get<double>();
        if (!std::isfinite(d)) Fail(key, "not finite");
        if (d < lo || d > hi)
            Fail(key, "value " + Fmt(d) + " outside [" + Fmt(lo) + ", " + Fmt(hi) + "]");
        return float(d);
    }
    float Number(const char* key, float lo, float hi, float dflt) const {
        return Has(key) ? Number(key, lo, hi) : dflt;
    }
    int Integer(const char* key, int lo, int hi) const {
        const json& v = Raw(key);
        if (!v.is_number_integer()) Fail(key, "expected an integer");
        const long long d = v.get<long long>();
        if (d < lo || d > hi)
            Fail(key, "value " + std::to_string(d) + " outside [" + std::to_string(lo) +
                          ", " + std::to_string(hi) + "]");
        return int(d);
    }
    bool Bool(const char* key, bool dflt) const {
        if (!Has(key)) return dflt;
        if (!Raw(key).is_boolean()) Fail(key, "expected true or false");
        return Raw(key).get<bool>();
    }
    std::string String(const char* key) const {
        if (!Raw(key).is_string()) Fail(key, "expected a string");
        return Raw(key).get<std::string>();
    }
    std::vector<double> Array(const char* key, size_t n) const {
        const json& v = Raw(key);
        if (!v.is_array() || v.size() != n)
            Fail(key, "expected an array of " + std::to_string(n) + " numbers");
        std::vector<double> out;
        for (size_t i = 0; i < n; ++i) {
            if (!v[i].is_number())
                Fail(key, "element " + std::to_string(i) + " is not a number");
            const double d = v[i].get<double>();
            if (!std::isfinite(d))
                Fail(key, "element " + std::to_string(i) + " is not finite");
            out.push_back(d);
        }
        return out;
    }
    Vec3 Vector(const char* key) const {
        const auto a = Array(key, 3);
        return {float(a[0]), float(a[1]), float(a[2])};
    }
    // A 3-vector whose components lie in [-bound, bound] (checked before rounding to
    // float).
    Vec3 Vector(const char* key, double bound) const {
        const auto a = Array(key, 3);
        for (size_t i = 0; i < 3; ++i)
            if (std::fabs(a[i]) > bound)
                Fail(key, "component " + std::to_string(i) + " = " + Fmt(a[i]) +
                              " outside [" + Fmt(-bound) + ", " + Fmt(bound) + "]");
        return {float(a[0]), float(a[1]), float(a[2])};
    }
    Color RGB(const char* key, float lo, float hi) const {
        const Vec3 c = Vector(key);
        for (int i = 0; i < 3; ++i)
            if (c[i] < lo || c[i] > hi)
                Fail(key, "component " + std::to_string(i) + " = " + Fmt(c[i]) +
                              " outside [" + Fmt(lo) + ", " + Fmt(hi) + "]");
        return c;
    }
    Transform Matrix(const char* key) const {
        Transform t;
        if (!Has(key)) return t;
        const auto a = Array(key, 16);
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) t.m[r][c] = a[size_t(4 * r + c)];
        if (t.m[3][0] != 0 || t.m[3][1] != 0 || t.m[3][2] != 0 || t.m[3][3] != 1)
            Fail(key, "the last row must be 0 0 0 1 (affine transforms only)");
        if (std::fabs(t.Determinant3()) < 1e-30)
            Fail(key, "singular (zero volume) transform");
        return t;
    }
    const std::string& origin() const { return origin_; }

  private:
    const json& j_;
    std::string origin_, where_;
};

constexpr float kBig = 1e30f;

std::string ResolveAsset(const std::string& file, const fs::path& scene_dir,
                         const std::string& assets_path, const Reader& r, InputKind kind,
                         const FileAccess& access);

// Loads the bitmap textures materials name (each file once) into the scene's list.
struct TextureLoader {
    fs::path scene_dir;
    std::string assets_path;
    FileAccess access;
    std::vector<std::shared_ptr<const Texture>>* textures;
    TextureCache cache;

    // A `{"type": "bitmap", ...}` object (FORMAT.md, textures): its index in the scene's
    // list and the largest value it can give (per channel for a colour; `scalar` for
    // opacity, Mitsuba's eval_1).
    int Load(const json& j, const std::string& origin, const std::string& where,
             bool scalar, Color& max_value) {
        const Reader r(j, origin, where, {"type", "file", "raw", "filter"});
        if (r.String("type") != "bitmap")
            r.Fail("type",
                   "unknown texture type '" + r.String("type") + "' (expected bitmap)");
        TextureFilter filter = TextureFilter::kBilinear;
        if (r.Has("filter")) {
            const auto f = TextureFilterFromName(r.String("filter"));
            if (!f)
                r.Fail("filter",
                       "expected bilinear or nearest, got '" + r.String("filter") + "'");
            filter = *f;
        }
        const std::string file = ResolveAsset(r.String("file"), scene_dir, assets_path, r,
                                              InputKind::kTexture, access);
        std::shared_ptr<const Texture> tex;
        try {
            tex = cache.Get(file, r.Bool("raw", false), filter);
        } catch (const ImageError& e) {
            r.Fail("file", e.what());
        } catch (const std::bad_alloc&) {
            r.Fail("file", "cannot allocate the memory to hold the texels of " + file);
        }
        // A reflectance must be in [0, 1] (and finite) everywhere, as an opacity must;
        // one bad texel would give invalid samples (NaN or negative pixels) wherever it
        // is read.
        if (const auto bad = FirstTexelOutside(*tex->grid(), 0.0f, 1.0f))
            r.Fail("file", file + ": texel (" + std::to_string(bad->x) + ", " +
                               std::to_string(bad->y) + ") channel " +
                               std::to_string(bad->channel) + " is " + Fmt(bad->value) +
                               (scalar ? ": an opacity" : ": a reflectance") +
                               " texture must stay in [0, 1]");
        // The extremes are texel values (bilinear weights are convex): scan the centres.
        Color hi(0.0f);
        for (int y = 0; y < tex->height(); ++y)
            for (int x = 0; x < tex->width(); ++x) {
                const Vec2 uv((float(x) + 0.5f) / float(tex->width()),
                              (float(y) + 0.5f) / float(tex->height()));
                if (scalar)
                    hi = Max(hi, Color(std::clamp(tex->EvalScalar(uv), 0.0f, 1.0f)));
                else
                    hi = Max(hi, tex->Eval(uv));
            }
        if (!scalar && MaxComponent(hi) > 1)
            r.Fail("file",
                   "texel values above 1: a reflectance texture must stay in [0, 1]");
        max_value = hi;
        for (size_t i = 0; i < textures->size(); ++i)
            if ((*textures)[i] == tex) return int(i);
        textures->push_back(tex);
        return int(textures->size() - 1);
    }
};

// ---- Materials: one parse function per model (core/bsdfs/), each reading exactly the
// keys FORMAT.md lists for it, with Mitsuba's names and defaults (the model struct's).

// One material's JSON object, and the readers of the keys several models share.
struct MaterialSource {
    const json& j;
    const std::string& origin;
    const std::string& where;
    TextureLoader& textures;

    // The object read with the model's keys (`type`, the adapters' keys and its own).
    Reader Keys(std::initializer_list<const char*> allowed) const {
        return Reader(j, origin, where, allowed);
    }
    // A conductor's complex IOR: both of eta and k, or neither (left as they are).
    static void ComplexIOR(const Reader& r, Color& eta, Color& k) {
        if (r.Has("eta") != r.Has("k"))
            r.Fail("conductor needs both eta and k, or neither");
        if (r.Has("eta")) {
            // Fresnel depends on eta^2 only; fitted RGB data may carry a slightly
            // negative eta.
            eta = r.RGB("eta", -100, 100);
            k = r.RGB("k", 0, 100);
        }
    }
    // A dielectric interface; the fields' values are the defaults.
    static void InterfaceIOR(const Reader& r, float& int_ior, float& ext_ior) {
        int_ior = r.Number("int_ior", 1e-3f, 100, int_ior);
        ext_ior = r.Number("ext_ior", 1e-3f, 100, ext_ior);
        if (int_ior == ext_ior)
            r.Fail("int_ior equals ext_ior: the interface is invisible");
    }
    static void Microfacet(const Reader& r, MicrofacetDistribution& d) {
        const std::string name =
            r.Has("distribution") ? r.String("distribution") : "beckmann";
        if (name == "beckmann")
            d.type = MicrofacetType::kBeckmann;
        else if (name == "ggx")
            d.type = MicrofacetType::kGGX;
        else
            r.Fail("distribution", "expected beckmann or ggx, got '" + name + "'");
        d.alpha = r.Number("alpha", 1e-4f, 1, 0.1f);
    }
    static void OptionalRGB(const Reader& r, const char* key, Color& out) {
        if (r.Has(key)) out = r.RGB(key, 0, 1);
    }
    // A reflectance that may be a texture: the material keeps the texture's maximum
    // (which fixes its continuation probability, core/bsdf.h) and the texture's index.
    void Texturable(const Reader& r, const char* key, Color& out, Material& m) const {
        if (!r.Has(key)) return;
        if (r.Raw(key).is_object()) {
            m.reflectance_texture =
                textures.Load(r.Raw(key), origin, r.Path(key), false, out);
            if (IsBlack(out)) r.Fail(key, "the texture is black everywhere");
        } else {
            out = r.RGB(key, 0, 1);
        }
    }
};

void ParseDiffuse(const MaterialSource& src, Material& m) {
    const Reader r = src.Keys({"type", "reflectance", "twosided", "opacity"});
    Diffuse model;
    if (!r.Has("reflectance")) r.Fail("reflectance", "missing");
    src.Texturable(r, "reflectance", model.reflectance, m);
    m.twosided = r.Bool("twosided", false);
    m.model = model;
}

void ParseRoughDiffuse(const MaterialSource& src, Material& m) {
    const Reader r = src.Keys({"type", "reflectance", "alpha", "twosided", "opacity"});
    RoughDiffuse model;
    src.Texturable(r, "reflectance", model.reflectance, m);
    model.alpha = r.Number("alpha", 0, 1, model.alpha);
    m.twosided = r.Bool("twosided", false);
    m.model = model;
}

void ParseConductor(const MaterialSource& src, Material& m) {
    const Reader r =
        src.Keys({"type", "eta", "k", "specular_reflectance", "twosided", "opacity"});
    Conductor model;
    MaterialSource::ComplexIOR(r, model.eta, model.k);
    MaterialSource::OptionalRGB(r, "specular_reflectance", model.specular_reflectance);
    m.twosided = r.Bool("twosided", false);
    m.model = model;
}

void ParseRoughConductor(const MaterialSource& src, Material& m) {
    const Reader r = src.Keys({"type", "distribution", "alpha", "eta", "k",
                               "specular_reflectance", "twosided", "opacity"});
    RoughConductor model;
    MaterialSource::Microfacet(r, model.distribution);
    MaterialSource::ComplexIOR(r, model.eta, model.k);
    MaterialSource::OptionalRGB(r, "specular_reflectance", model.specular_reflectance);
    m.twosided = r.Bool("twosided", false);
    m.model = model;
}

// dielectric, thindielectric and roughdielectric share their interface keys.
template <class M>
void ParseInterface(const Reader& r, M& model) {
    MaterialSource::InterfaceIOR(r, model.int_ior, model.ext_ior);
    MaterialSource::OptionalRGB(r, "specular_reflectance", model.specular_reflectance);
    MaterialSource::OptionalRGB(r, "specular_transmittance",
                                model.specular_transmittance);
}

// dielectric and thindielectric: the same keys (SmoothInterface).
template <class M>
void ParseSmoothInterface(const MaterialSource& src, Material& m) {
    const Reader r = src.Keys({"type", "int_ior", "ext_ior", "specular_reflectance",
                               "specular_transmittance", "opacity"});
    M model;
    ParseInterface(r, model);
    m.model = model;
}

void ParseRoughDielectric(const MaterialSource& src, Material& m) {
    const Reader r =
        src.Keys({"type", "distribution", "alpha", "int_ior", "ext_ior",
                  "specular_reflectance", "specular_transmittance", "opacity"});
    RoughDielectric model;
    MaterialSource::Microfacet(r, model.distribution);
    ParseInterface(r, model);
    m.model = model;
}

// plastic and roughplastic share the coat's and the base's keys.
template <class M>
void ParseCoated(const MaterialSource& src, const Reader& r, M& model, Material& m) {
    MaterialSource::InterfaceIOR(r, model.int_ior, model.ext_ior);
    src.Texturable(r, "diffuse_reflectance", model.diffuse_reflectance, m);
    MaterialSource::OptionalRGB(r, "specular_reflectance", model.specular_reflectance);
    model.nonlinear = r.Bool("nonlinear", false);
    m.twosided = r.Bool("twosided", false);
}

void ParsePlastic(const MaterialSource& src, Material& m) {
    const Reader r =
        src.Keys({"type", "int_ior", "ext_ior", "diffuse_reflectance",
                  "specular_reflectance", "nonlinear", "twosided", "opacity"});
    Plastic model;
    ParseCoated(src, r, model, m);
    m.model = model;
}

void ParseRoughPlastic(const MaterialSource& src, Material& m) {
    const Reader r = src.Keys({"type", "distribution", "alpha", "int_ior", "ext_ior",
                               "diffuse_reflectance", "specular_reflectance", "nonlinear",
                               "twosided", "opacity"});
    RoughPlastic model;
    MaterialSource::Microfacet(r, model.distribution);
    ParseCoated(src, r, model, m);
    m.model = model;
}

void ParsePhong(const MaterialSource& src, Material& m) {
    const Reader r = src.Keys({"type", "diffuse_reflectance", "specular_reflectance",
                               "exponent", "twosided", "opacity"});
    Phong model;  // Mitsuba 0.6's defaults: 0.5, 0.2, 30
    src.Texturable(r, "diffuse_reflectance", model.diffuse_reflectance, m);
    MaterialSource::OptionalRGB(r, "specular_reflectance", model.specular_reflectance);
    model.exponent = r.Number("exponent", 0, 1e5f, model.exponent);
    m.twosided = r.Bool("twosided", false);
    m.model = model;
}

Material ParseMaterial(const json& j, const std::string& origin, const std::string& where,
                       TextureLoader& textures) {
    Material m;
    const Reader probe(
        j, origin, where,
        {"type", "reflectance", "twosided", "eta", "k", "specular_reflectance", "int_ior",
         "ext_ior", "distribution", "alpha", "specular_transmittance",
         "diffuse_reflectance", "nonlinear", "exponent", "opacity"});
    const std::string type = probe.String("type");
    using Parse = void (*)(const MaterialSource&, Material&);
    static constexpr std::pair<const char*, Parse> kModels[] = {
        {"diffuse", ParseDiffuse},
        {"conductor", ParseConductor},
        {"dielectric", ParseSmoothInterface<Dielectric>},
        {"roughconductor", ParseRoughConductor},
        {"roughdielectric", ParseRoughDielectric},
        {"thindielectric", ParseSmoothInterface<ThinDielectric>},
        {"plastic", ParsePlastic},
        {"roughplastic", ParseRoughPlastic},
        {"roughdiffuse", ParseRoughDiffuse},
        {"phong", ParsePhong},
    };
    const auto model =
        std::find_if(std::begin(kModels), std::end(kModels),
                     [&](const auto& entry) { return type == entry.first; });
    if (model == std::end(kModels))
        probe.Fail("type",
                   "unknown material type '" + type +
                       "' (expected diffuse, conductor, dielectric, roughconductor, "
                       "roughdielectric, thindielectric, plastic, roughplastic, "
                       "roughdiffuse or phong)");
    model->second(MaterialSource{j, origin, where, textures}, m);
    // Mitsuba's `mask` adapter, on any type (core/bsdf.h): a number or a texture (its
    // eval_1: luminance for a colour file, whose alpha Mitsuba drops).
    if (probe.Has("opacity") && probe.Raw("opacity").is_object()) {
        Color hi;
        m.opacity_texture =
            textures.Load(probe.Raw("opacity"), origin, probe.Path("opacity"), true, hi);
        m.opacity = hi.x;
    } else {
        m.opacity = probe.Number("opacity", 0, 1, 1.0f);
    }
    PrepareMaterial(m);
    if (const Phong* phong = std::get_if<Phong>(&m.model);
        phong && phong->energy_scale < 1)
        spdlog::warn(
            "{}: {}: diffuse_reflectance + specular_reflectance exceeds 1; both are "
            "scaled by {} (Mitsuba 0.6's ensureEnergyConservation)",
            origin, where, phong->energy_scale);
    return m;
}

// Appends a transformed unit primitive (Mitsuba's rectangle or cube) to a mesh, with
// winding that makes the face normal equal the transformed local normal.
void AddQuad(TriangleMesh& mesh, const Transform& t, const Vec3 corners[4]) {
    const uint32_t base = uint32_t(mesh.positions.size());
    for (int i = 0; i < 4; ++i) mesh.positions.push_back(t.Point(corners[i]));
    const bool flip = t.Determinant3() < 0;  // a reflection reverses the winding
    const uint32_t tri[6] = {0, 1, 2, 0, 2, 3};
    for (int i = 0; i < 6; i += 3) {
        mesh.indices.push_back(base + tri[i]);
        mesh.indices.push_back(base + (flip ? tri[i + 2] : tri[i + 1]));
        mesh.indices.push_back(base + (flip ? tri[i + 1] : tri[i + 2]));
    }
}

TriangleMesh MakeRectangle(const Transform& t) {
    TriangleMesh mesh;
    const Vec3 c[4] = {
        {-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};  // CCW seen from +z
    AddQuad(mesh, t, c);
    return mesh;
}

TriangleMesh MakeCube(const Transform& t) {
    TriangleMesh mesh;
    // Each face's corners counter-clockwise seen from outside.
    const Vec3 faces[6][4] = {
        {{-1, -1, 1}, {1, -1, 1}, {1, 1, 1}, {-1, 1, 1}},      // +z
        {{-1, -1, -1}, {-1, 1, -1}, {1, 1, -1}, {1, -1, -1}},  // -z
        {{1, -1, -1}, {1, 1, -1}, {1, 1, 1}, {1, -1, 1}},      // +x
        {{-1, -1, -1}, {-1, -1, 1}, {-1, 1, 1}, {-1, 1, -1}},  // -x
        {{-1, 1, -1}, {-1, 1, 1}, {1, 1, 1}, {1, 1, -1}},      // +y
        {{-1, -1, -1}, {1, -1, -1}, {1, -1, 1}, {-1, -1, 1}},  // -y
    };
    for (const auto& f : faces) AddQuad(mesh, t, f);
    return mesh;
}

// The first candidate that exists, checked (CheckInputFile) as a file of `kind`.
std::string ResolveAsset(const std::string& file, const fs::path& scene_dir,
                         const std::string& assets_path, const Reader& r, InputKind kind,
                         const FileAccess& access) {
    auto checked = [&](const fs::path& p) {
        try {
            CheckInputFile(p.string(), kind, access);
        } catch (const SceneError& e) {
            r.Fail("file", e.what());
        }
        return p.string();
    };
    std::vector<fs::path> tried;
    const fs::path rel(file);
    if (rel.is_absolute()) {
        if (fs::exists(rel)) return checked(rel);
        tried.push_back(rel);
    } else {
        tried.push_back(scene_dir / rel);
        std::string roots = assets_path;
        if (roots.empty())
            if (const char* env = std::getenv("LUMENFARM_ASSETS")) roots = env;
        std::stringstream ss(roots);
        std::string root;
        while (std::getline(ss, root, ':'))
            if (!root.empty()) tried.push_back(fs::path(root) / rel);
        for (const auto& p : tried)
            if (fs::exists(p)) return checked(p);
    }
    std::string msg = "file '" + file + "' not found (tried";
    for (const auto& p : tried) msg += " " + p.string();
    r.Fail("file", msg + "; set LUMENFARM_ASSETS to the assets root)");
}

// Drops zero-area triangles (they cannot be hit and have no emission area) and checks
// that something remains. Returns how many it dropped.
size_t CleanMesh(TriangleMesh& mesh, const Reader& r) {
    std::vector<uint32_t> kept;
    kept.reserve(mesh.indices.size());
    size_t dropped = 0;
    for (size_t t = 0; t < mesh.triangle_count(); ++t) {
        const Vec3& p0 = mesh.positions[mesh.indices[3 * t]];
        const Vec3& p1 = mesh.positions[mesh.indices[3 * t + 1]];
        const Vec3& p2 = mesh.positions[mesh.indices[3 * t + 2]];
        const Vec3 c = Cross(p1 - p0, p2 - p0);
        if (!IsFinite(p0) || !IsFinite(p1) || !IsFinite(p2))
            r.Fail("triangle " + std::to_string(t) + " has non-finite vertices");
        if (!(LengthSquared(c) > 0) || !std::isfinite(LengthSquared(c))) {
            ++dropped;
            continue;
        }
        kept.insert(kept.end(), &mesh.indices[3 * t], &mesh.indices[3 * t] + 3);
    }
    if (kept.empty()) r.Fail("every triangle is degenerate (zero area)");
    mesh.indices.swap(kept);
    return dropped;
}

// The triangles of each usemtl group as a mesh of their own (vertices compacted), for an
// obj shape with a material_map. Every group with faces must be in the map.
std::vector<std::pair<TriangleMesh, std::string>> SplitByGroup(
    const TriangleMesh& mesh, const std::vector<std::string>& groups,
    const std::vector<uint16_t>& face_group, const json& map, const Reader& r) {
    std::vector<std::pair<TriangleMesh, std::string>> parts;
    std::vector<uint32_t> remap(mesh.positions.size());
    for (size_t g = 0; g < groups.size(); ++g) {
        TriangleMesh part;
        std::fill(remap.begin(), remap.end(), 0xffffffffu);
        for (size_t t = 0; t < mesh.triangle_count(); ++t) {
            if (face_group[t] != g) continue;
            for (int k = 0; k < 3; ++k) {
                const uint32_t v = mesh.indices[3 * t + size_t(k)];
                if (remap[v] == 0xffffffffu) {
                    remap[v] = uint32_t(part.positions.size());
                    part.positions.push_back(mesh.positions[v]);
                    if (mesh.has_normals()) part.normals.push_back(mesh.normals[v]);
                    if (mesh.has_uvs()) part.uvs.push_back(mesh.uvs[v]);
                }
                part.indices.push_back(remap[v]);
            }
        }
        if (part.indices.empty()) continue;
        if (!map.contains(groups[g]))
            r.Fail("usemtl group '" + groups[g] + "' of the OBJ file has no entry");
        parts.emplace_back(std::move(part), groups[g]);
    }
    return parts;
}

}  // namespace

Bounds3 Scene::bounds() const {
    Bounds3 b;
    for (const Shape& s : shapes) b.Extend(s.bounds());
    for (const PointLight& l : point_lights) b.Extend(l.position);
    return b;
}

size_t Scene::triangle_count() const {
    size_t n = 0;
    for (const Shape& s : shapes)
        n += s.kind == Shape::Kind::kMesh ? s.mesh.triangle_count() : 0;
    return n;
}

namespace {

// A character iterator over the scene text that records how far the JSON lexer has read,
// so that errors nlohmann reports without a position (a number out of range, a duplicate
// key seen by the parser callback) can still name a line.
class TrackingIterator {
  public:
    using iterator_category = std::input_iterator_tag;
    using value_type = char;
    using difference_type = std::ptrdiff_t;
    using pointer = const char*;
    using reference = const char&;
    TrackingIterator(const char* p, const char** furthest) : p_(p), furthest_(furthest) {}
    const char& operator*() const { return *p_; }
    TrackingIterator& operator++() {
        ++p_;
        if (p_ > *furthest_) *furthest_ = p_;
        return *this;
    }
    TrackingIterator operator++(int) {
        TrackingIterator old = *this;
        ++*this;
        return old;
    }
    bool operator==(const TrackingIterator& o) const { return p_ == o.p_; }
    bool operator!=(const TrackingIterator& o) const { return p_ != o.p_; }

  private:
    const char* p_;
    const char** furthest_;
};

// "origin:line:column" of the byte at `offset` (0-based).
std::string TextPosition(const std::string& text, const std::string& origin,
                         size_t offset) {
    size_t line = 1, col = 1;
    for (size_t i = 0; i < offset && i < text.size(); ++i) {
        if (text[i] == '\n') {
            ++line;
            col = 1;
        } else {
            ++col;
        }
    }
    return origin + ":" + std::to_string(line) + ":" + std::to_string(col);
}

// Parses the scene text; a syntax error, a number outside the double range and a key
// given twice in one object (nlohmann would keep the last silently) name the line.
json ParseJSON(const std::string& text, const std::string& origin) {
    const char* furthest = text.data();
    std::vector<std::set<std::string>> keys;  // of each object being parsed
    const json::parser_callback_t check_keys = [&](int, json::parse_event_t event,
                                                   json& parsed) {
        if (event == json::parse_event_t::object_start) {
            keys.emplace_back();
        } else if (event == json::parse_event_t::object_end) {
            keys.pop_back();
        } else if (event == json::parse_event_t::key && !keys.empty()) {
            const std::string& key = parsed.get_ref<const std::string&>();
            // The lexer has just read the key's closing quote.
            const size_t at = size_t(furthest - text.data()) - 1;
            if (!keys.back().insert(key).second)
                throw SceneError(TextPosition(text, origin, at) + ": duplicate key '" +
                                 key + "' (an object may give each key once)");
        }
        return true;
    };
    try {
        return json::parse(TrackingIterator(text.data(), &furthest),
                           TrackingIterator(text.data() + text.size(), &furthest),
                           check_keys);
    } catch (const json::parse_error& e) {
        throw SceneError(TextPosition(text, origin, e.byte > 0 ? e.byte - 1 : 0) +
                         ": invalid JSON (" + e.what() + ")");
    } catch (const json::out_of_range& e) {
        // 406, a number outside the double range: the lexer read the number and one
        // character after it.
        size_t end = size_t(furthest - text.data());
        if (end > 0 && end <= text.size()) --end;
        size_t begin = end;
        while (begin > 0 && std::strchr("0123456789+-.eE", text[begin - 1])) --begin;
        throw SceneError(TextPosition(text, origin, begin) + ": number " +
                         text.substr(begin, end - begin) +
                         " out of range (a finite double, magnitude below 1.8e308, is "
                         "expected; most keys accept far less)");
    } catch (const json::exception& e) {
        throw SceneError(TextPosition(text, origin, size_t(furthest - text.data())) +
                         ": invalid JSON (" + e.what() + ")");
    }
}

// The top level of a scene file: its keys and its format.
Reader ReadTop(const json& root, const std::string& origin) {
    Reader top(root, origin, "", {"format", "camera", "materials", "shapes", "lights"});
    if (top.Has("format") && top.String("format") != "lumenfarm-scene-1")
        top.Fail("format", "unsupported format '" + top.String("format") +
                               "' (expected lumenfarm-scene-1)");
    return top;
}

// The camera: a perspective view whose frame and clipping planes are well defined.
CameraDesc ParseCamera(const Reader& top) {
    const Reader c(top.Raw("camera"), top.origin(), "camera",
                   {"type", "eye", "target", "up", "fov", "fov_axis", "width", "height",
                    "filter", "near_clip", "far_clip"});
    if (c.String("type") != "perspective")
        c.Fail("type",
               "unknown camera type '" + c.String("type") + "' (expected perspective)");
    CameraDesc cam;
    // Bounded so that target - eye and the frame's cross products stay in float range.
    constexpr double kCameraBound = 1e18;
    cam.eye = c.Vector("eye", kCameraBound);
    cam.target = c.Vector("target", kCameraBound);
    cam.up = c.Vector("up", kCameraBound);
    cam.fov_degrees = c.Number("fov", 1e-3f, 179.999f);
    if (c.Has("fov_axis")) {
        try {
            cam.fov_axis = ParseFovAxis(c.String("fov_axis"));
        } catch (const std::invalid_argument& e) {
            c.Fail("fov_axis", e.what());
        }
    }
    if (c.Has("filter")) {
        const std::string f = c.String("filter");
        if (f == "box")
            cam.filter = PixelFilter::kBox;
        else if (f == "tent")
            cam.filter = PixelFilter::kTent;
        else
            c.Fail("filter", "unknown pixel filter '" + f + "' (expected box or tent)");
    }
    // Mitsuba 3's clipping planes (ProjectiveCamera): 0 < near < far, finite.
    if (c.Has("near_clip")) cam.near_clip = c.Number("near_clip", 0.0f, 3.4e38f);
    if (c.Has("far_clip")) cam.far_clip = c.Number("far_clip", 0.0f, 3.4e38f);
    if (!(cam.near_clip > 0)) c.Fail("near_clip", "must be > 0");
    if (!(cam.near_clip < cam.far_clip))
        c.Fail(c.Has("far_clip") ? "far_clip" : "near_clip",
               "near_clip must be smaller than far_clip");
    cam.width = c.Integer("width", 1, 1 << 15);
    cam.height = c.Integer("height", 1, 1 << 15);
    const Vec3 dir = cam.target - cam.eye;
    if (!(Length(dir) > 0)) c.Fail("target", "equals eye: no view direction");
    // In double: |dir| |up| may reach 2e36.
    const double d[3] = {dir.x, dir.y, dir.z}, u[3] = {cam.up.x, cam.up.y, cam.up.z};
    double cross2 = 0, dir2 = 0, up2 = 0;
    for (int a = 0; a < 3; ++a) {
        const double x =
            d[(a + 1) % 3] * u[(a + 2) % 3] - d[(a + 2) % 3] * u[(a + 1) % 3];
        cross2 += x * x;
        dir2 += d[a] * d[a];
        up2 += u[a] * u[a];
    }
    if (!(cross2 > 1e-12 * dir2 * up2))
        c.Fail("up", "is zero or parallel to the view direction");
    return cam;
}

// Where the files a scene names are looked for, and how they are checked.
struct SceneFiles {
    const std::string& origin;       // the scene file (messages start with it)
    fs::path scene_dir;              // relative paths resolve here first,
    const std::string& assets_path;  // then in these folders (see LoadScene)
    const FileAccess& access;
};

// The keys each kind of shape may hold.
constexpr std::initializer_list<const char*> kObjKeys = {
    "type", "transform",    "material",     "emitter",
    "file", "face_normals", "material_map", "max_smooth_angle"};
constexpr std::initializer_list<const char*> kPlyKeys = {
    "type", "transform",    "material",     "emitter",
    "file", "face_normals", "flip_normals", "max_smooth_angle"};
constexpr std::initializer_list<const char*> kSerializedKeys = {
    "type",         "transform",    "material",    "emitter",         "file",
    "face_normals", "flip_normals", "shape_index", "max_smooth_angle"};
constexpr std::initializer_list<const char*> kBuiltInMeshKeys = {"type", "transform",
                                                                 "material", "emitter"};

// A mesh file's triangles (and, for an obj, its usemtl groups). The loaders' messages
// name the scene, the shape and the line or offset.
OBJMesh LoadMeshFile(const Reader& k, const std::string& type, const std::string& file,
                     bool face_normals, const FileAccess& access,
                     SerializedFlags& flags) {
    OBJMesh obj;
    try {
        if (type == "obj") {
            obj = LoadOBJ(file, face_normals, access);
        } else if (type == "ply") {
            obj.mesh = LoadPLY(file, face_normals, access);
        } else {
            const int index =
                k.Has("shape_index")
                    ? k.Integer("shape_index", 0, std::numeric_limits<int>::max())
                    : 0;
            obj.mesh =
                LoadSerialized(file, uint64_t(index), face_normals, access, &flags);
        }
    } catch (const SceneError& e) {
        k.Fail("file", e.what());
    }
    return obj;
}

// A mesh file's mesh in world space: positions and normals through t, front faces kept
// front under a reflection. Mitsuba's flip_normals turns both the geometric normal (the
// winding) and the shading normals round.
void PlaceMesh(TriangleMesh& mesh, const Transform& t, const std::string& type,
               const Reader& k) {
    for (Vec3& p : mesh.positions) p = t.Point(p);
    for (Vec3& n : mesh.normals) {
        const Vec3 tn = t.Normal(n);
        const float len = Length(tn);
        if (!(len > 0) || !std::isfinite(len))
            k.Fail("transform", "maps a vertex normal to zero or infinity");
        n = tn / len;
    }
    const bool flip = type != "obj" && k.Bool("flip_normals", false);
    if ((t.Determinant3() < 0) != flip)
        for (size_t f = 0; f < mesh.indices.size(); f += 3)
            std::swap(mesh.indices[f + 1], mesh.indices[f + 2]);
    if (flip)
        for (Vec3& n : mesh.normals) n = -n;
}

// max_smooth_angle: Mitsuba 0.6 rebuilds the topology in world space, after the winding
// is set; normals follow the final winding, so a flip needs no more.
void SmoothMesh(TriangleMesh& mesh, float max_smooth_angle, const SerializedFlags& flags,
                const Reader& k) {
    if (flags.face_normals)
        k.Fail(
            "max_smooth_angle",
            "the serialized shape has the file's face-normals flag; Mitsuba 0.6 refuses "
            "max_smooth_angle with face normals");
    if (flags.colours)
        k.Fail("max_smooth_angle",
               "the serialized shape has vertex colours, which Mitsuba 0.6 welds by and "
               "lumenfarm does not read");
    RebuildSmoothNormals(mesh, max_smooth_angle);
}

// An obj shape's material_map: the mesh split into one part per usemtl group, each with
// the name of its group.
std::vector<std::pair<TriangleMesh, std::string>> SplitByMaterialMap(
    const Reader& k, const OBJMesh& obj, const TriangleMesh& mesh,
    const std::string& where) {
    if (k.Has("material"))
        k.Fail("material_map", "give either material or material_map, not both");
    const Reader mm(k.Raw("material_map"), k.origin(), where + ".material_map",
                    Reader::AnyKeys{});
    const json& map = k.Raw("material_map");
    if (!map.is_object() || map.empty())
        k.Fail("material_map", "expected an object from usemtl names to materials");
    for (auto it = map.begin(); it != map.end(); ++it)
        if (std::find(obj.groups.begin(), obj.groups.end(), it.key()) == obj.groups.end())
            mm.Fail(it.key(), "the OBJ file has no usemtl group '" + it.key() + "'");
    return SplitByGroup(mesh, obj.groups, obj.face_group, map, mm);
}

// A mesh file's shape (obj, ply or serialized): loaded, placed, smoothed as asked, and
// split into `parts` by usemtl group where a material_map is given.
void LoadMeshShape(const Reader& k, const std::string& type, const Transform& t,
                   const std::string& where, const SceneFiles& files, Shape& s,
                   std::vector<std::pair<TriangleMesh, std::string>>& parts) {
    const std::string file =
        ResolveAsset(k.String("file"), files.scene_dir, files.assets_path, k,
                     InputKind::kMesh, files.access);
    s.name += " (" + k.String("file") + ")";
    const bool face_normals = k.Bool("face_normals", false);
    const bool smooth = k.Has("max_smooth_angle");
    const float max_smooth_angle = smooth ? k.Number("max_smooth_angle", 0, 180) : 0.0f;
    if (smooth && face_normals)
        k.Fail("max_smooth_angle",
               "give either face_normals or max_smooth_angle, not both (as Mitsuba 0.6)");
    SerializedFlags flags;
    OBJMesh obj = LoadMeshFile(k, type, file, face_normals, files.access, flags);
    s.mesh = std::move(obj.mesh);
    PlaceMesh(s.mesh, t, type, k);
    if (smooth) SmoothMesh(s.mesh, max_smooth_angle, flags, k);
    if (k.Has("material_map")) parts = SplitByMaterialMap(k, obj, s.mesh, where);
}

// A triangle-mesh shape (rectangle, cube or mesh file) into s, or into parts by usemtl
// group. Returns how many zero-area triangles it dropped.
size_t ParseMeshShape(const json& j, const std::string& type, const std::string& where,
                      const SceneFiles& files, Shape& s,
                      std::vector<std::pair<TriangleMesh, std::string>>& parts) {
    const Reader k(j, files.origin, where,
                   type == "obj"          ? kObjKeys
                   : type == "ply"        ? kPlyKeys
                   : type == "serialized" ? kSerializedKeys
                                          : kBuiltInMeshKeys);
    const Transform t = k.Matrix("transform");
    if (type == "rectangle")
        s.mesh = MakeRectangle(t);
    else if (type == "cube")
        s.mesh = MakeCube(t);
    else
        LoadMeshShape(k, type, t, where, files, s, parts);
    size_t dropped = 0;
    if (parts.empty()) {
        dropped += CleanMesh(s.mesh, Reader(j, files.origin, where,
                                            type == "ply"          ? kPlyKeys
                                            : type == "serialized" ? kSerializedKeys
                                                                   : kObjKeys));
    } else {
        for (auto& part : parts)
            dropped += CleanMesh(part.first, Reader(j, files.origin, where, kObjKeys));
    }
    return dropped;
}

void ParseSphere(const json& j, const std::string& origin, const std::string& where,
                 Shape& s) {
    const Reader k(j, origin, where,
                   {"type", "center", "radius", "flip_normals", "material", "emitter"});
    s.kind = Shape::Kind::kSphere;
    s.center = k.Vector("center");
    s.radius = k.Number("radius", 0, kBig);
    if (!(s.radius > 0)) k.Fail("radius", "must be positive");
    s.flip_normals = k.Bool("flip_normals", false);
}

// A parsed shape's material (or each part's, from the material_map) and emitter; the
// shape or its parts go into the scene.
void AddShape(const Reader& r, Shape s,
              std::vector<std::pair<TriangleMesh, std::string>>& parts,
              const std::map<std::string, int>& material_index, const std::string& where,
              Scene& scene) {
    auto find_material = [&](const std::string& mat, const Reader& at,
                             const std::string& key) {
        auto mi = material_index.find(mat);
        if (mi == material_index.end()) at.Fail(key, "no material named '" + mat + "'");
        return mi->second;
    };
    if (parts.empty()) s.material = find_material(r.String("material"), r, "material");
    if (r.Has("emitter")) {
        const Reader e(r.Raw("emitter"), r.origin(), where + ".emitter",
                       {"type", "radiance"});
        if (e.String("type") != "area")
            e.Fail("type",
                   "unknown emitter type '" + e.String("type") + "' (expected area)");
        s.radiance = e.RGB("radiance", 0, kBig);
    }
    // A texture needs texture coordinates (spheres and built-in shapes have none).
    auto check_uvs = [&](const Shape& shape) {
        if (scene.Textured(shape.material) &&
            !(shape.kind == Shape::Kind::kMesh && shape.mesh.has_uvs()))
            r.Fail("material",
                   "material '" + scene.material_names[size_t(shape.material)] +
                       "' is textured but " + shape.name + " has no texture coordinates");
    };
    if (parts.empty()) {
        check_uvs(s);
        scene.shapes.push_back(std::move(s));
        return;
    }
    const Reader mm(r.Raw("material_map"), r.origin(), where + ".material_map",
                    Reader::AnyKeys{});
    for (auto& part : parts) {
        Shape piece;
        piece.name = s.name + " [usemtl " + part.second + "]";
        piece.mesh = std::move(part.first);
        piece.radiance = s.radiance;
        piece.material = find_material(mm.String(part.second.c_str()), mm, part.second);
        check_uvs(piece);
        scene.shapes.push_back(std::move(piece));
    }
}

// The shapes, against the materials already read (their indices by name).
void ParseShapes(const Reader& top, const SceneFiles& files,
                 const std::map<std::string, int>& material_index, Scene& scene) {
    const json& shapes = top.Raw("shapes");
    std::pair<size_t, size_t> degenerate{
        0, 0};  // shapes with zero-area triangles, triangles
    if (!shapes.is_array() || shapes.empty())
        top.Fail("shapes", "expected a non-empty array of shapes");
    for (size_t i = 0; i < shapes.size(); ++i) {
        const std::string where = "shapes[" + std::to_string(i) + "]";
        const Reader r(shapes[i], files.origin, where,
                       {"type", "transform", "material", "emitter", "file", "center",
                        "radius", "flip_normals", "face_normals", "material_map",
                        "shape_index", "max_smooth_angle"});
        Shape s;
        s.name = where;
        // An obj shape with a material_map becomes one shape per usemtl group.
        std::vector<std::pair<TriangleMesh, std::string>> parts;
        const std::string type = r.String("type");
        if (type == "rectangle" || type == "cube" || type == "obj" || type == "ply" ||
            type == "serialized") {
            const size_t dropped =
                ParseMeshShape(shapes[i], type, where, files, s, parts);
            degenerate.second += dropped;
            if (dropped > 0) ++degenerate.first;
        } else if (type == "sphere") {
            ParseSphere(shapes[i], files.origin, where, s);
        } else {
            r.Fail("type",
                   "unknown shape type '" + type +
                       "' (expected rectangle, cube, sphere, obj, ply or serialized)");
        }
        AddShape(r, std::move(s), parts, material_index, where, scene);
    }
    if (degenerate.second)
        spdlog::warn("{}: dropped {} zero-area triangle(s) in {} shape(s)", files.origin,
                     degenerate.second, degenerate.first);
}

// An environment map: an image of finite radiance >= 0 under a rotation.
std::shared_ptr<EnvMap> ParseEnvMap(const json& j, const std::string& where,
                                    const SceneFiles& files) {
    const Reader r(j, files.origin, where, {"type", "file", "transform", "scale"});
    const Transform t = r.Matrix("transform");
    // A rotation: orthonormal with determinant +1 and no translation that matters.
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) {
            double dot = 0;
            for (int k = 0; k < 3; ++k) dot += t.m[k][a] * t.m[k][b];
            if (std::fabs(dot - (a == b ? 1.0 : 0.0)) > 1e-4)
                r.Fail("transform", "an envmap's transform must be a rotation");
        }
    if (t.Determinant3() < 0)
        r.Fail("transform", "an envmap's transform must be a rotation (det < 0)");
    const std::string file =
        ResolveAsset(r.String("file"), files.scene_dir, files.assets_path, r,
                     InputKind::kEnvMap, files.access);
    ImageRGB img;
    try {
        img = ReadLinearRGB(file);  // OpenEXR or Radiance RGBE
    } catch (const ImageError& e) {
        r.Fail("file", e.what());
    }
    if (img.width < 2 || img.height < 3)
        r.Fail("file", "the environment map must be at least 2x3 pixels");
    for (size_t k = 0; k < img.rgb.size(); ++k)
        if (!std::isfinite(img.rgb[k]) || img.rgb[k] < 0) {
            const size_t texel = k / 3, w = size_t(img.width);
            r.Fail("file", file + ": texel (" + std::to_string(texel % w) + ", " +
                               std::to_string(texel / w) + ") channel " +
                               std::to_string(k % 3) + " is " + Fmt(img.rgb[k]) +
                               ": an environment map's radiance must be finite and >= 0");
        }
    return std::make_shared<EnvMap>(img.width, img.height, std::move(img.rgb), t,
                                    r.Number("scale", 0, kBig, 1.0f));
}

// A sky's baked resolution: [width, height], 512 x 256 unless given.
void ParseSkyResolution(const Reader& r, int res[2]) {
    if (!r.Has("resolution")) return;
    const json& v = r.Raw("resolution");
    if (!v.is_array() || v.size() != 2 || !v[0].is_number_integer() ||
        !v[1].is_number_integer())
        r.Fail("resolution", "expected [width, height] (two integers)");
    for (int k = 0; k < 2; ++k) {
        const long long n = v[size_t(k)].get<long long>();
        const int lo = k == 0 ? 2 : 3, hi = k == 0 ? 16384 : 8192;
        if (n < lo || n > hi)
            r.Fail("resolution", std::string(k == 0 ? "width " : "height ") +
                                     std::to_string(n) + " outside [" +
                                     std::to_string(lo) + ", " + std::to_string(hi) +
                                     "]");
        res[k] = int(n);
    }
}

// A Preetham sky, baked into an environment map; sun_dir gets its (unit) sun direction.
std::shared_ptr<EnvMap> ParseSky(const json& j, const std::string& origin,
                                 const std::string& where, Vec3& sun_dir) {
    const Reader r(
        j, origin, where,
        {"type", "model", "turbidity", "sun_direction", "scale", "resolution"});
    if (r.Has("model") && r.String("model") != "preetham")
        r.Fail("model",
               "unknown sky model '" + r.String("model") + "' (expected preetham)");
    // The range of turbidities the paper's fits were made for.
    const float turbidity = r.Number("turbidity", 1.7f, 10.0f, 3.0f);
    const Vec3 d = r.Vector("sun_direction");
    if (!(Length(d) > 0)) r.Fail("sun_direction", "is zero");
    sun_dir = Normalize(d);
    if (sun_dir.y < 0)
        r.Fail("sun_direction",
               "points below the horizon (y < 0): the Preetham "
               "model covers sun elevations from 0 to 90 degrees");
    int res[2] = {512, 256};
    ParseSkyResolution(r, res);
    const float scale = r.Number("scale", 0, kBig, 1.0f);
    const PreethamSky sky(turbidity, sun_dir);
    return std::make_shared<EnvMap>(res[0], res[1], BakeSky(sky, res[0], res[1], scale),
                                    Transform(), 1.0f);
}

constexpr std::initializer_list<const char*> kSunKeys = {
    "type", "direction", "angular_radius", "radiance", "scale"};

// The sun: a disc of uniform radiance added to the background (made if there is none).
// sky_sun: the sky's sun direction, which it takes when it gives none; null without a
// sky.
void AddSun(const json& j, const std::string& origin, const std::string& where,
            const Vec3* sky_sun, std::shared_ptr<EnvMap>& background) {
    const Reader r(j, origin, where, kSunKeys);
    Vec3 d;
    if (r.Has("direction")) {
        d = r.Vector("direction");
        if (!(Length(d) > 0)) r.Fail("direction", "is zero");
        d = Normalize(d);
    } else if (sky_sun) {
        d = *sky_sun;
    } else {
        r.Fail("direction", "missing (it may be left out only next to a sky)");
    }
    const double radius_deg = r.Number("angular_radius", 1e-3f, 45.0f, 0.2666f);
    const double radius = radius_deg * 3.14159265358979323846 / 180;
    if (r.Has("radiance") && r.Has("scale"))
        r.Fail("scale", "give radiance or scale, not both");
    Color L;
    if (r.Has("radiance")) {
        L = r.RGB("radiance", 0, kBig);
    } else {
        // The default: white, with 100 klx at normal incidence in the sky's units
        // (1 = 1 kcd/m^2), i.e. L = 100 / (pi sin^2 r), times `scale`.
        const double sr = std::sin(radius);
        L = Color(float(100.0 / (3.14159265358979323846 * sr * sr) *
                        r.Number("scale", 0, kBig, 1.0f)));
    }
    if (!background) background = std::make_shared<EnvMap>();
    background->SetSun(d, radius, L);
}

// The lights. Point lights go to the scene; the background (an envmap or a sky) and a sun
// become one EnvMap emitter (envmap.h), built after the loop since they may come in any
// order.
void ParseLights(const Reader& top, const SceneFiles& files, Scene& scene) {
    const std::string& origin = files.origin;
    const json& lights = top.Raw("lights");
    if (!lights.is_array()) top.Fail("lights", "expected an array");
    std::shared_ptr<EnvMap> background;
    std::string background_where;
    bool have_sky = false;
    Vec3 sky_sun;
    std::optional<size_t> sun_index;
    for (size_t i = 0; i < lights.size(); ++i) {
        const std::string where = "lights[" + std::to_string(i) + "]";
        const Reader probe(lights[i], origin, where,
                           {"type", "position", "intensity", "file", "transform", "scale",
                            "model", "turbidity", "sun_direction", "resolution",
                            "direction", "angular_radius", "radiance"});
        const std::string type = probe.String("type");
        if ((type == "envmap" || type == "sky") && background)
            probe.Fail("type", "only one envmap or sky per scene (" + background_where +
                                   " is one already)");
        if (type == "point") {
            const Reader r(lights[i], origin, where, {"type", "position", "intensity"});
            scene.point_lights.push_back(
                {r.Vector("position"), r.RGB("intensity", 0, kBig)});
        } else if (type == "envmap") {
            background = ParseEnvMap(lights[i], where, files);
            background_where = where;
        } else if (type == "sky") {
            background = ParseSky(lights[i], origin, where, sky_sun);
            background_where = where;
            have_sky = true;
        } else if (type == "sun") {
            const Reader r(lights[i], origin, where, kSunKeys);
            if (sun_index) r.Fail("type", "only one sun per scene");
            sun_index = i;
        } else {
            probe.Fail("type", "unknown light type '" + type +
                                   "' (expected point, envmap, sky or sun)");
        }
    }
    if (sun_index)
        AddSun(lights[*sun_index], origin, "lights[" + std::to_string(*sun_index) + "]",
               have_sky ? &sky_sun : nullptr, background);
    scene.envmap = std::move(background);
}

// A scene file's text: never more than the limit, even if the file grew since it was
// checked.
std::string ReadSceneText(const std::string& path, const FileAccess& access) {
    const uint64_t size = CheckInputFile(path, InputKind::kScene, access);
    std::ifstream in(path, std::ios::binary);
    if (!in) throw SceneError(path + ": cannot open scene file");
    std::string text;
    text.reserve(size_t(size));
    char chunk[1 << 16];
    while (in.read(chunk, sizeof chunk) || in.gcount() > 0) {
        text.append(chunk, size_t(in.gcount()));
        if (text.size() > access.max_scene_bytes)
            throw SceneError(path + ": more than the limit of " +
                             std::to_string(access.max_scene_bytes) +
                             " bytes for a scene");
    }
    return text;
}

}  // namespace

Scene ParseScene(const std::string& text, const std::string& origin,
                 const std::string& assets_path, const FileAccess& access) {
    const json root = ParseJSON(text, origin);
    const Reader top = ReadTop(root, origin);
    const fs::path scene_dir = fs::path(origin).parent_path();
    Scene scene;
    scene.path = origin;

    // Camera.
    scene.camera = ParseCamera(top);

    // Materials.
    std::map<std::string, int> material_index;
    TextureLoader texture_loader;
    texture_loader.scene_dir = scene_dir;
    texture_loader.assets_path = assets_path;
    texture_loader.access = access;
    texture_loader.textures = &scene.textures;
    {
        const json& mats = top.Raw("materials");
        if (!mats.is_object())
            top.Fail("materials", "expected an object of named materials");
        for (auto it = mats.begin(); it != mats.end(); ++it) {
            material_index[it.key()] = int(scene.materials.size());
            scene.materials.push_back(ParseMaterial(
                it.value(), origin, "materials." + it.key(), texture_loader));
            scene.material_names.push_back(it.key());
        }
    }

    // Shapes, then lights.
    const SceneFiles files{origin, scene_dir, assets_path, access};
    ParseShapes(top, files, material_index, scene);
    if (top.Has("lights")) ParseLights(top, files, scene);
    bool any_light = !scene.point_lights.empty() || scene.envmap;
    for (const Shape& s : scene.shapes) any_light |= s.emissive();
    if (!any_light) top.Fail("the scene has no emitter (no emissive shape and no light)");
    return scene;
}

Scene LoadScene(const std::string& path, const std::string& assets_path,
                const FileAccess& access) {
    return ParseScene(ReadSceneText(path, access), path, assets_path, access);
}

CameraDesc LoadSceneCamera(const std::string& path, const FileAccess& access) {
    const std::string text = ReadSceneText(path, access);
    const json root = ParseJSON(text, path);
    return ParseCamera(ReadTop(root, path));
}

}  // namespace lumenfarm
