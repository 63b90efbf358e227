// Stanford PLY reader, read as Mitsuba 3's `ply` shape reads it.
//
// A PLY file is a text header followed by the elements it declares, in order, each as
// `count` records of its properties:
//   ply
//   format ascii|binary_little_endian|binary_big_endian 1.0
//   comment ... / obj_info ...
//   element vertex N
//   property float x            (scalar: char uchar short ushort int uint float double,
//   ...                          or the int8 .. float64 spellings)
//   element face M
//   property list uchar int vertex_indices
//   end_header
// What we take from it:
//   - vertex x y z (required), nx ny nz (shading normals, normalised at load), and the
//   first
//     complete pair of u v, s t or texture_u texture_v as texture coordinates, stored as
//     they are (Mitsuba 3's PLY loader does not flip v, unlike its OBJ loader); these
//     must be float or double properties (Mitsuba would rescale integer ones; no file we
//     know of has them);
//   - face vertex_indices (or vertex_index), a list of at least 3 indices of any integer
//     type; a polygon is fan-triangulated (0, i, i + 1) as Mitsuba does;
//   - every other property and element (colours, edges, materials) is read past and
//     ignored.
// Shading normals: the file's unless `face_normals`; when the file has none,
// angle-weighted vertex normals (ComputeVertexNormals), as Mitsuba 3 computes them.
//
// Strictness: a wrong magic, an unknown header line or type, a truncated body, bytes
// after the last element, a non-number, a non-finite or out-of-float-range coordinate and
// an index out of range are SceneErrors naming the file and the element record (and, in a
// binary file, the byte offset). Counts are checked against the bytes left before
// anything is allocated, so a header that claims 2^60 vertices is refused, not a
// std::bad_alloc.
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <new>
#include <string>
#include <vector>

#include "core/scene.h"

namespace lumenfarm {

namespace {

enum class PlyType {
    kInt8,
    kUInt8,
    kInt16,
    kUInt16,
    kInt32,
    kUInt32,
    kFloat32,
    kFloat64
};

bool ParseType(std::string_view s, PlyType& t) {
    struct Name {
        const char* a;
        const char* b;
        PlyType t;
    };
    static const Name names[] = {{"char", "int8", PlyType::kInt8},
                                 {"uchar", "uint8", PlyType::kUInt8},
                                 {"short", "int16", PlyType::kInt16},
                                 {"ushort", "uint16", PlyType::kUInt16},
                                 {"int", "int32", PlyType::kInt32},
                                 {"uint", "uint32", PlyType::kUInt32},
                                 {"float", "float32", PlyType::kFloat32},
                                 {"double", "float64", PlyType::kFloat64}};
    for (const Name& n : names)
        if (s == n.a || s == n.b) {
            t = n.t;
            return true;
        }
    return false;
}

size_t TypeSize(PlyType t) {
    switch (t) {
        case PlyType::kInt8:
        case PlyType::kUInt8:
            return 1;
        case PlyType::kInt16:
        case PlyType::kUInt16:
            return 2;
        case PlyType::kInt32:
        case PlyType::kUInt32:
        case PlyType::kFloat32:
            return 4;
        case PlyType::kFloat64:
            return 8;
    }
    return 1;
}

bool IsFloatType(PlyType t) { return t == PlyType::kFloat32 || t == PlyType::kFloat64; }

struct Property {
    std::string name;
    bool list = false;
    PlyType count_type = PlyType::kUInt8;  // lists only
    PlyType type = PlyType::kFloat32;      // the value (or list item) type
};

struct Element {
    std::string name;
    uint64_t count = 0;
    std::vector<Property> props;
    int Find(std::string_view n) const {
        for (size_t i = 0; i < props.size(); ++i)
            if (props[i].name == n) return int(i);
        return -1;
    }
};

enum class Encoding { kAscii, kLittle, kBig };

// Reads the body's values one at a time, as text tokens or binary numbers.
class BodyReader {
  public:
    BodyReader(const std::string& path, const std::string& text, size_t start,
               Encoding enc)
        : path_(path),
          p_(text.data() + start),
          begin_(text.data()),
          end_(text.data() + text.size()),
          enc_(enc) {}

    // Where we are, for messages: set by the caller per record.
    void At(const std::string& element, uint64_t record) {
        element_ = &element;
        record_ = record;
    }
    size_t Remaining() const { return size_t(end_ - p_); }

