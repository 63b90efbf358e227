// Wavefront OBJ reader: the subset the scenes use, read as Mitsuba 3's OBJ loader reads
// it.
//   v x y z            positions
//   vt u v [w]         texture coordinates; stored as (u, 1 - v), Mitsuba's convention
//   (its
//                      bitmap lookup puts v = 0 on the image's top row)
//   vn x y z           normals, normalised at load
//   f a b c ...        faces in any of the v, v/vt, v//vn, v/vt/vn forms; negative
//   indices
//                      count from the end; polygons are fan-triangulated
//   usemtl name        starts a material group (the scene file maps groups to materials)
//   o, g, s, mtllib    accepted and not used
// Anything else is an error naming the line. Each distinct (v, vt, vn) triple becomes one
// vertex, as in Mitsuba. Shading normals: the file's `vn` when every face gives them
// (unless the scene asks for face normals); when none does, angle-weighted vertex normals
// (Thürmer and Wüthrich 1998) computed over those vertices, which is what Mitsuba 3 does
// (checked against mitsuba 3.9.1's vertex_normals_buffer() to 6e-8). Texture coordinates
// likewise need every face or none.
//
// The file is read whole and parsed with std::from_chars: the 415k-triangle living room
// loads in well under a second.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <new>
#include <sstream>
#include <string>
#include <unordered_map>

#include "core/scene.h"

namespace lumenfarm {

namespace {

[[noreturn]] void Fail(const std::string& path, size_t line, const std::string& what) {
    throw SceneError(path + ":" + std::to_string(line) + ": " + what);
}

struct LineCursor {
    const char* p;
    const char* end;
    void SkipSpace() {
        while (p < end && (*p == ' ' || *p == '\t')) ++p;
    }
    bool AtEnd() {
        SkipSpace();
        return p >= end;
    }
    std::string_view Token() {
        SkipSpace();
        const char* b = p;
        while (p < end && *p != ' ' && *p != '\t') ++p;
        return {b, size_t(p - b)};
    }
};

// A coordinate: a finite number in float range (values below the smallest float round to
// zero or a subnormal, as strtof would give them).
float ParseFloat(std::string_view tok, const std::string& path, size_t line) {
    double d = 0;
    const char* b = tok.data();
    if (!tok.empty() && *b == '+') ++b;  // from_chars does not take a leading '+'
    const auto [ptr, ec] = std::from_chars(b, tok.data() + tok.size(), d);
    const bool whole = ptr == tok.data() + tok.size();
    const std::string range = " (coordinates must be finite, within +-3.4e38)";
    if (ec == std::errc::result_out_of_range && whole) {
        // Outside double's range: tiny values underflow to zero, huge ones are refused.
        const std::string_view digits(b, size_t(tok.data() + tok.size() - b));
        const auto e = digits.find_first_of("eE");
        const bool underflow = e != std::string_view::npos &&
                               digits.substr(e + 1).find('-') != std::string_view::npos;
        if (!underflow)
            Fail(path, line,
                 "'" + std::string(tok) + "' is outside the float range" + range);
        return 0.0f;
    }
    if (ec != std::errc() || !whole)
        Fail(path, line, "not a number: '" + std::string(tok) + "'");
    if (!std::isfinite(d))
        Fail(path, line, "non-finite coordinate '" + std::string(tok) + "'" + range);
    if (std::fabs(d) > double(std::numeric_limits<float>::max()))
        Fail(path, line, "'" + std::string(tok) + "' is outside the float range" + range);
    return float(d);
}

// One index of a face corner ("" means absent); resolves negative indices against n.
long ResolveIndex(std::string_view s, long n, const char* what, std::string_view corner,
                  const std::string& path, size_t line) {
    long idx = 0;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), idx);
    if (ec != std::errc() || ptr != s.data() + s.size() || idx == 0)
        Fail(path, line, "bad face index '" + std::string(corner) + "'");
    const long resolved = idx > 0 ? idx - 1 : n + idx;
    if (resolved < 0 || resolved >= n)
        Fail(path, line,
             std::string(what) + " index " + std::to_string(idx) + " out of range (" +
                 std::to_string(n) + " so far)");
    return resolved;
}

