#include "pyroclast/displacement_map.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace pyroclast {

namespace {

// Face k's major axis is k/2 (x, y, z), its sign + for even k; the other two axes follow.
constexpr int kAxisB[3] = {1, 2, 0};
constexpr int kAxisC[3] = {2, 0, 1};

// Texels whose noise is evaluated together (SIMD over texels).
constexpr size_t kBatch = 64;

// fbm at the directions of a side × side grid on each cube face, tangent coordinates
// (coord(i), coord(j)) on the face's other two axes: out[(face·side + j)·side + i], in parallel.
template <class Coord>
void tabulate_faces(const DisplacementMap::BatchFbm &fbm, int side, const Coord &coord, float *out) {
    tbb::parallel_for(tbb::blocked_range<int>(0, 6 * side), [&](const tbb::blocked_range<int> &rows) {
        float x[kBatch], y[kBatch], z[kBatch];
        for (int row = rows.begin(); row != rows.end(); ++row) {
            const int face = row / side, j = row % side, axis = face / 2;
            const float sign = face % 2 == 0 ? 1.0f : -1.0f;
            const float tc = coord(j);
            float *dst = out + size_t(row) * size_t(side);
            for (int i0 = 0; i0 < side; i0 += int(kBatch)) {
                const int count = std::min(int(kBatch), side - i0);
                // (sign, b, c) on the face's axes, normalised as V3f::normalized does it (|v| ≥ 1:
                // no tiny lengths), in loops the compiler vectorises.
                float *out_axis[3] = {x, y, z};
                float *va = out_axis[axis], *vb = out_axis[kAxisB[axis]], *vc = out_axis[kAxisC[axis]];
                for (int k = 0; k < count; ++k) {
                    va[k] = sign;
                    vb[k] = coord(i0 + k);
                    vc[k] = tc;
                }
                for (int k = 0; k < count; ++k) {
                    const float len = std::sqrt((x[k] * x[k] + y[k] * y[k]) + z[k] * z[k]);
                    x[k] /= len;
                    y[k] /= len;
                    z[k] /= len;
                }
                fbm(x, y, z, size_t(count), dst + i0);
            }
        }
    });
}

} // namespace

double finest_noise_frequency(const Puff &p) {
    double finest = 0, weight = 1, freq = p.frequency;
    for (int l = 1; l <= p.octaves; ++l, weight *= std::abs(p.amplitude), freq *= p.frequency)
        if (weight * kPerlinBound >= 0.1 * p.softness)
            finest = freq;
    return finest;
}

int DisplacementMap::resolution_for(const Puff &puff) {
    // Texel spacing at a face's centre is 2/n radians; one period of frequency F spans 1/F:
    // n = 16F puts 8 texels across it.
    return std::clamp(int(std::ceil(16 * finest_noise_frequency(puff))), 16, 1024);
}

DisplacementMap::DisplacementMap(const PermutationTable &perm, const FbmParams &params, int n)
    : DisplacementMap(
          [tables = FbmBatchTables(perm, params)](const float *x, const float *y, const float *z, size_t count,
                                                  float *out) { fbm_batch(tables, x, y, z, count, out); },
          n) {}

DisplacementMap::DisplacementMap(const BatchFbm &fbm, int n) : n_(n) {
    const int side = n + 2;
    std::vector<float> fbm_values(size_t(6) * size_t(side) * size_t(side));
    // Texel i (stored at i, with a border texel on each side) has its centre at −1 + (i − ½)·2/n.
    tabulate_faces(fbm, side, [n](int i) { return -1.0f + (float(i - 1) + 0.5f) * 2.0f / float(n); },
                   fbm_values.data());
    // 16-bit fixed point over the map's range: steps of (max − min)/65535, about 7e-5 for the
    // default puff, far below the bilinear error (2e-3), for half the memory the lookups read.
    const auto [lo, hi] = std::minmax_element(fbm_values.begin(), fbm_values.end());
    lo_ = *lo;
    scale_ = std::max(*hi - *lo, 1e-30f) / 65535.0f;
    texels_.resize(fbm_values.size() + 1); // + 1: lookups read texels two at a time
    tbb::parallel_for(tbb::blocked_range<size_t>(0, fbm_values.size(), 4096), [&](const tbb::blocked_range<size_t> &r) {
        for (size_t k = r.begin(); k != r.end(); ++k)
            // Rounded to nearest (halves up) as std::lround does for these non-negative values.
            texels_[k] = uint16_t(double((fbm_values[k] - lo_) / scale_) + 0.5);
    });
    // Block (bi, bj) of a face: the lookups whose lower corner lies in it read texels
    // bi·kBlock … bi·kBlock + kBlock (and the same in j).
    blocks_ = (side + kBlock - 1) / kBlock;
    block_max_.assign(size_t(6) * size_t(blocks_) * size_t(blocks_), 0.0f);
    tbb::parallel_for(0, 6 * blocks_, [&](int row) {
        const int face = row / blocks_, bj = row % blocks_;
        for (int bi = 0; bi < blocks_; ++bi) {
            float m = 0;
            for (int j = bj * kBlock; j <= std::min(bj * kBlock + kBlock, side - 1); ++j)
                for (int i = bi * kBlock; i <= std::min(bi * kBlock + kBlock, side - 1); ++i)
                    // The decoded value, as the lookups decode it.
                    m = std::max(m, std::abs(lo_ + float(texels_[(size_t(face) * size_t(side) + size_t(j)) * size_t(side) +
                                                                size_t(i)]) *
                                                       scale_));
            block_max_[(size_t(face) * size_t(blocks_) + size_t(bj)) * size_t(blocks_) + size_t(bi)] = m;
        }
    });
}

