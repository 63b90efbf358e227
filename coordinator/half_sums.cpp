#include "coordinator/half_sums.h"

#include <cassert>
#include <cmath>
#include <cstring>

namespace lumenfarm {

namespace {
double ToDouble(Int128 x) {
    return std::ldexp(static_cast<double>(x), -FixedFilm::kFractionBits);
}
}  // namespace

std::optional<ErrorEstimate> EstimateFromHalves(const FixedFilm& a, const FixedFilm& b) {
    if (!HalvesEstimable(a.iterations(), b.iterations()) || a.values() != b.values())
        return std::nullopt;
    const std::vector<Int128>& sa = a.sums();
    const std::vector<Int128>& sb = b.sums();
    HalfSumEstimator est(a.iterations(), b.iterations());
    for (size_t i = 0; i < sa.size(); ++i) est.Add(ToDouble(sa[i]), ToDouble(sb[i]));
    return est.Finish();
}

Film FilmOfHalves(const FixedFilm& a, const FixedFilm& b) {
    assert(a.values() == b.values());
    Film film(a.width(), a.height());
    const std::vector<Int128>& sa = a.sums();
    const std::vector<Int128>& sb = b.sums();
    std::vector<double>& s = film.sums();
    for (size_t i = 0; i < sa.size(); ++i) s[i] = ToDouble(sa[i] + sb[i]);
    film.set_iterations(a.iterations() + b.iterations());
    return film;
}

std::string DenseOfHalves(const FixedFilm& a, const FixedFilm& b) {
    assert(a.values() == b.values());
    const std::vector<Int128>& sa = a.sums();
    const std::vector<Int128>& sb = b.sums();
    std::string out(sa.size() * sizeof(Int128), '\0');
    for (size_t i = 0; i < sa.size(); ++i) {
        const Int128 t = sa[i] + sb[i];
        std::memcpy(out.data() + i * sizeof(Int128), &t, sizeof(t));
    }
    return out;
}

}  // namespace lumenfarm