    [[noreturn]] void Fail(const std::string& what) const {
        std::string at =
            path_ + ": element '" + *element_ + "' " + std::to_string(record_);
        if (enc_ != Encoding::kAscii)
            at += " (byte offset " + std::to_string(p_ - begin_) + ")";
        throw SceneError(at + ": " + what);
    }

    // One value as a double (integers are exact: at most 32 bits).
    double Value(PlyType t) {
        if (enc_ == Encoding::kAscii) return TextValue(t);
        const size_t n = TypeSize(t);
        if (Remaining() < n) Fail("the file ends here (truncated)");
        unsigned char b[8];
        std::memcpy(b, p_, n);
        p_ += n;
        const bool swap =
            (enc_ == Encoding::kBig) != (std::endian::native == std::endian::big);
        if (swap)
            for (size_t i = 0; i < n / 2; ++i) std::swap(b[i], b[n - 1 - i]);
        switch (t) {
            case PlyType::kInt8: {
                int8_t v;
                std::memcpy(&v, b, 1);
                return v;
            }
            case PlyType::kUInt8:
                return b[0];
            case PlyType::kInt16: {
                int16_t v;
                std::memcpy(&v, b, 2);
                return v;
            }
            case PlyType::kUInt16: {
                uint16_t v;
                std::memcpy(&v, b, 2);
                return v;
            }
            case PlyType::kInt32: {
                int32_t v;
                std::memcpy(&v, b, 4);
                return v;
            }
            case PlyType::kUInt32: {
                uint32_t v;
                std::memcpy(&v, b, 4);
                return v;
            }
            case PlyType::kFloat32: {
                float v;
                std::memcpy(&v, b, 4);
                return v;
            }
            case PlyType::kFloat64: {
                double v;
                std::memcpy(&v, b, 8);
                return v;
            }
        }
        return 0;
    }

    // After the last element: nothing but (in a text file) white space.
    void ExpectEnd() {
        if (enc_ == Encoding::kAscii) SkipSpace();
        if (p_ != end_)
            throw SceneError(
                path_ + ": " + std::to_string(end_ - p_) +
                " bytes after the last element (the header's counts are wrong?)");
    }

  private:
    void SkipSpace() {
        while (p_ < end_ && (*p_ == ' ' || *p_ == '\t' || *p_ == '\n' || *p_ == '\r'))
            ++p_;
    }
    double TextValue(PlyType t) {
        SkipSpace();
        const char* b = p_;
        while (p_ < end_ && !(*p_ == ' ' || *p_ == '\t' || *p_ == '\n' || *p_ == '\r'))
            ++p_;
        if (b == p_) Fail("the file ends here (truncated)");
        const std::string_view tok(b, size_t(p_ - b));
        const char* s = b;
        if (*s == '+') ++s;
        double d = 0;
        if (IsFloatType(t)) {
            const auto [ptr, ec] = std::from_chars(s, p_, d);
            if (ec == std::errc::result_out_of_range && ptr == p_) {
                // Beyond double's range: a tiny value is zero, a huge one is refused
                // below.
                const auto e = tok.find_first_of("eE");
                if (e != std::string_view::npos &&
                    tok.substr(e + 1).find('-') != std::string_view::npos)
                    return 0.0;
                d = std::numeric_limits<double>::infinity();
            } else if (ec != std::errc() || ptr != p_) {
                Fail("not a number: '" + std::string(tok) + "'");
            }
        } else {
            long long v = 0;
            const auto [ptr, ec] = std::from_chars(s, p_, v);
            if (ec != std::errc() || ptr != p_)
                Fail("not an integer: '" + std::string(tok) + "'");
            d = double(v);
        }
        return d;
    }

    const std::string& path_;
    const char* p_;
    const char* begin_;
    const char* end_;
    Encoding enc_;
    const std::string* element_ = nullptr;
    uint64_t record_ = 0;
};

// One header line, split into whitespace-separated tokens; failures name its line number.
struct HeaderLine {
    const std::string& path;
    size_t line_no;
    std::string_view line;
    std::vector<std::string_view> tok;