double fbm_lipschitz(const Puff &puff) {
    const double G = puff.evolve != 0 ? kPerlin4GradientBound : kPerlinGradientBound;
    double sum = 0, weight = 1, freq = puff.frequency;
    for (int l = 1; l <= puff.octaves; ++l, weight *= std::abs(puff.amplitude), freq *= puff.frequency)
        sum += weight * freq * G;
    return sum;
}

namespace {

// Which face and where on it, in tangent coordinates in [−1, 1], a direction points.
struct FacePoint {
    int face;
    float s, t;
};

FacePoint face_point(const V3f &u) {
    const int axis = major_axis(u);
    const float inv = 1.0f / std::abs(u[axis]);
    return {cube_face(u), u[kAxisB[axis]] * inv, u[kAxisC[axis]] * inv};
}

} // namespace

DisplacementBound::DisplacementBound(const DisplacementMap::BatchFbm &fbm, double lipschitz, int cells) : n_(cells) {
    constexpr int kSub = 4; // samples per cell side
    const int side = cells * kSub + 1;
    const double spacing = 2.0 / double(cells * kSub); // tangent units, ≥ the angle between samples
    // A direction of a cell is within spacing·√2/2 (an angle, hence a chord) of a sample.
    // (5% more: a direction within rounding of a border may fall in the neighbouring cell.)
    const float rise = float(1.05 * lipschitz * spacing * std::sqrt(0.5));
    std::vector<float> samples(size_t(6) * size_t(side) * size_t(side));
    tabulate_faces(fbm, side, [spacing](int i) { return float(-1.0 + double(i) * spacing); }, samples.data());
    for (float &v : samples)
        v = std::abs(v);
    cells_.assign(size_t(6) * size_t(cells) * size_t(cells), 0.0f);
    float largest = 0;
    for (int face = 0; face < 6; ++face)
        for (int cj = 0; cj < cells; ++cj)
            for (int ci = 0; ci < cells; ++ci) {
                float m = 0;
                for (int j = cj * kSub; j <= (cj + 1) * kSub; ++j)
                    for (int i = ci * kSub; i <= (ci + 1) * kSub; ++i)
                        m = std::max(m, samples[(size_t(face) * size_t(side) + size_t(j)) * size_t(side) + size_t(i)]);
                const float b = m + rise;
                cells_[(size_t(face) * size_t(cells) + size_t(cj)) * size_t(cells) + size_t(ci)] = b;
                largest = std::max(largest, b);
            }
    max_ = largest;
}

float DisplacementBound::bound(const V3f &u) const {
    if (n_ == 0)
        return std::numeric_limits<float>::infinity();
    const FacePoint f = face_point(u);
    // Cell ci covers s in [−1 + ci·2/n, −1 + (ci + 1)·2/n]; a direction on a border may take
    // either neighbour, both of which sampled that border.
    const int ci = std::clamp(int((f.s + 1.0f) * 0.5f * float(n_)), 0, n_ - 1);
    const int cj = std::clamp(int((f.t + 1.0f) * 0.5f * float(n_)), 0, n_ - 1);
    return cells_[(size_t(f.face) * size_t(n_) + size_t(cj)) * size_t(n_) + size_t(ci)];
}

float DisplacementMap::lookup(const V3f &u) const {
    const auto [face, sc, tc] = face_point(u); // sc, tc in [−1, 1]
    const int side = n_ + 2;
    // Texel centre i (stored at i + 1) sits at −1 + (i + ½)·2/n.
    const float fi = std::clamp((sc + 1.0f) * 0.5f * float(n_) + 0.5f, 0.0f, float(side - 1) - 1e-3f);
    const float fj = std::clamp((tc + 1.0f) * 0.5f * float(n_) + 0.5f, 0.0f, float(side - 1) - 1e-3f);
    const int i = int(fi), j = int(fj);
    const float wi = fi - float(i), wj = fj - float(j);
    const uint16_t *q = &texels_[(size_t(face) * size_t(side) + size_t(j)) * size_t(side) + size_t(i)];
    const float t00 = lo_ + float(q[0]) * scale_, t10 = lo_ + float(q[1]) * scale_;
    const float t01 = lo_ + float(q[side]) * scale_, t11 = lo_ + float(q[side + 1]) * scale_;
    const float top = t00 + wi * (t10 - t00);
    const float bottom = t01 + wi * (t11 - t01);
    // |·| after interpolating: |fBm| has a kink where fBm crosses zero, which bilinear
    // interpolation of |fBm| itself would round off by half a texel's change.
    return std::abs(top + wj * (bottom - top));
}

} // namespace pyroclast
