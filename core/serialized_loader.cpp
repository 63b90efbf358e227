// Mitsuba 0.6's `serialized` mesh format (also read by Mitsuba 3), one file holding
// several triangle meshes, each found through a table at the end of the file. All numbers
// are little-endian.
//   per shape, at its offset:
//     uint16 0x041C (the format's magic), uint16 version (3, or 4 which adds a name)
//     a zlib stream of:
//       uint32 flags   0x0001 normals, 0x0002 texture coordinates, 0x0008 vertex colours,
//                      0x0010 face normals, 0x1000 single precision, 0x2000 double
//                      precision
//       (version 4)    the shape's name, a NUL-terminated UTF-8 string
//       uint64 vertex count, uint64 triangle count
//       positions      3 floats (or doubles) per vertex
//       normals        3 per vertex, if flagged
//       uvs            2 per vertex, if flagged; stored as they are (Mitsuba does not
//       flip v) colours        3 per vertex, if flagged (read past, not used) indices 3
//       uint32 per triangle (uint64 beyond 2^32 vertices; refused here)
//   at the end: the offset of each shape's header (uint32 in version 3, uint64 in version
//   4), then the uint32 number of shapes.
// Shading normals: the file's, unless the scene or the file's face-normals flag asks for
// face normals; none in the file: angle-weighted vertex normals, as Mitsuba computes
// them.
//
// Strictness: a wrong magic or version, a table that does not fit the file, shape_index
// out of range, a corrupt or truncated zlib stream, non-finite values and indices out of
// range are SceneErrors naming the file, the shape and the byte offset. The vertex and
// triangle counts are checked against what the shape's compressed bytes can expand to
// (deflate expands at most ~1032:1) before anything is allocated.
#include <zlib.h>

#include <bit>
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

constexpr uint16_t kMagic = 0x041C;
enum : uint32_t {
    kHasNormals = 0x0001,
    kHasTexcoords = 0x0002,
    kHasColors = 0x0008,
    kFaceNormals = 0x0010,
    kSinglePrecision = 0x1000,
    kDoublePrecision = 0x2000,
};

template <typename T>
T LoadLE(const unsigned char* p) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, p, sizeof(T));
    if constexpr (std::endian::native == std::endian::big)
        for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
    T v;
    std::memcpy(&v, b, sizeof(T));
    return v;
}

// Inflates one shape's zlib stream on demand.
class Inflater {
  public:
    Inflater(const std::string& where, const unsigned char* data, size_t size)
        : where_(where) {
        zs_.next_in = const_cast<unsigned char*>(data);
        zs_.avail_in = uInt(std::min<size_t>(size, std::numeric_limits<uInt>::max()));
        rest_ = size - zs_.avail_in;
        if (inflateInit(&zs_) != Z_OK) throw SceneError(where_ + ": cannot start zlib");
    }
    ~Inflater() { inflateEnd(&zs_); }
    Inflater(const Inflater&) = delete;
    Inflater& operator=(const Inflater&) = delete;

    uint64_t produced() const { return produced_; }

