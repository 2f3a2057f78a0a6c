#include "pyroclast/puff.h"

#include "pyroclast/blackbody.h"
#include "pyroclast/scene.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace pyroclast {

namespace {

// The finest length over which ρ_puff changes, world units.
double finest_feature_of(const Puff &p) {
    // Where the boundary sits: d²/r² ≈ a (the noise pushes it out from there).
    const double d = p.radius * std::sqrt(std::max(p.thickness, 0.1));
    // f = |fBm| + a − d²/r² crosses the ramp of width `softness` over Δd = softness·r²/(2d).
    double feature = p.softness * p.radius * p.radius / (2 * d);
    // The finest octave that matters has frequency F on the unit sphere: a period of d/F
    // world units.
    if (const double F = finest_noise_frequency(p); F > 0)
        feature = std::min(feature, d / F);
    return feature;
}

} // namespace

void append_puff_sources(const Scene &scene, DensitySources &out) {
    for (const Puff &p : scene.puffs)
        out.push_back(std::make_unique<PuffDensity>(p, false));
}

PuffDensity::PuffDensity(const Puff &puff, bool bounds)
    : perm_(make_permutation(puff.seed)), fbm_{puff.amplitude, puff.frequency, puff.octaves}, puff_(puff),
      emits_(pyroclast::emits(puff)), evolving_(puff.evolve != 0), w_(static_cast<float>(puff.noise_w)), w_period_(puff.noise_period),
      batch_tables_(perm_, fbm_), map_resolution_(DisplacementMap::resolution_for(puff)),
      center_(puff.center), color_(float(puff.color.x), float(puff.color.y), float(puff.color.z)), bound_radius_(pyroclast::bounding_radius(puff)),
      radius_(puff.radius), max_density_(puff.density), finest_feature_(finest_feature_of(puff)),
      bound_radius2_(static_cast<float>(bound_radius_ * bound_radius_)),
      inv_r2_(static_cast<float>(1.0 / (puff.radius * puff.radius))), thickness_(static_cast<float>(puff.thickness)),
      density_(static_cast<float>(puff.density)), inv_softness_(static_cast<float>(1.0 / puff.softness)),
      core2_(static_cast<float>(puff.thickness - puff.softness)),
      full_margin_(static_cast<float>(puff.softness + kEmptyMargin)) {
    // What the octaves after ℓ can add to |fBm| at most: B·Σ_{j>ℓ} |A^j|, from the float weights
    // the sum uses, rounded up (the margins cover the sum's own rounding).
    const double B = evolving_ ? kPerlin4Bound : kPerlinBound;
    double rest = 0;
    for (int l = fbm_.octaves - 1; l >= 0; --l) {
        rest_[size_t(l)] = static_cast<float>(B * rest * (1 + 1e-6));
        rest += std::abs(double(batch_tables_.weights[size_t(l)]));
    }
    if (bounds)
        build_bound();
}

void PuffDensity::build_bound(const Cancel &cancel) {
    const Puff &puff = puff_;
    if (fbm_.octaves == 0 || bound_.built())
        return;
    // Polled at every batch of 64 directions: a 16-octave puff's tables take seconds.
    bound_ = DisplacementBound(
        [this, &cancel](const float *x, const float *y, const float *z, size_t n, float *out) {
            cancel.check();
            fbm_of_directions(x, y, z, n, out);
        },
        fbm_lipschitz(puff));
    // Outside r·sqrt(a + max bound + margin) every direction is provably empty.
    const double tight = puff.radius * std::sqrt(std::max(0.0, puff.thickness + double(bound_.max_bound()) + 2 * kEmptyMargin));
    if (tight < bound_radius_) {
        bound_radius_ = tight;
        bound_radius2_ = static_cast<float>(tight * tight);
    }
}

std::string PuffDensity::summary() const {
    char line[200];
    std::snprintf(line, sizeof line, "center [%g, %g, %g], radius %g, bounding radius %g", center_.x, center_.y,
                  center_.z, radius_, bound_radius_);
    return line;
}

