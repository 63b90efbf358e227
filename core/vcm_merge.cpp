// VertexCM's merging: the photon map of an iteration's light vertices and the merges at a
// camera vertex.
#include <cmath>
#include <stdexcept>
#include <string>

#include "core/bsdf_inline.h"
#include "core/vcm.h"
#include "core/vcm_internal.h"
#include "util/memory.h"

namespace lumenfarm {

// Merging with the light vertices within r [VCM (37)-(39)]. The camera vertex's BSDF is
// evaluated at its fixed direction for every candidate: BSDFAtWo computes what depends
// on that direction once (VertexBSDF::Evaluate's arithmetic otherwise, the same bits).
void VertexCM::Merge(const SurfaceHit& hit, const VertexBSDF& bsdf, const PathState& ps,
                     const Constants& k, uint64_t& merges, Color& L) const {
    const int max_length = ctx_.settings.max_depth - ps.length;
    Color sum(0.0f);
    uint64_t found = 0;
    const float inv_cont = 1 / bsdf.cont;
    const BSDFAtWo at_wo(*bsdf.m, bsdf.wo_local, bsdf.mode);
    // A slot's record, both ends: 28 bytes may straddle two cache lines. For the slots in
    // range and, earlier, for the first ones of each bucket searched.
    const auto prefetch = [&](uint32_t slot) {
        const char* rec = reinterpret_cast<const char*>(&vertices_[slot]);
        __builtin_prefetch(rec);
        __builtin_prefetch(rec + sizeof(MergeVertex) - 1);
    };
    grid_.Query(
        hit.p, [&](uint32_t slot) -> const Vec3& { return slot_positions_[slot]; },
        [&](uint32_t slot) {
            const MergeVertex& v = vertices_[slot];
            if (v.length() > max_length) return;
            ++found;
            const Vec3& w = v.wo;
            const float cos_geo = std::fabs(Dot(bsdf.ng, w));
            if (!(cos_geo > 0)) return;
            const Vec3 wl = bsdf.frame.ToLocal(w);
            float cam_dir, cam_rev;
            const Color f = at_wo.Eval(wl, cam_dir, cam_rev);
            if (IsBlack(f)) return;
            const float cos_cam = std::fabs(wl.z);
            // The reverse pdf belongs to the light vertex's survival probability: it
            // would govern the light path's continuation.
            cam_dir *= bsdf.cont;
            cam_rev = cam_rev * bsdf.cont * inv_cont * v.cont;
            const double second = v.dVC_or_dVM();
            const mis::State light =
                use_vc_ ? mis::State{v.dVCM(), second, second * k.mis.vc_weight}
                        : mis::State{v.dVCM(), 0.0, second};
            const double mis = mis::WeightMerge(light, ps.mis, cam_dir, cam_rev, k.mis);
            // Irradiance on the geometric surface, seen through the shading normal.
            sum += f * v.beta() * float(mis * cos_cam / cos_geo);
        },
        prefetch, prefetch);
    merges += found;
    L += ps.beta * sum * float(k.vm_normalization);
}

// Merging's photon map: the vertices again, in the grid's slot order (a bucket's
// vertices contiguous), as their positions (what the grid's range test reads) and the
// rest of what merging reads (MergeVertex). offset: IndexLightPaths's.
void VertexCM::BuildPhotonMap(const std::vector<size_t>& offset, const Constants& k,
                              tbb::task_arena& arena) {
    const size_t n_chunks = chunks_.size();
    const size_t total = offset[n_chunks];
    constexpr size_t kBytes = sizeof(MergeVertex) + sizeof(Vec3);
    if (total * kBytes > MemoryAvailableBytes())
        throw std::runtime_error("the photon map of one iteration needs " +
                                 std::to_string((total * kBytes) >> 20) +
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
    slot_positions_.resize(total);
    arena.execute([&] {
        tbb::parallel_for(size_t(0), n_chunks, [&](size_t c) {
            const Chunk& ch = chunks_[c];
            for (size_t j = 0; j < ch.vertices.size(); ++j) {
                const LightVertex& v = ch.vertices[j];
                const uint32_t slot = slot_of_[offset[c] + j];
                vertices_[slot] =
                    MergeVertex::Of(v, cont_of_shape_[size_t(prims_.ShapeOf(v.prim))]);
                slot_positions_[slot] = v.p;
            }
        });
    });
}

}  // namespace lumenfarm