    void Read(void* dst, size_t n, const char* what) {
        auto* out = static_cast<unsigned char*>(dst);
        while (n > 0) {
            if (ended_)
                throw SceneError(where_ + ": the compressed data ends inside the " +
                                 std::string(what) + " (after " +
                                 std::to_string(produced_) + " bytes; truncated)");
            if (zs_.avail_in == 0 && rest_ > 0) {
                zs_.avail_in =
                    uInt(std::min<size_t>(rest_, std::numeric_limits<uInt>::max()));
                rest_ -= zs_.avail_in;
            }
            const uInt chunk =
                uInt(std::min<size_t>(n, std::numeric_limits<uInt>::max()));
            zs_.next_out = out;
            zs_.avail_out = chunk;
            const int rc = inflate(&zs_, Z_NO_FLUSH);
            const size_t got = chunk - zs_.avail_out;
            out += got;
            n -= got;
            produced_ += got;
            if (rc == Z_STREAM_END) {
                ended_ = true;
            } else if (rc == Z_BUF_ERROR && zs_.avail_in == 0 && rest_ == 0) {
                ended_ = true;  // input exhausted without the stream's end: truncated
            } else if (rc != Z_OK && rc != Z_BUF_ERROR) {
                throw SceneError(
                    where_ + ": corrupt zlib stream in the " + std::string(what) +
                    " (after " + std::to_string(produced_) + " bytes: " +
                    (zs_.msg ? zs_.msg : "error " + std::to_string(rc)) + ")");
            }
        }
    }
    // After the last array: the stream must end here (its adler32 checked by zlib).
    void Finish() {
        unsigned char extra;
        while (!ended_) {
            if (zs_.avail_in == 0 && rest_ > 0) {
                zs_.avail_in =
                    uInt(std::min<size_t>(rest_, std::numeric_limits<uInt>::max()));
                rest_ -= zs_.avail_in;
            }
            zs_.next_out = &extra;
            zs_.avail_out = 1;
            const int rc = inflate(&zs_, Z_NO_FLUSH);
            if (zs_.avail_out == 0)
                throw SceneError(where_ +
                                 ": more data after the indices (corrupt counts?)");
            if (rc == Z_STREAM_END) return;
            if (rc == Z_BUF_ERROR && zs_.avail_in == 0 && rest_ == 0)
                throw SceneError(where_ +
                                 ": the compressed data ends before the stream's "
                                 "checksum (truncated)");
            if (rc != Z_OK && rc != Z_BUF_ERROR)
                throw SceneError(where_ + ": corrupt zlib stream at its end (" +
                                 (zs_.msg ? zs_.msg : "error " + std::to_string(rc)) +
                                 ")");
        }
    }
    template <typename T>
    T Get(const char* what) {
        unsigned char b[sizeof(T)];
        Read(b, sizeof(T), what);
        return LoadLE<T>(b);
    }

  private:
    std::string where_;
    z_stream zs_{};
    size_t rest_ = 0;
    uint64_t produced_ = 0;
    bool ended_ = false;
};

// `count` vectors of `dim` floats or doubles, checked finite and within float range.
std::vector<float> ReadReals(Inflater& z, uint64_t count, int dim, bool dbl,
                             const char* what, const std::string& where) {
    const size_t n = size_t(count) * size_t(dim);
    const size_t width = dbl ? 8 : 4;
    std::vector<unsigned char> raw(n * width);
    z.Read(raw.data(), raw.size(), what);
    std::vector<float> out(n);
    for (size_t i = 0; i < n; ++i) {
        const double d =
            dbl ? LoadLE<double>(&raw[i * 8]) : double(LoadLE<float>(&raw[i * 4]));
        if (!std::isfinite(d) || std::fabs(d) > double(std::numeric_limits<float>::max()))
            throw SceneError(where + ": " + what + " of vertex " +
                             std::to_string(i / size_t(dim)) + " is " +
                             std::to_string(d) + " (must be finite, within +-3.4e38)");
        out[i] = float(d);
    }
    return out;
}

// Where shape `shape_index` lies in the file: its version's shape table, at the file's
// end, gives the offset of each shape's compressed stream.
struct ShapeSpan {
    uint16_t version;
    uint64_t begin, end;  // the shape's bytes, its 4-byte header included
    std::string where;    // the file, shape and offset, for messages
};

ShapeSpan LocateShape(const std::string& path, const unsigned char* data, size_t size,
                      uint64_t shape_index) {
    if (size < 8 || LoadLE<uint16_t>(data) != kMagic)
        throw SceneError(path + ": not a Mitsuba serialized mesh (no 0x041C header)");
    const uint16_t version = LoadLE<uint16_t>(data + 2);
    if (version != 3 && version != 4)
        throw SceneError(path + ": serialized format version " + std::to_string(version) +
                         " (expected 3 or 4)");
    const size_t entry = version == 3 ? 4 : 8;
    const uint64_t count = LoadLE<uint32_t>(data + size - 4);
    if (count == 0 || count > (size - 4) / entry)
        throw SceneError(path + ": the shape table at the file's end claims " +
                         std::to_string(count) + " shapes, which does not fit the " +
                         std::to_string(size) + "-byte file (truncated?)");
    if (shape_index >= count)
        throw SceneError(path + ": shape_index " + std::to_string(shape_index) +
                         " out of range (the file holds " + std::to_string(count) +
                         " shapes)");
    const size_t table = size - 4 - size_t(count) * entry;
    auto offset_of = [&](uint64_t i) -> uint64_t {
        const unsigned char* p = data + table + size_t(i) * entry;
        return version == 3 ? LoadLE<uint32_t>(p) : LoadLE<uint64_t>(p);
    };
    const uint64_t begin = offset_of(shape_index);
    const uint64_t end = shape_index + 1 < count ? offset_of(shape_index + 1) : table;
    const std::string where = path + ": shape " + std::to_string(shape_index) +
                              " (at byte " + std::to_string(begin) + ")";
    if (!(begin < end && end <= table && end - begin > 4))
        throw SceneError(where +
                         ": the shape table's offsets are out of order or past the data");
    if (LoadLE<uint16_t>(data + begin) != kMagic ||
        LoadLE<uint16_t>(data + begin + 2) != version)
        throw SceneError(where + ": no 0x041C header of version " +
                         std::to_string(version) + " at the shape's offset");
    return {version, begin, end, where};
}