Box PuffDensity::bounds() const {
    if (!(bound_radius_ > 0))
        return {V3d(1, 1, 1), V3d(0, 0, 0)};
    const V3d R(bound_radius_, bound_radius_, bound_radius_);
    return {center_ - R, center_ + R};
}

double PuffDensity::support_volume() const { return 4.0 / 3.0 * M_PI * radius_ * radius_ * radius_; }

void PuffDensity::set_up(double samples, const Cancel &cancel) {
    if (bound_pays_off(samples))
        build_bound(cancel);
}

void PuffDensity::add_sample_batch(const V3d *ws_p, size_t n, MediumSample *out) const {
    float rho[kMaxBatch], f[kMaxBatch];
    density_batch(ws_p, n, rho, puff_.blackbody ? f : nullptr);
    for (size_t i = 0; i < n; ++i)
        if (rho[i] > 0) {
            out[i].rho += rho[i];
            out[i].rho_c += rho[i] * color_;
        }
    if (!emits_)
        return;
    // Emission per unit density: e, plus I·B(T(x)) with T(x) = T_edge + (T_core − T_edge)·u^k,
    // u = clamp(f / max(a, softness), 0, 1): hot in the core, cooler at the edge.
    const Color e = to_color(puff_.emission);
    const double inv_depth = 1.0 / std::max(puff_.thickness, puff_.softness);
    for (size_t i = 0; i < n; ++i) {
        if (!(rho[i] > 0))
            continue;
        Color emitted = e;
        if (puff_.blackbody) {
            const double u = std::clamp(double(f[i]) * inv_depth, 0.0, 1.0);
            const double T = puff_.temperature_edge +
                             (puff_.temperature_core - puff_.temperature_edge) * std::pow(u, puff_.temperature_falloff);
            emitted += float(puff_.blackbody_intensity) * blackbody_lookup(T);
        }
        out[i].rho_e += rho[i] * emitted;
    }
}

void PuffDensity::add_density_batch(const V3d *ws_p, size_t n, float *rho) const {
    float one[kMaxBatch];
    density_batch(ws_p, n, one);
    for (size_t i = 0; i < n; ++i)
        if (one[i] > 0)
            rho[i] += one[i];
}

void PuffDensity::intersect(const Ray &ray, double t_min, double t_max, std::vector<Interval> &out) const {
    double t0, t1;
    if (!sphere_chord({center_, bound_radius_}, ray, t0, t1))
        return;
    t0 = std::max(t_min, t0);
    t1 = std::min(t_max, t1);
    if (t0 < t1)
        out.push_back({t0, t1});
}

void PuffDensity::build_cache_tables(double coarsening, const Cancel &cancel) {
    build_displacement_map(int(std::ceil(map_resolution_ / coarsening)), cancel);
}

CacheTablesCost PuffDensity::cache_tables_cost(double coarsening) const {
    if (fbm_.octaves == 0)
        return {};
    // 6 faces of (n + 2)² texels (a border for the bilinear reads), one fBm each, 16 bits each.
    const double n = std::max(16.0, std::ceil(map_resolution_ / coarsening));
    return {6 * (n + 2) * (n + 2), 6 * (n + 2) * (n + 2) * sizeof(uint16_t)};
}

void PuffDensity::add_cache_density(const PointBatch &p, float *rho) const {
    add_density_mapped(p.x, p.y, p.z, p.n, rho);
}

