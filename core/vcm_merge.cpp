// VertexCM's merging: the photon map of an iteration's light vertices and the merges at a
// camera vertex.
#include <stdexcept>
#include <string>

#include "core/vcm.h"
#include "core/vcm_internal.h"
#include "util/memory.h"

namespace lumenfarm {

// Merging with the light vertices within r [VCM (37)-(39)].
void VertexCM::Merge(const SurfaceHit& hit, const VertexBSDF& bsdf, const PathState& ps,
                     const Constants& k, uint64_t& merges, Color& L) const {
    const int max_depth = ctx_.settings.max_depth;
    Color sum(0.0f);
    uint64_t found = 0;
    const float inv_cont = 1 / bsdf.cont;
    grid_.Query(
        hit.p, [&](uint32_t slot) -> const Vec3& { return vertices_[slot].p; },
        [&](uint32_t slot) {
            const LightVertex& v = vertices_[slot];
            if (v.length() + ps.length > max_depth) return;
            ++found;
            float cos_cam, cos_geo, cam_dir, cam_rev;
            const Vec3 wl = v.wo();
            const Color f = bsdf.Evaluate(wl, cos_cam, cos_geo, cam_dir, cam_rev);
            if (IsBlack(f) || !(cos_geo > 0)) return;
            // The reverse pdf belongs to the light vertex's survival probability: it
            // would govern the light path's continuation.
            cam_rev = cam_rev * inv_cont * cont_of_shape_[size_t(prims_.ShapeOf(v.prim))];
            const double mis =
                mis::WeightMerge(LightState(v, k), ps.mis, cam_dir, cam_rev, k.mis);
            // Irradiance on the geometric surface, seen through the shading normal.
            sum += f * v.beta() * float(mis * cos_cam / cos_geo);
        });
    merges += found;
    L += ps.beta * sum * float(k.vm_normalization);
}

// Merging's photon map: the vertices again, in the grid's slot order (a bucket's
// vertices contiguous). offset: IndexLightPaths's.
void VertexCM::BuildPhotonMap(const std::vector<size_t>& offset, const Constants& k,
                              tbb::task_arena& arena) {
    const size_t n_chunks = chunks_.size();
    const size_t total = offset[n_chunks];
    if (total * sizeof(LightVertex) > MemoryAvailableBytes())
        throw std::runtime_error("the photon map of one iteration needs " +
                                 std::to_string((total * sizeof(LightVertex)) >> 20) +
                                 " MiB, more than is available");
    // The grid reads positions many times: gather them once, contiguously.
    std::vector<Vec3>& positions = positions_;
    positions.resize(total);
    arena.execute([&] {
        tbb::parallel_for(size_t(0), n_chunks, [&](size_t c) {
            const Chunk& ch = chunks_[c];
            for (size_t j = 0; j < ch.vertices.size(); ++j)
                positions[offset[c] + j] = ch.vertices[j].p;
        });
    });
    grid_.Build(
        total, [&](size_t i) -> const Vec3& { return positions[i]; }, k.radius, arena,
        slot_of_);
    vertices_.resize(total);
    arena.execute([&] {
        tbb::parallel_for(size_t(0), n_chunks, [&](size_t c) {
            const Chunk& ch = chunks_[c];
            for (size_t j = 0; j < ch.vertices.size(); ++j)
                vertices_[slot_of_[offset[c] + j]] = ch.vertices[j];
        });
    });
}

}  // namespace lumenfarm