// The start of a shape's stream: its flags, name (version 4) and counts, the counts
// checked against what its compressed bytes can hold.
struct ShapeHeader {
    uint32_t flags;
    bool dbl;  // double precision
    uint64_t vertices, triangles;
};

ShapeHeader ReadShapeHeader(Inflater& z, const ShapeSpan& span) {
    const std::string& where = span.where;
    ShapeHeader h;
    h.flags = z.Get<uint32_t>("flags");
    const uint32_t flags = h.flags;
    if ((flags & kSinglePrecision) && (flags & kDoublePrecision))
        throw SceneError(where + ": flags give both single and double precision");
    h.dbl = (flags & kDoublePrecision) != 0;
    if (span.version == 4) {  // the name: read past
        for (size_t n = 0;; ++n) {
            if (n > 65536)
                throw SceneError(where + ": the shape's name is not terminated");
            if (z.Get<char>("name") == '\0') break;
        }
    }
    const uint64_t vertices = h.vertices = z.Get<uint64_t>("vertex count");
    const uint64_t triangles = h.triangles = z.Get<uint64_t>("triangle count");
    if (vertices > 0xffffffffull)
        throw SceneError(where + ": " + std::to_string(vertices) +
                         " vertices, more than 2^32 - 1");
    // What the counts need in decompressed bytes, against what the stream can hold.
    const uint64_t limit = 1032 * (span.end - span.begin) + 1024;
    const uint64_t per_vertex =
        uint64_t(h.dbl ? 8 : 4) *
        (3 + ((flags & kHasNormals) ? 3 : 0) + ((flags & kHasTexcoords) ? 2 : 0) +
         ((flags & kHasColors) ? 3 : 0));
    if (vertices > limit / per_vertex || triangles > limit / 12 ||
        vertices * per_vertex + triangles * 12 > limit)
        throw SceneError(where + ": " + std::to_string(vertices) + " vertices and " +
                         std::to_string(triangles) + " triangles cannot fit in its " +
                         std::to_string(span.end - span.begin) +
                         " compressed bytes (corrupt counts)");
    if (vertices == 0 || triangles == 0)
        throw SceneError(where + ": the shape has no triangles");
    return h;
}