void PuffDensity::add_cache_density_along(const Ray &ray, int64_t k0, double ds, size_t n, float *rho) const {
    const V3d first = ray.origin + ((double(k0) + 0.5) * ds) * ray.dir;
    const double R = safe_radius(bounding_sphere()), half = 0.5 * double(n - 1) * ds;
    if (4 * R >= half) {
        add_density_mapped_along(first, ray.dir, ds, n, rho);
        return;
    }
    // A puff far smaller than the segment (a particle's) reads only the steps its sphere holds
    // (widened by the points' float rounding, about 10⁻⁷ world units): the others would add 0.
    const double rounding = 1e-6 * std::max({1.0, std::abs(first.x), std::abs(first.y), std::abs(first.z)});
    double t0, t1;
    if (!sphere_chord({center_, R + rounding}, {first, ray.dir}, t0, t1))
        return;
    const int64_t lo = std::max<int64_t>(0, int64_t(std::floor(t0 / ds)));
    const int64_t hi = std::min<int64_t>(int64_t(n) - 1, int64_t(std::ceil(t1 / ds)));
    if (lo <= hi)
        add_density_mapped_along(first + (double(lo) * ds) * ray.dir, ray.dir, ds, size_t(hi - lo + 1), rho + lo);
}

float PuffDensity::density(const V3d &ws_p) const {
    const V3d ls_p = ws_p - center_;
    return density_local(V3f(static_cast<float>(ls_p.x), static_cast<float>(ls_p.y), static_cast<float>(ls_p.z)));
}

void PuffDensity::density_batch(const V3d *ws_p, size_t n, float *rho) const { density_batch(ws_p, n, rho, nullptr); }

void PuffDensity::density_batch(const V3d *ws_p, size_t n, float *rho, float *f_out) const {
    // The scalar density_local, split in passes: classify every point and gather the
    // directions that may need noise, look up their bounds together, drop those the bound proves
    // empty, then one fbm_batch call, then finish those points. With f_out the core's points
    // need their noise too (for f), though their density is saturated without it.
    float nx[kMaxBatch], ny[kMaxBatch], nz[kMaxBatch], q[kMaxBatch], noise[kMaxBatch];
    uint8_t which[kMaxBatch];
    bool core[kMaxBatch];
    size_t m = 0;
    for (size_t i = 0; i < n; ++i) {
        const V3d d = ws_p[i] - center_;
        const V3f ls_p(static_cast<float>(d.x), static_cast<float>(d.y), static_cast<float>(d.z));
        const float d2 = ls_p.length2();
        rho[i] = 0.0f;
        if (!(d2 < bound_radius2_))
            continue;
        const float qi = d2 * inv_r2_;
        core[m] = qi <= core2_;
        if (core[m]) {
            rho[i] = density_;
            if (!f_out)
                continue;
        }
        const float dist = std::sqrt(d2);
        const V3f ns_p = dist > 0.0f ? ls_p / dist : V3f(0, 0, 1);
        nx[m] = ns_p.x;
        ny[m] = ns_p.y;
        nz[m] = ns_p.z;
        q[m] = qi;
        which[m] = uint8_t(i);
        ++m;
    }
    if (m == 0)
        return;
    // provably_empty, for all of them at once.
    float bound[kMaxBatch];
    bound_.bound_batch(nx, ny, nz, m, bound);
    // Moves point k of those still undecided to place `to` (to ≤ k).
    auto keep = [&](size_t k, size_t to) {
        nx[to] = nx[k];
        ny[to] = ny[k];
        nz[to] = nz[k];
        q[to] = q[k];
        which[to] = which[k];
        core[to] = core[k];
        noise[to] = noise[k];
    };
    std::fill(noise, noise + m, 0.0f);
    size_t kept = 0;
    for (size_t k = 0; k < m; ++k)
        if (q[k] < thickness_ + bound[k] + kEmptyMargin)
            keep(k, kept++);
    if (kept == 0)
        return;
    // fBm an octave at a time, the same sum in the same order: after each octave a point whose
    // remaining octaves cannot bring f into the ramp is done, ρ = 0 where f ≤ 0 whatever they
    // add, ρ = density where f ≥ softness (unless f itself is wanted), and only the others go
    // on. Most of a bounding sphere lies far outside the boundary, where the coarse octaves
    // already decide.
    for (int l = 0; l < fbm_.octaves && kept > 0; ++l) {
        if (evolving_)
            fbm4_octave_batch(batch_tables_, l, w_, w_period_, nx, ny, nz, kept, noise);
        else
            fbm_octave_batch(batch_tables_, l, nx, ny, nz, kept, noise);
        if (l + 1 == fbm_.octaves)
            break;
        const float rest = rest_[size_t(l)];
        size_t live = 0;
        for (size_t k = 0; k < kept; ++k) {
            const float s = std::abs(noise[k]);
            if (q[k] >= thickness_ + (s + rest) + kEmptyMargin)
                continue; // ρ stays 0
            if (!f_out && thickness_ + (s - rest) - q[k] >= full_margin_) {
                rho[which[k]] = density_;
                continue;
            }
            keep(k, live++);
        }
        kept = live;
    }
    for (size_t k = 0; k < kept; ++k) {
        const float f = std::abs(noise[k]) + thickness_ - q[k];
        if (f_out)
            f_out[which[k]] = f;
        if (!core[k]) // the core keeps its density_ exactly, as without f_out
            rho[which[k]] = density_ * std::clamp(f * inv_softness_, 0.0f, 1.0f);
    }
}