struct CornerKey {
    uint32_t v, vt, vn;
    bool operator==(const CornerKey& o) const {
        return v == o.v && vt == o.vt && vn == o.vn;
    }
};
struct CornerHash {
    size_t operator()(const CornerKey& k) const {
        uint64_t h = k.v * 0x9E3779B97F4A7C15ull;
        h ^= (uint64_t(k.vt) + 0x632BE59BD9B4E019ull) * 0xC2B2AE3D27D4EB4Full;
        h ^= (uint64_t(k.vn) + 0x165667B19E3779F9ull) * 0x27D4EB2F165667C5ull;
        return size_t(h ^ (h >> 29));
    }
};

constexpr uint32_t kNone = 0xffffffffu;

}  // namespace

void ComputeVertexNormals(TriangleMesh& mesh) {
    mesh.normals.assign(mesh.positions.size(), Vec3(0.0f));
    for (size_t t = 0; t < mesh.triangle_count(); ++t) {
        const uint32_t* i = &mesh.indices[3 * t];
        const Vec3 p[3] = {mesh.positions[i[0]], mesh.positions[i[1]],
                           mesh.positions[i[2]]};
        const Vec3 c = Cross(p[1] - p[0], p[2] - p[0]);
        const float len = Length(c);
        if (!(len > 0)) continue;
        const Vec3 n = c / len;
        for (int k = 0; k < 3; ++k) {
            const Vec3 d0 = p[(k + 1) % 3] - p[k], d1 = p[(k + 2) % 3] - p[k];
            const float l0 = Length(d0), l1 = Length(d1);
            if (!(l0 > 0 && l1 > 0)) continue;
            // The corner's angle, computed stably (2 atan2 of the half-difference).
            const Vec3 u0 = d0 / l0, u1 = d1 / l1;
            const float angle = Dot(u0, u1) < 0
                                    ? kPi - 2 * std::asin(0.5f * Length(u0 + u1))
                                    : 2 * std::asin(0.5f * Length(u1 - u0));
            mesh.normals[i[k]] += n * angle;
        }
    }
    for (Vec3& n : mesh.normals) {
        const float len = Length(n);
        n = len > 0 ? n / len : Vec3(1, 0, 0);  // an unused vertex keeps any unit vector
    }
}

