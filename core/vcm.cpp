#include "core/vcm.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <new>
#include <stdexcept>
#include <string>

#include "core/vcm_internal.h"
#include "util/memory.h"

namespace lumenfarm {

// ---------------------------------------------------------------------------------------

VertexCM::VertexCM(const RenderContext& ctx, Mode mode)
    : ctx_(ctx), mode_(mode), prims_(ctx.scene.shapes) {
    use_vc_ = mode == Mode::kBPT || mode == Mode::kVCM;
    use_vm_ = mode == Mode::kBPM || mode == Mode::kVCM;
    for (const Shape& sh : ctx.scene.shapes)
        cont_of_shape_.push_back(
            sh.material >= 0
                ? ContinuationProbability(ctx.scene.materials[size_t(sh.material)])
                : 0.0f);
    const Bounds3 b = ctx.accel.bounds();
    scene_radius_ = 0.5f * Length(b.Diagonal());
    // Pixels have area one on the plane at distance W / (2 tan_x) (square pixels).
    image_plane_dist_ = float(ctx.camera.width()) / (2 * ctx.camera.tan_x());
}

float VertexCM::RadiusOf(uint64_t iteration) const {
    const RenderSettings& st = ctx_.settings;
    const double r1 = double(st.radius) * scene_radius_;
    return float(r1 * std::pow(double(iteration + 1), 0.5 * (double(st.alpha) - 1)));
}

bool VertexCM::SampleScattering(const VertexBSDF& bsdf, float u_lobe, float u1, float u2,
                                float u_rr, TransportMode mode, const Constants& k,
                                PathState& st) const {
    const BSDFSample bs =
        bsdf_inline::SampleBSDF(*bsdf.m, bsdf.wo_local, u_lobe, u1, u2, mode);
    if (!bs.valid() || IsBlack(bs.weight)) return false;
    const Vec3 wi = bsdf.frame.ToWorld(bs.wi);
    const float cos_out = std::fabs(Dot(bsdf.ng, wi));  // geometric: for the MIS pdfs
    Color weight = bs.weight;
    if (mode == TransportMode::kImportance) {
        // The adjoint's shading-normal correction (the sample's weight has |wi.ns|).
        const float cos_sh = std::fabs(bs.wi.z);
        if (!(cos_sh > 0)) return false;
        weight *= bsdf.ThroughputCos(wi, cos_sh) / cos_sh;
    }
    double pdf_dir = bs.pdfW;
    // For a delta lobe the reverse pdf equals the forward one; otherwise evaluate it.
    double pdf_rev =
        bs.delta ? pdf_dir : bsdf_inline::PdfBSDF(*bsdf.m, bs.wi, bsdf.wo_local);
    // Russian roulette with the material's survival probability.
    if (u_rr >= bsdf.cont) return false;
    pdf_dir *= bsdf.cont;
    pdf_rev *= bsdf.cont;

    mis::AfterScatter(st.mis, cos_out, pdf_dir, pdf_rev, bs.delta, k.mis);
    if (!bs.delta) st.specular_path = false;
    st.beta *= weight / bsdf.cont;
    st.ray = SpawnRay(st.at, wi);
    return true;
}

void VertexCM::Splat(Chunk& chunk, int px, int py, const Color& c) const {
    switch (splat_mode_) {
        case SplatMode::kOrdered:
            chunk.bands[size_t(py / band_rows_)].push_back(
                {uint32_t(py * ctx_.camera.width() + px), c.x, c.y, c.z});
            return;
        case SplatMode::kAtomic: {
            if (!IsFinite(c)) return;
            double* p =
                &film_->sums()[3 * (size_t(py) * size_t(film_->width()) + size_t(px))];
            for (int i = 0; i < 3; ++i) std::atomic_ref<double>(p[i]).fetch_add(c[i]);
            return;
        }
        case SplatMode::kSpinLock:
            if (!IsFinite(c)) return;
            while (film_lock_.test_and_set(std::memory_order_acquire)) {
            }
            film_->Add(px, py, c);
            film_lock_.clear(std::memory_order_release);
            return;
    }
}

// ---------------------------------------------------------------------------------------
// One iteration: light pass, photon map, splats, camera pass
// ---------------------------------------------------------------------------------------

VertexCM::Constants VertexCM::MakeConstants(uint64_t iteration) const {
    const int W = ctx_.camera.width(), H = ctx_.camera.height();
    Constants k;
    k.iteration = iteration;
    k.light_paths = double(W) * H;
    k.radius = RadiusOf(iteration);
    k.radius2 = k.radius * k.radius;
    const double eta_vcm = 3.14159265358979323846 * double(k.radius2) * k.light_paths;
    k.mis.light_paths = k.light_paths;
    k.mis.vm_weight = use_vm_ ? eta_vcm : 0.0;
    k.mis.vc_weight = use_vc_ ? 1.0 / eta_vcm : 0.0;
    k.vm_normalization = 1.0 / eta_vcm;
    k.bands = (H + band_rows_ - 1) / band_rows_;
    return k;
}

// Refuses an iteration that would not fit, judged by the last one's size (merging keeps
// a second copy in slot order).
void VertexCM::CheckLightVertexMemory() const {
    const uint64_t expected =
        last_vertex_count_ *
        (sizeof(LightVertex) + (use_vm_ ? sizeof(MergeVertex) + sizeof(Vec3) : 0)) * 2;
    const uint64_t available = MemoryAvailableBytes();
    if (expected > available)
        throw std::runtime_error(
            "the light vertices of one iteration need about " +
            std::to_string(expected >> 20) + " MiB but only " +
            std::to_string(available >> 20) +
            " MiB are available: lower the resolution or --max-depth");
}

// Each chunk's first vertex in the path order of all light vertices (the last entry is
// the total).
std::vector<size_t> VertexCM::IndexLightPaths() {
    const size_t n_chunks = chunks_.size();
    std::vector<size_t> offset(n_chunks + 1, 0);
    uint64_t rays = 0;
    for (size_t c = 0; c < n_chunks; ++c) {
        offset[c + 1] = offset[c] + chunks_[c].vertices.size();
        rays += chunks_[c].rays;
    }
    const size_t total = offset[n_chunks];
    if (total >= std::numeric_limits<uint32_t>::max())
        throw std::runtime_error("more than 2^32 light vertices in one iteration");
    stats_.rays += rays;
    stats_.light_vertices += total;
    last_vertex_count_ = total;
    return offset;
}

// The light vertices as stored (merging: both copies and the grid; the grid's build
// scratch and the slot indices are reported apart).
void VertexCM::RecordPhotonMapBytes() {
    const uint64_t bytes =
        last_vertex_count_ * sizeof(LightVertex) +
        (use_vm_ ? vertices_.size() * (sizeof(MergeVertex) + sizeof(Vec3)) + grid_.bytes()
                 : 0);
    stats_.photon_map_scratch_bytes = use_vm_ ? grid_.scratch_bytes() +
                                                    positions_.capacity() * sizeof(Vec3) +
                                                    slot_of_.capacity() * sizeof(uint32_t)
                                              : 0;
    uint64_t prev = stats_.photon_map_bytes.load();
    while (bytes > prev && !stats_.photon_map_bytes.compare_exchange_weak(prev, bytes)) {
    }
}

// Light tracing's splats, band by band (in parallel), each band in chunk order
// (deterministic). Returns how many were not finite (and left out).
uint64_t VertexCM::AddSplats(Film& film, const Constants& k,
                             tbb::task_arena& arena) const {
    const uint32_t W = uint32_t(ctx_.camera.width());
    std::atomic<uint64_t> invalid{0};
    arena.execute([&] {
        tbb::parallel_for(0, k.bands, [&](int b) {
            uint64_t bad = 0;
            for (const Chunk& ch : chunks_)
                for (const SplatRecord& sp : ch.bands[size_t(b)]) {
                    const Color c(sp.r, sp.g, sp.b);
                    if (!IsFinite(c)) {
                        ++bad;
                        continue;
                    }
                    film.Add(int(sp.pixel % W), int(sp.pixel / W), c);
                }
            if (bad) invalid += bad;
        });
    });
    return invalid.load();
}

void VertexCM::RunIteration(uint64_t iteration, Film& film, tbb::task_arena& arena) {
    using Clock = std::chrono::steady_clock;
    const Constants k = MakeConstants(iteration);
    CheckLightVertexMemory();
    film_ = &film;
    try {
        const auto t_light = Clock::now();
        TraceLightPaths(iteration, k, arena);
        const std::vector<size_t> offset = IndexLightPaths();
        stats_.light_pass_ns += uint64_t(
            std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t_light)
                .count());

        const auto t_grid = Clock::now();
        if (use_vm_) BuildPhotonMap(offset, k, arena);
        if (use_vm_)
            stats_.grid_build_ns +=
                uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(
                             Clock::now() - t_grid)
                             .count());
        RecordPhotonMapBytes();
    } catch (const std::bad_alloc&) {
        throw std::runtime_error(
            "out of memory storing the light vertices of iteration " +
            std::to_string(iteration) + ": lower the resolution or --max-depth");
    }
    uint64_t invalid = AddSplats(film, k, arena);
    invalid += TraceCameraPaths(iteration, film, k, arena);
    if (invalid) stats_.invalid_samples += invalid;
    film.AddIterations(1);
}

}  // namespace lumenfarm