void PuffDensity::fbm_of_directions(const float *x, const float *y, const float *z, size_t n, float *out) const {
    if (!evolving_) {
        fbm_batch(batch_tables_, x, y, z, n, out);
        return;
    }
    fbm4_batch(batch_tables_, w_, w_period_, x, y, z, n, out);
}

void PuffDensity::build_displacement_map(int max_resolution, const Cancel &cancel) {
    if (fbm_.octaves > 0 && map_.resolution() == 0)
        map_ = DisplacementMap(
            [this, &cancel](const float *x, const float *y, const float *z, size_t n, float *out) {
                cancel.check();
                fbm_of_directions(x, y, z, n, out);
            },
            std::min(map_resolution_, std::max(16, max_resolution)));
}

void PuffDensity::add_density_mapped(const float *x, const float *y, const float *z, size_t n, float *rho) const {
    const MappedPuff p{float(center_.x), float(center_.y), float(center_.z), bound_radius2_, inv_r2_, core2_,
                       thickness_, density_, inv_softness_, fbm_.octaves > 0};
    map_.add_mapped_density(p, x, y, z, n, rho);
}

void PuffDensity::add_density_mapped_along(const V3d &ws_first, const V3d &dir, double ds, size_t n, float *rho) const {
    const MappedPuff p{0.0f, 0.0f, 0.0f, bound_radius2_, inv_r2_, core2_, thickness_, density_, inv_softness_,
                       fbm_.octaves > 0};
    const V3d l0 = ws_first - center_;
    const float ls_first[3] = {float(l0.x), float(l0.y), float(l0.z)};
    const float ls_dir[3] = {float(dir.x), float(dir.y), float(dir.z)};
    map_.add_mapped_density_along(p, ls_first, ls_dir, float(ds), n, rho);
}

float PuffDensity::density_local(const V3f &ls_p) const {
    const float d2 = ls_p.length2();
    if (!(d2 < bound_radius2_))
        return 0.0f;
    const float q = d2 * inv_r2_; // d²/r²
    // Inside r·sqrt(a − softness), f ≥ softness whatever |fBm| is: the ramp is saturated.
    if (q <= core2_)
        return density_;
    float noise = 0.0f;
    if (fbm_.octaves > 0) {
        const float d = std::sqrt(d2);
        // ns_p: the unit direction from the centre, so the displacement depends on it alone.
        const V3f ns_p = d > 0.0f ? ls_p / d : V3f(0, 0, 1);
        // Where the bound proves the density zero the noise is not needed.
        if (provably_empty(q, ns_p))
            return 0.0f;
        noise = std::abs(evolving_ ? fbm4<float>(perm_, fbm_, ns_p.x, ns_p.y, ns_p.z, w_, w_period_)
                                   : fbm<float>(perm_, fbm_, ns_p.x, ns_p.y, ns_p.z));
    }
    const float f = noise + thickness_ - q;
    return density_ * std::clamp(f * inv_softness_, 0.0f, 1.0f);
}

} // namespace pyroclast