void RebuildSmoothNormals(TriangleMesh& mesh, float max_angle_deg) {
    // Mitsuba 0.6's TriMesh::rebuildTopology followed by computeNormals. The corners of
    // all triangles are grouped by vertex key (position, then uv where the mesh has uvs,
    // compared component by component with <, so -0 and +0 are one key). Within a key,
    // corners are taken in triangle order; each corner not yet assigned seeds a new
    // vertex, which every later unassigned corner of the key joins when its face normal
    // equals the seed's or is within the angle of it (dot > cos). A joining triangle's
    // corners at the key's position all take the new vertex. Normals are then
    // angle-weighted face normals (as ComputeVertexNormals; degenerate triangles have a
    // zero face normal and add nothing).
    const size_t tris = mesh.triangle_count();
    const bool uv = mesh.has_uvs();
    const float threshold = std::cos(max_angle_deg * (float(kPi) / 180.0f));
    std::vector<Vec3> face(tris);
    for (size_t t = 0; t < tris; ++t) {
        const uint32_t* i = &mesh.indices[3 * t];
        const Vec3 c = Cross(mesh.positions[i[1]] - mesh.positions[i[0]],
                             mesh.positions[i[2]] - mesh.positions[i[0]]);
        const float len = Length(c);
        // Mitsuba's RCPOVERFLOW_FLT bound (1 / FLT_MAX).
        face[t] = len > 1.0f / std::numeric_limits<float>::max() ? c / len : Vec3(0.0f);
    }
    auto key_less = [&](uint32_t a, uint32_t b) {
        const Vec3 &pa = mesh.positions[a], &pb = mesh.positions[b];
        if (pa.x != pb.x) return pa.x < pb.x;
        if (pa.y != pb.y) return pa.y < pb.y;
        if (pa.z != pb.z) return pa.z < pb.z;
        if (!uv) return false;
        const Vec2 &ua = mesh.uvs[a], &ub = mesh.uvs[b];
        if (ua.x != ub.x) return ua.x < ub.x;
        return ua.y < ub.y;
    };
    // Corner c = 3 * triangle + k; a stable sort keeps triangle order within a key.
    std::vector<uint32_t> corners(mesh.indices.size());
    for (size_t c = 0; c < corners.size(); ++c) corners[c] = uint32_t(c);
    std::stable_sort(corners.begin(), corners.end(), [&](uint32_t a, uint32_t b) {
        return key_less(mesh.indices[a], mesh.indices[b]);
    });
    std::vector<Vec3> positions;
    std::vector<Vec2> uvs;
    std::vector<uint32_t> indices(mesh.indices.size(), kNone);
    std::vector<char> clustered(corners.size(), 0);
    for (size_t start = 0; start < corners.size();) {
        size_t end = start + 1;
        const uint32_t key = mesh.indices[corners[start]];
        while (end < corners.size() && !key_less(key, mesh.indices[corners[end]])) ++end;
        const Vec3 p = mesh.positions[key];
        for (size_t a = start; a < end; ++a) {
            if (clustered[a]) continue;
            const Vec3 n1 = face[corners[a] / 3];
            const uint32_t vertex = uint32_t(positions.size());
            positions.push_back(p);
            if (uv) uvs.push_back(mesh.uvs[key]);
            for (size_t b = a; b < end; ++b) {
                if (clustered[b]) continue;
                const size_t t = corners[b] / 3;
                const Vec3 n2 = face[t];
                if ((n1.x == n2.x && n1.y == n2.y && n1.z == n2.z) ||
                    Dot(n1, n2) > threshold) {
                    for (size_t k = 0; k < 3; ++k) {
                        const Vec3& q = mesh.positions[mesh.indices[3 * t + k]];
                        if (q.x == p.x && q.y == p.y && q.z == p.z)
                            indices[3 * t + k] = vertex;
                    }
                    clustered[b] = 1;
                }
            }
        }
        start = end;
    }
    mesh.positions = std::move(positions);
    mesh.uvs = std::move(uvs);
    mesh.indices = std::move(indices);
    ComputeVertexNormals(mesh);
}

namespace {
OBJMesh ParseOBJ(const std::string& path, const std::string& text, bool face_normals);
}  // namespace

OBJMesh LoadOBJ(const std::string& path, bool face_normals, const FileAccess& access) {
    const uint64_t size = CheckInputFile(path, InputKind::kMesh, access);
    std::ifstream in(path, std::ios::binary);
    if (!in) throw SceneError(path + ": cannot open OBJ file");
    try {
        std::string text(size_t(size), '\0');
        in.read(text.data(), std::streamsize(size));
        text.resize(size_t(in.gcount()));  // never more than was checked
        return ParseOBJ(path, text, face_normals);
    } catch (const std::bad_alloc&) {
        throw SceneError(path + ": cannot allocate memory for the mesh of this " +
                         std::to_string(size) + "-byte OBJ file");
    }
}

namespace {

// The state of one OBJ file's parse: the file's v, vt and vn lists, the mesh built so far
// (one vertex per distinct corner triple), its usemtl groups, and which faces had vt /
// vn.
class OBJParser {
  public:
    explicit OBJParser(const std::string& path) : path_(path) {}

