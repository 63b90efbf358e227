// Wavefront OBJ reader: the subset the scenes use. Vertices `v`, faces `f` (any of the v,
// v/vt, v//vn, v/vt/vn forms; negative indices count from the end; polygons are
// fan-triangulated), with `vt`, `vn`, `o`, `g`, `s`, `mtllib` and `usemtl` accepted and not
// used (flat shading; the scene file assigns the material). Anything else is an error naming
// the line.
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "core/scene.h"

namespace lumenfarm {

namespace {

[[noreturn]] void Fail(const std::string& path, size_t line, const std::string& what) {
    throw SceneError(path + ":" + std::to_string(line) + ": " + what);
}

float ParseFloat(const std::string& tok, const std::string& path, size_t line) {
    char* end = nullptr;
    const float v = std::strtof(tok.c_str(), &end);
    if (end == tok.c_str() || *end != '\0') Fail(path, line, "not a number: '" + tok + "'");
    if (!std::isfinite(v)) Fail(path, line, "non-finite coordinate: '" + tok + "'");
    return v;
}

}  // namespace

TriangleMesh LoadOBJ(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw SceneError(path + ": cannot open OBJ file");
    TriangleMesh mesh;
    std::string text, keyword, tok;
    size_t line_no = 0;
    std::vector<uint32_t> face;
    while (std::getline(in, text)) {
        ++line_no;
        if (!text.empty() && text.back() == '\r') text.pop_back();
        std::istringstream ls(text);
        if (!(ls >> keyword) || keyword[0] == '#') continue;
        if (keyword == "v") {
            Vec3 p;
            for (int i = 0; i < 3; ++i) {
                if (!(ls >> tok)) Fail(path, line_no, "vertex needs 3 coordinates");
                p[i] = ParseFloat(tok, path, line_no);
            }
            mesh.positions.push_back(p);
        } else if (keyword == "f") {
            face.clear();
            while (ls >> tok) {
                const std::string first = tok.substr(0, tok.find('/'));
                char* end = nullptr;
                const long idx = std::strtol(first.c_str(), &end, 10);
                if (end == first.c_str() || *end != '\0' || idx == 0)
                    Fail(path, line_no, "bad face index '" + tok + "'");
                const long n = long(mesh.positions.size());
                const long resolved = idx > 0 ? idx - 1 : n + idx;
                if (resolved < 0 || resolved >= n)
                    Fail(path, line_no, "face index " + std::to_string(idx) +
                                            " out of range (" + std::to_string(n) +
                                            " vertices so far)");
                face.push_back(uint32_t(resolved));
            }
            if (face.size() < 3) Fail(path, line_no, "face needs at least 3 vertices");
            for (size_t i = 1; i + 1 < face.size(); ++i) {
                mesh.indices.push_back(face[0]);
                mesh.indices.push_back(face[i]);
                mesh.indices.push_back(face[i + 1]);
            }
        } else if (keyword == "vt" || keyword == "vn" || keyword == "o" || keyword == "g" ||
                   keyword == "s" || keyword == "mtllib" || keyword == "usemtl") {
            continue;
        } else {
            Fail(path, line_no, "unsupported OBJ statement '" + keyword + "'");
        }
    }
    if (mesh.indices.empty()) throw SceneError(path + ": OBJ file has no faces");
    return mesh;
}

}  // namespace lumenfarm