// The vertex arrays: positions, then normals (kept unless flat), texture coordinates and
// colours (read past), as the flags say.
void ReadVertices(Inflater& z, const ShapeHeader& h, bool flat, const std::string& where,
                  TriangleMesh& mesh) {
    const uint64_t vertices = h.vertices;
    const std::vector<float> p = ReadReals(z, vertices, 3, h.dbl, "position", where);
    mesh.positions.resize(size_t(vertices));
    for (size_t i = 0; i < mesh.positions.size(); ++i)
        mesh.positions[i] = Vec3(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
    if (h.flags & kHasNormals) {
        const std::vector<float> n = ReadReals(z, vertices, 3, h.dbl, "normal", where);
        if (!flat) {
            mesh.normals.resize(size_t(vertices));
            for (size_t i = 0; i < mesh.normals.size(); ++i) {
                const Vec3 v(n[3 * i], n[3 * i + 1], n[3 * i + 2]);
                const float len = Length(v);
                if (!(len > 0))
                    throw SceneError(where + ": zero-length normal of vertex " +
                                     std::to_string(i));
                mesh.normals[i] = v / len;
            }
        }
    }
    if (h.flags & kHasTexcoords) {
        const std::vector<float> t =
            ReadReals(z, vertices, 2, h.dbl, "texture coordinate", where);
        mesh.uvs.resize(size_t(vertices));
        for (size_t i = 0; i < mesh.uvs.size(); ++i)
            mesh.uvs[i] = Vec2(t[2 * i], t[2 * i + 1]);
    }
    if (h.flags & kHasColors) ReadReals(z, vertices, 3, h.dbl, "colour", where);
}

// The triangles' vertex indices, which end the stream, each checked against the vertex
// count.
void ReadIndices(Inflater& z, const ShapeHeader& h, const std::string& where,
                 TriangleMesh& mesh) {
    std::vector<unsigned char> raw(size_t(h.triangles) * 12);
    z.Read(raw.data(), raw.size(), "indices");
    z.Finish();
    mesh.indices.resize(size_t(h.triangles) * 3);
    for (size_t i = 0; i < mesh.indices.size(); ++i) {
        const uint32_t v = LoadLE<uint32_t>(&raw[4 * i]);
        if (v >= h.vertices)
            throw SceneError(where + ": triangle " + std::to_string(i / 3) +
                             " has vertex index " + std::to_string(v) +
                             " out of range (" + std::to_string(h.vertices) +
                             " vertices)");
        mesh.indices[i] = v;
    }
}

TriangleMesh ParseSerialized(const std::string& path, const std::string& bytes,
                             uint64_t shape_index, bool face_normals,
                             SerializedFlags* info) {
    const auto* data = reinterpret_cast<const unsigned char*>(bytes.data());
    const ShapeSpan span = LocateShape(path, data, bytes.size(), shape_index);
    Inflater z(span.where, data + span.begin + 4, size_t(span.end - span.begin - 4));
    const ShapeHeader h = ReadShapeHeader(z, span);

    TriangleMesh mesh;
    const bool flat = face_normals || (h.flags & kFaceNormals);
    if (info) {
        info->face_normals = (h.flags & kFaceNormals) != 0;
        info->colours = (h.flags & kHasColors) != 0;
    }
    ReadVertices(z, h, flat, span.where, mesh);
    ReadIndices(z, h, span.where, mesh);
    if (!flat && mesh.normals.empty()) ComputeVertexNormals(mesh);
    return mesh;
}

}  // namespace

uint32_t SerializedShapeCount(const std::string& path, const FileAccess& access) {
    const uint64_t size = CheckInputFile(path, InputKind::kMesh, access);
    std::ifstream in(path, std::ios::binary);
    if (!in) throw SceneError(path + ": cannot open serialized mesh file");
    unsigned char head[4] = {}, tail[4] = {};
    in.read(reinterpret_cast<char*>(head), 4);
    if (size < 8 || !in || LoadLE<uint16_t>(head) != kMagic)
        throw SceneError(path + ": not a Mitsuba serialized mesh (no 0x041C header)");
    in.seekg(std::streamoff(size - 4));
    in.read(reinterpret_cast<char*>(tail), 4);
    if (!in) throw SceneError(path + ": cannot read the shape table");
    return LoadLE<uint32_t>(tail);
}

TriangleMesh LoadSerialized(const std::string& path, uint64_t shape_index,
                            bool face_normals, const FileAccess& access,
                            SerializedFlags* info) {
    const uint64_t size = CheckInputFile(path, InputKind::kMesh, access);
    std::ifstream in(path, std::ios::binary);
    if (!in) throw SceneError(path + ": cannot open serialized mesh file");
    try {
        std::string bytes(size_t(size), '\0');
        in.read(bytes.data(), std::streamsize(size));
        bytes.resize(size_t(in.gcount()));  // never more than was checked
        return ParseSerialized(path, bytes, shape_index, face_normals, info);
    } catch (const std::bad_alloc&) {
        throw SceneError(path + ": cannot allocate memory for shape " +
                         std::to_string(shape_index) + " of this " +
                         std::to_string(size) + "-byte serialized file");
    }
}

}  // namespace lumenfarm