    // One line (its keyword already read, the cursor after it).
    void Statement(std::string_view keyword, LineCursor& c, size_t line_no) {
        line_no_ = line_no;
        if (keyword == "v" || keyword == "vn")
            Vector(keyword, c);
        else if (keyword == "vt")
            TexCoord(c);
        else if (keyword == "f")
            Face(c);
        else if (keyword == "usemtl")
            UseMtl(c);
        else if (keyword == "o" || keyword == "g" || keyword == "s" ||
                 keyword == "mtllib")
            return;
        else
            Fail(path_, line_no_,
                 "unsupported OBJ statement '" + std::string(keyword) + "'");
    }

    // The mesh, once every line is read: texture coordinates and normals from the
    // corners.
    OBJMesh Finish(bool face_normals);

  private:
    void Vector(std::string_view keyword, LineCursor& c) {
        Vec3 q;
        for (int i = 0; i < 3; ++i) {
            if (c.AtEnd())
                Fail(path_, line_no_, std::string(keyword) + " needs 3 coordinates");
            q[i] = ParseFloat(c.Token(), path_, line_no_);
        }
        if (keyword == "v") {
            v_.push_back(q);
        } else {
            const float len = Length(q);
            if (!(len > 0)) Fail(path_, line_no_, "zero-length normal");
            vn_.push_back(q / len);
        }
    }

    void TexCoord(LineCursor& c) {
        Vec2 q;
        if (c.AtEnd()) Fail(path_, line_no_, "vt needs 2 coordinates");
        q.x = ParseFloat(c.Token(), path_, line_no_);
        if (c.AtEnd()) Fail(path_, line_no_, "vt needs 2 coordinates");
        q.y = 1 - ParseFloat(c.Token(), path_, line_no_);
        vt_.push_back(q);
    }

    // The mesh vertex of a face corner "v", "v/vt", "v//vn" or "v/vt/vn" (made on first
    // use).
    uint32_t Corner(std::string_view corner, bool& has_vt, bool& has_vn) {
        // Split "v/vt/vn" into its (possibly empty) fields.
        std::string_view field[3];
        int nf = 0;
        size_t start = 0;
        for (size_t i = 0; i <= corner.size() && nf < 3; ++i)
            if (i == corner.size() || corner[i] == '/') {
                field[nf++] = corner.substr(start, i - start);
                start = i + 1;
            }
        if (field[0].empty())
            Fail(path_, line_no_, "bad face index '" + std::string(corner) + "'");
        CornerKey key{uint32_t(ResolveIndex(field[0], long(v_.size()), "vertex", corner,
                                            path_, line_no_)),
                      kNone, kNone};
        if (nf > 1 && !field[1].empty())
            key.vt =
                uint32_t(ResolveIndex(field[1], long(vt_.size()), "texture coordinate",
                                      corner, path_, line_no_));
        if (nf > 2 && !field[2].empty())
            key.vn = uint32_t(ResolveIndex(field[2], long(vn_.size()), "normal", corner,
                                           path_, line_no_));
        has_vt |= key.vt != kNone;
        has_vn |= key.vn != kNone;
        TriangleMesh& mesh = out_.mesh;
        auto [it, inserted] = corners_.try_emplace(key, uint32_t(mesh.positions.size()));
        if (inserted) {
            mesh.positions.push_back(v_[key.v]);
            out_.corner_vt.push_back(key.vt);
            out_.corner_vn.push_back(key.vn);
        }
        return it->second;
    }

