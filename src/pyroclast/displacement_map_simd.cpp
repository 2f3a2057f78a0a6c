// The displacement map's kernels on the widest SIMD unit (Google Highway, run-time dispatch):
// DisplacementMap::lookup and DisplacementBound::bound over many directions at once, every lane
// doing exactly the operations of the scalar code in displacement_map.cpp, in the same order,
// and a puff's density read through its map. No fused multiply-add, so every target gives the
// same bits.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "pyroclast/displacement_map_simd.cpp"
#ifndef HWY_COMPILE_ALL_ATTAINABLE
#define HWY_COMPILE_ALL_ATTAINABLE
#endif
#include <hwy/foreach_target.h> // IWYU pragma: keep
#include <hwy/highway.h>

#include "pyroclast/displacement_map.h"
#include "pyroclast/simd-inl.h"

#include <algorithm>
#include <limits>

HWY_BEFORE_NAMESPACE();
namespace pyroclast {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// A displacement map's texels as the kernels read them (DisplacementMap's fixed point).
struct MapTexels {
    const uint16_t *texels;
    int n;
    float lo, scale;
    const float *block_max; // DisplacementMap's block maxima, blocks per side
    int blocks;
};

// The cube face a direction points to and its tangent coordinates (s, t) on it, as the scalar
// face_point finds them: the major axis is x where |x| ≥ |y| and |x| ≥ |z|, else y where
// |y| ≥ |z|, else z; the face's other two axes follow (x: y, z; y: z, x; z: x, y).
template <class DF, class VF, class VI>
HWY_INLINE void FacePoint(DF df, VF x, VF y, VF z, VI &face, VF &sc, VF &tc) {
    const hn::RebindToSigned<DF> di;
    const VF ax = hn::Abs(x), ay = hn::Abs(y), az = hn::Abs(z);
    const auto is_x = hn::And(hn::Ge(ax, ay), hn::Ge(ax, az));
    const auto is_y = hn::AndNot(is_x, hn::Ge(ay, az));
    const VF major = hn::IfThenElse(is_x, x, hn::IfThenElse(is_y, y, z));
    const VF b = hn::IfThenElse(is_x, y, hn::IfThenElse(is_y, z, x));
    const VF c = hn::IfThenElse(is_x, z, hn::IfThenElse(is_y, x, y));
    const auto axis = hn::IfThenElse(hn::RebindMask(di, is_x), hn::Zero(di),
                                     hn::IfThenElse(hn::RebindMask(di, is_y), hn::Set(di, 1), hn::Set(di, 2)));
    const auto negative = hn::RebindMask(di, hn::Lt(major, hn::Zero(df)));
    face = hn::Add(hn::Add(axis, axis), hn::IfThenElseZero(negative, hn::Set(di, 1)));
    const VF inv = hn::Div(hn::Set(df, 1.0f), hn::Abs(major));
    sc = hn::Mul(b, inv);
    tc = hn::Mul(c, inv);
}

// Where a direction falls on the map: its face and its texel coordinates (fi, fj), clamped as
// the scalar lookup clamps them.
template <class DF, class VF, class VI>
HWY_INLINE void MapCoords(DF df, const MapTexels &map, VF x, VF y, VF z, VI &face, VF &fi, VF &fj) {
    VF sc, tc;
    FacePoint(df, x, y, z, face, sc, tc);
    const int side = map.n + 2;
    const VF one = hn::Set(df, 1.0f), half = hn::Set(df, 0.5f), fn = hn::Set(df, float(map.n));
    const VF lo = hn::Zero(df), hi = hn::Set(df, float(side - 1) - 1e-3f);
    fi = hn::Min(hn::Max(hn::Add(hn::Mul(hn::Mul(hn::Add(sc, one), half), fn), half), lo), hi);
    fj = hn::Min(hn::Max(hn::Add(hn::Mul(hn::Mul(hn::Add(tc, one), half), fn), half), lo), hi);
}

// |fBm| bilinear at the map coordinates MapCoords found.
template <class DF, class VF, class VI>
HWY_INLINE VF Fetch(DF df, const MapTexels &map, VI face, VF fi, VF fj) {
    const hn::RebindToSigned<DF> di;
    const int side = map.n + 2;
    const auto i = hn::ConvertTo(di, fi), j = hn::ConvertTo(di, fj);
    const VF wi = hn::Sub(fi, hn::ConvertTo(df, i)), wj = hn::Sub(fj, hn::ConvertTo(df, j));
    const auto vside = hn::Set(di, side);
    const auto base = hn::Add(hn::Mul(hn::Add(hn::Mul(face, vside), j), vside), i);
    // Texels i and i + 1 of a row in one 32-bit word (little-endian: i in the low half).
    const hn::RebindToUnsigned<DF> du;
    const int32_t *words = reinterpret_cast<const int32_t *>(map.texels);
    const auto row0 = hn::BitCast(du, hn::GatherOffset(di, words, hn::Add(base, base)));
    const auto row1 = hn::BitCast(du, hn::GatherOffset(di, words, hn::Add(hn::Add(base, vside), hn::Add(base, vside))));
    const auto low = hn::Set(du, 0xFFFFu);
    const VF vlo = hn::Set(df, map.lo), vscale = hn::Set(df, map.scale);
    auto decode = [&](auto q) { return hn::Add(vlo, hn::Mul(hn::ConvertTo(df, hn::BitCast(di, q)), vscale)); };
    const VF t00 = decode(hn::And(row0, low)), t10 = decode(hn::ShiftRight<16>(row0));
    const VF t01 = decode(hn::And(row1, low)), t11 = decode(hn::ShiftRight<16>(row1));
    const VF top = hn::Add(t00, hn::Mul(wi, hn::Sub(t10, t00)));
    const VF bottom = hn::Add(t01, hn::Mul(wi, hn::Sub(t11, t01)));
    return hn::Abs(hn::Add(top, hn::Mul(wj, hn::Sub(bottom, top))));
}

template <class DF, class VF>
HWY_INLINE VF Lookup(DF df, const MapTexels &map, VF x, VF y, VF z) {
    const hn::RebindToSigned<DF> di;
    hn::Vec<decltype(di)> face;
    VF fi, fj;
    MapCoords(df, map, x, y, z, face, fi, fj);
    return Fetch(df, map, face, fi, fj);
}

template <class DF, class VF>
HWY_INLINE VF Bound(DF df, const float *HWY_RESTRICT cells, int n, VF x, VF y, VF z) {
    const hn::RebindToSigned<DF> di;
    hn::Vec<decltype(di)> face;
    VF sc, tc;
    FacePoint(df, x, y, z, face, sc, tc);
    const VF one = hn::Set(df, 1.0f), half = hn::Set(df, 0.5f), fn = hn::Set(df, float(n));
    const auto zero = hn::Zero(di), last = hn::Set(di, n - 1);
    const auto ci = hn::Min(hn::Max(hn::ConvertTo(di, hn::Mul(hn::Mul(hn::Add(sc, one), half), fn)), zero), last);
    const auto cj = hn::Min(hn::Max(hn::ConvertTo(di, hn::Mul(hn::Mul(hn::Add(tc, one), half), fn)), zero), last);
    const auto vn = hn::Set(di, n);
    return hn::GatherIndex(df, cells, hn::Add(hn::Mul(hn::Add(hn::Mul(face, vn), cj), vn), ci));
}

// The puff's density at puff-local points (lx, ly, lz) with |fBm| read from its map, as
// DisplacementMap::add_mapped_density documents it.
template <class DF, class VF>
HWY_INLINE VF MappedDensityLocal(DF df, const MappedPuff &p, const MapTexels &map, VF lx, VF ly, VF lz) {
    const hn::RebindToSigned<DF> di;
    const auto zero = hn::Zero(df), one = hn::Set(df, 1.0f);
    const auto d2 = hn::Add(hn::Add(hn::Mul(lx, lx), hn::Mul(ly, ly)), hn::Mul(lz, lz));
    const auto q = hn::Mul(d2, hn::Set(df, p.inv_r2));
    // At the centre the direction is +z, as everywhere in the puff.
    const auto centre = hn::Le(d2, zero);
    auto noise = zero;
    if (p.has_noise) {
        hn::Vec<decltype(di)> face;
        hn::Vec<decltype(df)> fi, fj;
        MapCoords(df, map, hn::IfThenElse(centre, zero, lx), hn::IfThenElse(centre, zero, ly),
                  hn::IfThenElse(centre, one, lz), face, fi, fj);
        // Where no lookup can reach a + q with its block's largest |fBm| (with a margin far
        // above float rounding), every lane's f is ≤ 0: ρ is exactly 0, without the texels.
        static_assert(DisplacementMap::kBlock == 8, "blocks of 2³ texels: a shift finds them");
        const auto vblocks = hn::Set(di, map.blocks);
        const auto bi = hn::ShiftRight<3>(hn::ConvertTo(di, fi)), bj = hn::ShiftRight<3>(hn::ConvertTo(di, fj));
        const auto top =
            hn::GatherIndex(df, map.block_max, hn::Add(hn::Mul(hn::Add(hn::Mul(face, vblocks), bj), vblocks), bi));
        const auto reach = hn::Add(hn::Mul(hn::Add(top, hn::Set(df, p.thickness)), hn::Set(df, 1.0f + 1e-5f)),
                                 hn::Set(df, 1e-6f));
        if (hn::AllTrue(df, hn::Ge(q, reach)))
            return zero;
        noise = Fetch(df, map, face, fi, fj);
    }
    const auto f = hn::Mul(hn::Sub(hn::Add(noise, hn::Set(df, p.thickness)), q), hn::Set(df, p.inv_softness));
    auto r = hn::Mul(hn::Set(df, p.density), hn::Min(hn::Max(f, zero), one));
    r = hn::IfThenElse(hn::Le(q, hn::Set(df, p.core2)), hn::Set(df, p.density), r);
    return hn::IfThenElseZero(hn::Lt(d2, hn::Set(df, p.bound_r2)), r);
}

// rho[k] += the puff's density at (x, y, z)[k] (world space), for k < count.
void MappedDensityBatch(const MappedPuff &p, const uint16_t *HWY_RESTRICT texels, int n, float lo, float scale,
                        const float *HWY_RESTRICT block_max, int blocks, const float *HWY_RESTRICT xs,
                        const float *HWY_RESTRICT ys, const float *HWY_RESTRICT zs, size_t count,
                        float *HWY_RESTRICT rho) {
    const hn::ScalableTag<float> df;
    const MapTexels map{texels, n, lo, scale, block_max, blocks};
    const auto cx = hn::Set(df, p.cx), cy = hn::Set(df, p.cy), cz = hn::Set(df, p.cz);
    auto density = [&](auto x, auto y, auto z) {
        return MappedDensityLocal(df, p, map, hn::Sub(x, cx), hn::Sub(y, cy), hn::Sub(z, cz));
    };
    // Added in: ρ sums over puffs.
    ForEachVector<true>(df, xs, ys, zs, count, rho, density);
}

// rho[k] += the puff's density at the puff-local point l0 + (k·ds)·dir, for k < count: the
// points of a ray found in the lanes (k·ds in float, no fused multiply-add).
void MappedDensityAlongBatch(const MappedPuff &p, const uint16_t *HWY_RESTRICT texels, int n, float lo, float scale,
                             const float *HWY_RESTRICT block_max, int blocks, const float *HWY_RESTRICT l0,
                             const float *HWY_RESTRICT dir, float ds, size_t count, float *HWY_RESTRICT rho) {
    const hn::ScalableTag<float> df;
    const MapTexels map{texels, n, lo, scale, block_max, blocks};
    const size_t N = hn::Lanes(df);
    const auto iota = hn::Iota(df, 0.0f), vds = hn::Set(df, ds);
    const auto ox = hn::Set(df, l0[0]), oy = hn::Set(df, l0[1]), oz = hn::Set(df, l0[2]);
    const auto dx = hn::Set(df, dir[0]), dy = hn::Set(df, dir[1]), dz = hn::Set(df, dir[2]);
    for (size_t i = 0; i < count; i += N) {
        const auto s = hn::Mul(hn::Add(iota, hn::Set(df, float(i))), vds);
        const auto r = MappedDensityLocal(df, p, map, hn::Add(ox, hn::Mul(s, dx)), hn::Add(oy, hn::Mul(s, dy)),
                                          hn::Add(oz, hn::Mul(s, dz)));
        if (i + N <= count) {
            hn::StoreU(hn::Add(hn::LoadU(df, rho + i), r), df, rho + i);
        } else {
            HWY_ALIGN float tail[HWY_MAX_BYTES / sizeof(float)];
            hn::Store(r, df, tail);
            for (size_t k = 0; i + k < count; ++k)
                rho[i + k] += tail[k];
        }
    }
}

void LookupBatch(const uint16_t *HWY_RESTRICT texels, int n, float lo, float scale, const float *HWY_RESTRICT xs,
                 const float *HWY_RESTRICT ys, const float *HWY_RESTRICT zs, size_t count, float *HWY_RESTRICT out) {
    const hn::ScalableTag<float> df;
    const MapTexels map{texels, n, lo, scale, nullptr, 0};
    ForEachVector(df, xs, ys, zs, count, out, [&](auto x, auto y, auto z) { return Lookup(df, map, x, y, z); });
}

void BoundBatch(const float *HWY_RESTRICT cells, int n, const float *HWY_RESTRICT xs, const float *HWY_RESTRICT ys,
                const float *HWY_RESTRICT zs, size_t count, float *HWY_RESTRICT out) {
    const hn::ScalableTag<float> df;
    ForEachVector(df, xs, ys, zs, count, out, [&](auto x, auto y, auto z) { return Bound(df, cells, n, x, y, z); });
}

} // namespace HWY_NAMESPACE
} // namespace pyroclast
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pyroclast {

HWY_EXPORT(LookupBatch);
HWY_EXPORT(BoundBatch);
HWY_EXPORT(MappedDensityBatch);
HWY_EXPORT(MappedDensityAlongBatch);

void DisplacementMap::lookup_batch(const float *x, const float *y, const float *z, size_t count, float *out) const {
    HWY_DYNAMIC_DISPATCH(LookupBatch)(texels_.data(), n_, lo_, scale_, x, y, z, count, out);
}

void DisplacementMap::add_mapped_density(const MappedPuff &puff, const float *x, const float *y, const float *z,
                                         size_t count, float *rho) const {
    HWY_DYNAMIC_DISPATCH(MappedDensityBatch)(puff, texels_.data(), n_, lo_, scale_, block_max_.data(), blocks_, x, y, z,
                                             count, rho);
}

void DisplacementMap::add_mapped_density_along(const MappedPuff &puff, const float l0[3], const float dir[3], float ds,
                                               size_t count, float *rho) const {
    HWY_DYNAMIC_DISPATCH(MappedDensityAlongBatch)(puff, texels_.data(), n_, lo_, scale_, block_max_.data(), blocks_, l0,
                                                  dir, ds, count, rho);
}

void DisplacementBound::bound_batch(const float *x, const float *y, const float *z, size_t count, float *out) const {
    if (n_ == 0) {
        std::fill(out, out + count, std::numeric_limits<float>::infinity());
        return;
    }
    HWY_DYNAMIC_DISPATCH(BoundBatch)(cells_.data(), n_, x, y, z, count, out);
}

} // namespace pyroclast
#endif