    HeaderLine(const std::string& file, size_t number, std::string_view text)
        : path(file), line_no(number), line(text) {
        for (size_t i = 0; i < line.size();) {
            while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
            const size_t b = i;
            while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
            if (i > b) tok.push_back(line.substr(b, i - b));
        }
    }
    [[noreturn]] void Fail(const std::string& what) const {
        throw SceneError(path + ":" + std::to_string(line_no) + ": " + what);
    }
};

// format <encoding> 1.0
Encoding ParseFormatLine(const HeaderLine& h) {
    const auto& tok = h.tok;
    if (tok.size() != 3) h.Fail("expected 'format <encoding> 1.0'");
    Encoding enc = Encoding::kAscii;
    if (tok[1] == "ascii")
        enc = Encoding::kAscii;
    else if (tok[1] == "binary_little_endian")
        enc = Encoding::kLittle;
    else if (tok[1] == "binary_big_endian")
        enc = Encoding::kBig;
    else
        h.Fail("unknown PLY format '" + std::string(tok[1]) + "'");
    if (tok[2] != "1.0") h.Fail("unknown PLY version '" + std::string(tok[2]) + "'");
    return enc;
}

// element <name> <count>
void ParseElementLine(const HeaderLine& h, std::vector<Element>& elements) {
    const auto& tok = h.tok;
    if (tok.size() != 3) h.Fail("expected 'element <name> <count>'");
    Element e;
    e.name = tok[1];
    const auto [ptr, ec] =
        std::from_chars(tok[2].data(), tok[2].data() + tok[2].size(), e.count);
    if (ec != std::errc() || ptr != tok[2].data() + tok[2].size())
        h.Fail("bad element count '" + std::string(tok[2]) + "'");
    for (const Element& o : elements)
        if (o.name == e.name) h.Fail("element '" + e.name + "' declared twice");
    elements.push_back(std::move(e));
}

// property <type> <name>, or property list <count type> <type> <name>
void ParsePropertyLine(const HeaderLine& h, std::vector<Element>& elements) {
    const auto& tok = h.tok;
    if (elements.empty()) h.Fail("property before any element");
    Property p;
    if (tok.size() == 5 && tok[1] == "list") {
        p.list = true;
        if (!ParseType(tok[2], p.count_type) || !ParseType(tok[3], p.type))
            h.Fail("unknown property type in '" + std::string(h.line) + "'");
        if (IsFloatType(p.count_type)) h.Fail("a list count must have an integer type");
        p.name = tok[4];
    } else if (tok.size() == 3) {
        if (!ParseType(tok[1], p.type))
            h.Fail("unknown property type '" + std::string(tok[1]) + "'");
        p.name = tok[2];
    } else {
        h.Fail(
            "expected 'property <type> <name>' or 'property list <type> <type> <name>'");
    }
    if (elements.back().Find(p.name) >= 0)
        h.Fail("property '" + p.name + "' declared twice");
    elements.back().props.push_back(std::move(p));
}

// The header, up to and including the line "end_header". Returns the body's offset.
size_t ParseHeader(const std::string& path, const std::string& text, Encoding& enc,
                   std::vector<Element>& elements) {
    size_t pos = 0, line_no = 0;
    bool have_format = false;
    while (true) {
        if (pos >= text.size())
            HeaderLine(path, line_no, {})
                .Fail("the header has no end_header line (truncated?)");
        size_t eol = text.find('\n', pos);
        if (eol == std::string::npos) eol = text.size();
        std::string_view line(text.data() + pos, eol - pos);
        pos = eol + 1;
        ++line_no;
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        const HeaderLine h(path, line_no, line);
        const auto& tok = h.tok;
        if (line_no == 1) {
            if (tok.size() != 1 || tok[0] != "ply")
                throw SceneError(path +
                                 ": not a PLY file (it does not start with 'ply')");
            continue;
        }
        if (tok.empty() || tok[0] == "comment" || tok[0] == "obj_info") continue;
        if (tok[0] == "format") {
            if (have_format) h.Fail("a second format line");
            enc = ParseFormatLine(h);
            have_format = true;
        } else if (tok[0] == "element") {
            if (!have_format) h.Fail("element before the format line");
            ParseElementLine(h, elements);
        } else if (tok[0] == "property") {
            ParsePropertyLine(h, elements);
        } else if (tok[0] == "end_header") {
            if (!have_format) h.Fail("no format line before end_header");
            return pos > text.size() ? text.size() : pos;
        } else {
            h.Fail("unknown PLY header line '" + std::string(tok[0]) + "'");
        }
    }
}

// Refuses an element that claims more records than the bytes left can hold, before
// anything is allocated for them. The smallest a record can be: binary, the fixed sizes
// (a list at least its count); text, one character and a separator per value.
void CheckRecordCount(const std::string& path, const Element& e, Encoding enc,
                      const BodyReader& in) {
    size_t min_record = 0;
    for (const Property& p : e.props)
        min_record +=
            enc == Encoding::kAscii ? 2 : TypeSize(p.list ? p.count_type : p.type);
    if (min_record == 0 && e.count > 0)
        throw SceneError(path + ": element '" + e.name + "' has no properties");
    if (e.count > 0 && e.count > (in.Remaining() + 1) / min_record)
        throw SceneError(path + ": element '" + e.name + "' claims " +
                         std::to_string(e.count) + " records, more than the " +
                         std::to_string(in.Remaining()) +
                         " bytes left can hold (truncated?)");
}

// Which properties of an element ParsePLY keeps (-1: none): a vertex's x y z, nx ny nz
// and u v; a face's vertex index list.
struct Columns {
    int x = -1, y = -1, z = -1, nx = -1, ny = -1, nz = -1, u = -1, v = -1, idx = -1;
    bool normals() const { return nx >= 0; }
    bool uvs() const { return u >= 0; }
    // The slot of property i in a record's values (x y z nx ny nz u v), -1 if unused.
    int Slot(int i) const {
        return i == x    ? 0
               : i == y  ? 1
               : i == z  ? 2
               : i == nx ? 3
               : i == ny ? 4
               : i == nz ? 5
               : i == u  ? 6
               : i == v  ? 7
                         : -1;
    }
};

Columns VertexColumns(const std::string& path, const Element& e) {
    Columns c;
    c.x = e.Find("x"), c.y = e.Find("y"), c.z = e.Find("z");
    if (c.x < 0 || c.y < 0 || c.z < 0)
        throw SceneError(path + ": the vertex element needs properties x, y and z");
    c.nx = e.Find("nx"), c.ny = e.Find("ny"), c.nz = e.Find("nz");
    if (!(c.nx >= 0 && c.ny >= 0 && c.nz >= 0)) c.nx = c.ny = c.nz = -1;
    static const char* const uv_names[][2] = {
        {"u", "v"}, {"s", "t"}, {"texture_u", "texture_v"}};
    for (const auto& names : uv_names) {
        c.u = e.Find(names[0]), c.v = e.Find(names[1]);
        if (c.u >= 0 && c.v >= 0) break;
        c.u = c.v = -1;
    }
    for (int i : {c.x, c.y, c.z, c.nx, c.ny, c.nz, c.u, c.v})
        if (i >= 0 && (e.props[size_t(i)].list || !IsFloatType(e.props[size_t(i)].type)))
            throw SceneError(path + ": vertex property '" + e.props[size_t(i)].name +
                             "' must be a float or double");
    return c;
}

Columns FaceColumns(const std::string& path, const Element& e, bool have_vertices) {
    Columns c;
    c.idx = e.Find("vertex_indices");
    if (c.idx < 0) c.idx = e.Find("vertex_index");
    if (c.idx < 0 || !e.props[size_t(c.idx)].list)
        throw SceneError(path +
                         ": the face element needs a list property vertex_indices");
    if (IsFloatType(e.props[size_t(c.idx)].type))
        throw SceneError(path + ": face indices must have an integer type");
    if (!have_vertices)
        throw SceneError(path + ": the face element comes before the vertex element");
    return c;
}

// A face's vertex index list (its count already read), fan-triangulated into the mesh.
void ReadFace(BodyReader& in, const Property& p, double n, uint64_t vertex_count,
              std::vector<uint32_t>& face, TriangleMesh& mesh) {
    if (n < 3) in.Fail("a face needs at least 3 vertices");
    face.clear();
    for (double k = 0; k < n; ++k) {
        const double vi = in.Value(p.type);
        if (vi < 0 || vi >= double(vertex_count))
            in.Fail("vertex index " + std::to_string(int64_t(vi)) + " out of range (" +
                    std::to_string(vertex_count) + " vertices)");
        face.push_back(uint32_t(vi));
    }
    for (size_t k = 1; k + 1 < face.size(); ++k)
        mesh.indices.insert(mesh.indices.end(), {face[0], face[k], face[k + 1]});
}

// Record r of a vertex element, from its values (x y z nx ny nz u v).
void StoreVertex(BodyReader& in, const double val[8], const Columns& c, uint64_t r,
                 bool face_normals, TriangleMesh& mesh) {
    mesh.positions[r] = Vec3(float(val[0]), float(val[1]), float(val[2]));
    if (c.normals()) {
        const Vec3 n = Vec3(float(val[3]), float(val[4]), float(val[5]));
        const float len = Length(n);
        if (!(len > 0) && !face_normals) in.Fail("zero-length normal");
        mesh.normals[r] = len > 0 ? n / len : Vec3(0, 0, 1);
    }
    if (c.uvs()) mesh.uvs[r] = Vec2(float(val[6]), float(val[7]));
}

// The records of one element: a vertex's values, a face's triangles, anything else read
// past.
void ReadElement(BodyReader& in, const Element& e, const Columns& c,
                 uint64_t vertex_count, bool face_normals, TriangleMesh& mesh) {
    std::vector<uint32_t> face;
    for (uint64_t r = 0; r < e.count; ++r) {
        in.At(e.name, r);
        double val[9] = {};  // x y z nx ny nz u v
        for (size_t pi = 0; pi < e.props.size(); ++pi) {
            const Property& p = e.props[pi];
            const int i = int(pi);
            if (p.list) {
                const double n = in.Value(p.count_type);
                if (n < 0) in.Fail("negative list length");
                if (i != c.idx) {
                    for (double k = 0; k < n; ++k) in.Value(p.type);
                    continue;
                }
                ReadFace(in, p, n, vertex_count, face, mesh);
                continue;
            }
            const double d = in.Value(p.type);
            const int slot = c.Slot(i);
            if (slot < 0) continue;
            if (!std::isfinite(d) ||
                std::fabs(d) > double(std::numeric_limits<float>::max()))
                in.Fail("property '" + p.name + "' is " + std::to_string(d) +
                        " (must be finite, within +-3.4e38)");
            val[slot] = d;
        }
        if (e.name == "vertex") StoreVertex(in, val, c, r, face_normals, mesh);
    }
}

TriangleMesh ParsePLY(const std::string& path, const std::string& text,
                      bool face_normals) {
    Encoding enc = Encoding::kAscii;
    std::vector<Element> elements;
    const size_t body = ParseHeader(path, text, enc, elements);
    BodyReader in(path, text, body, enc);

    TriangleMesh mesh;
    bool have_vertices = false, have_faces = false, have_normals = false;
    uint64_t vertex_count = 0;
    for (const Element& e : elements) {
        CheckRecordCount(path, e, enc, in);
        Columns c;
        if (e.name == "vertex") {
            have_vertices = true;
            vertex_count = e.count;
            c = VertexColumns(path, e);
            have_normals = c.normals();
            if (vertex_count > 0xffffffffull)
                throw SceneError(path + ": more than 2^32 - 1 vertices");
            mesh.positions.resize(size_t(vertex_count));
            if (c.normals()) mesh.normals.resize(size_t(vertex_count));
            if (c.uvs()) mesh.uvs.resize(size_t(vertex_count));
        } else if (e.name == "face") {
            have_faces = true;
            c = FaceColumns(path, e, have_vertices);
            mesh.indices.reserve(size_t(e.count) * 3);
        }
        ReadElement(in, e, c, vertex_count, face_normals, mesh);
    }
    in.ExpectEnd();
    if (!have_vertices || !have_faces || mesh.indices.empty())
        throw SceneError(path + ": PLY file has no faces");
    if (face_normals) {
        mesh.normals.clear();
    } else if (!have_normals) {
        ComputeVertexNormals(mesh);
    }
    return mesh;
}

}  // namespace

TriangleMesh LoadPLY(const std::string& path, bool face_normals,
                     const FileAccess& access) {
    const uint64_t size = CheckInputFile(path, InputKind::kMesh, access);
    std::ifstream in(path, std::ios::binary);
    if (!in) throw SceneError(path + ": cannot open PLY file");
    try {
        std::string text(size_t(size), '\0');
        in.read(text.data(), std::streamsize(size));
        text.resize(size_t(in.gcount()));  // never more than was checked
        return ParsePLY(path, text, face_normals);
    } catch (const std::bad_alloc&) {
        throw SceneError(path + ": cannot allocate memory for the mesh of this " +
                         std::to_string(size) + "-byte PLY file");
    }
}

}  // namespace lumenfarm