    // A polygon, fan-triangulated, in the current usemtl group.
    void Face(LineCursor& c) {
        face_.clear();
        bool has_vt = false, has_vn = false;
        while (!c.AtEnd()) face_.push_back(Corner(c.Token(), has_vt, has_vn));
        if (face_.size() < 3) Fail(path_, line_no_, "face needs at least 3 vertices");
        if (current_group_ < 0) {  // faces before any usemtl: the unnamed group ""
            auto [it, inserted] =
                group_index_.try_emplace("", uint16_t(out_.groups.size()));
            if (inserted) out_.groups.emplace_back("");
            current_group_ = it->second;
        }
        (has_vt ? faces_with_vt_ : faces_without_vt_) = true;
        (has_vn ? faces_with_vn_ : faces_without_vn_) = true;
        TriangleMesh& mesh = out_.mesh;
        for (size_t i = 1; i + 1 < face_.size(); ++i) {
            mesh.indices.push_back(face_[0]);
            mesh.indices.push_back(face_[i]);
            mesh.indices.push_back(face_[i + 1]);
            out_.face_group.push_back(uint16_t(current_group_));
        }
    }

    void UseMtl(LineCursor& c) {
        const std::string_view name = c.Token();
        if (name.empty()) Fail(path_, line_no_, "usemtl needs a name");
        auto [it, inserted] =
            group_index_.try_emplace(std::string(name), uint16_t(out_.groups.size()));
        if (inserted) {
            if (out_.groups.size() >= 0xffff)
                Fail(path_, line_no_, "too many usemtl groups");
            out_.groups.emplace_back(name);
        }
        current_group_ = it->second;
    }

    const std::string& path_;
    size_t line_no_ = 0;
    std::vector<Vec3> v_, vn_;
    std::vector<Vec2> vt_;
    OBJMesh out_;
    std::unordered_map<CornerKey, uint32_t, CornerHash> corners_;
    std::unordered_map<std::string, uint16_t> group_index_;
    int current_group_ = -1;
    bool faces_with_vt_ = false, faces_without_vt_ = false;
    bool faces_with_vn_ = false, faces_without_vn_ = false;
    std::vector<uint32_t> face_;  // the corners of the face being read
};

OBJMesh OBJParser::Finish(bool face_normals) {
    TriangleMesh& mesh = out_.mesh;
    if (mesh.indices.empty()) throw SceneError(path_ + ": OBJ file has no faces");
    if (faces_with_vt_ && faces_without_vt_)
        throw SceneError(path_ + ": some faces have texture coordinates and some do not");
    if (faces_with_vn_ && faces_without_vn_ && !face_normals)
        throw SceneError(path_ + ": some faces have normals and some do not");
    if (faces_with_vt_) {
        mesh.uvs.resize(mesh.positions.size());
        for (size_t i = 0; i < mesh.positions.size(); ++i)
            mesh.uvs[i] = vt_[out_.corner_vt[i]];
    }
    if (!face_normals) {
        if (faces_with_vn_) {
            mesh.normals.resize(mesh.positions.size());
            for (size_t i = 0; i < mesh.positions.size(); ++i)
                mesh.normals[i] = vn_[out_.corner_vn[i]];
        } else {
            ComputeVertexNormals(mesh);
        }
    }
    out_.corner_vt.clear();
    out_.corner_vt.shrink_to_fit();
    out_.corner_vn.clear();
    out_.corner_vn.shrink_to_fit();
    return std::move(out_);
}

OBJMesh ParseOBJ(const std::string& path, const std::string& text, bool face_normals) {
    OBJParser parser(path);
    const char* p = text.data();
    const char* const end = p + text.size();
    size_t line_no = 0;
    while (p < end) {
        const char* eol = static_cast<const char*>(std::memchr(p, '\n', size_t(end - p)));
        if (!eol) eol = end;
        const char* line_end = eol;
        if (line_end > p && line_end[-1] == '\r') --line_end;
        ++line_no;
        LineCursor c{p, line_end};
        p = eol + 1;
        if (c.AtEnd()) continue;
        const std::string_view keyword = c.Token();
        if (keyword[0] == '#') continue;
        parser.Statement(keyword, c, line_no);
    }
    return parser.Finish(face_normals);
}
}  // namespace

}  // namespace lumenfarm
