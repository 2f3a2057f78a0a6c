#include "pyroclast/raymarcher.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

namespace pyroclast {

namespace {

// Scratch space for a ray's intervals, reused so that marching allocates nothing per ray.
std::vector<Interval> &interval_scratch(int which) {
    thread_local std::vector<Interval> scratch[2];
    scratch[which].clear();
    return scratch[which];
}

const double kMaxOpticalDepth = -std::log(kMinTransmittance);

// Σ rho[j], j < n, in four independent sums (a chain of n additions would be a hop's longest
// wait), the same floats for the same batch.
double sum_of(const float *rho, size_t n) {
    double part[4] = {0, 0, 0, 0};
    for (size_t j = 0; j < n; ++j)
        part[j % 4] += double(rho[j]);
    return (part[0] + part[1]) + (part[2] + part[3]);
}

// Samples whose densities are evaluated together. A camera ray usually ends within a few dozen
// samples of entering a puff, so a long batch wastes samples past its end, a short one SIMD
// lanes and knots (in_scatter_batch starts them anew per batch): 32 ran the lit demo 1.5%
// faster than 16 and 20% faster than 8 (three interleaved runs each).
constexpr size_t kCameraBatch = 32;
constexpr size_t kShadowBatch = 32;

// The first stretch of an exact shadow ray searched for its sources, in steps at least (then
// doubling).
constexpr int64_t kShadowSegmentSteps = 8;

// How far past a bounding sphere's surface a shadow ray's point moves to be inside it, world
// units: far above the rounding of the intersection, far below any puff's detail (ρ is zero at
// the bounding sphere).
constexpr double kSphereNudge = 1e-6;

// Shadow samples that marching every shadow ray towards each light would take, the camera
// samples with density (returned in camera_samples), how many puffs a sample lies in on
// average (overlap) and per light the largest V at the points it measured (peak_V: what the
// camera sees of a falloff or a cone), estimated from the bounding spheres on a
// grid of at most 48×27 camera rays: a ray's samples up to estimated_opaque_length (as
// plan_light_cache caps its rays), each sample's
// shadow ray measured at four points along them.
std::vector<double> exact_shadow_samples(const Scene &scene, const Medium &medium,
                                         const std::vector<std::unique_ptr<LightSource>> &lights,
                                         double &camera_samples, double &overlap, std::vector<double> &peak_V) {
    const int W = scene.image.width, H = scene.image.height;
    const Camera camera(scene.camera, W, H);
    const int nx = std::min(W, 48), ny = std::min(H, 27);
    const double rays_per_probe = double(W) * H * scene.image.samples / (double(nx) * ny);
    const double cap = estimated_opaque_length(medium, scene.march.kappa);
    // The probes in parallel (each one's searches go through thousands of spheres in a
    // particle system), their sums taken in order after, so that the estimate is the same
    // whatever the threads.
    const size_t L = lights.size(), probes = size_t(nx) * size_t(ny);
    struct Probe {
        double n = 0, chords = 0, length = 0; // camera samples; Σ chords and length in sources
    };
    std::vector<Probe> probe(probes);
    std::vector<double> shadow_samples(probes * L, 0.0), probe_V(probes * L, 0.0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, probes), [&](const tbb::blocked_range<size_t> &r) {
        std::vector<Interval> intervals;
        for (size_t p = r.begin(); p != r.end(); ++p) {
            const int i = int(p % size_t(nx)), j = int(p / size_t(nx));
            const Ray ray = camera.ray((i + 0.5) * W / nx, (j + 0.5) * H / ny);
            intervals.clear();
            medium.intersect(ray, 0.0, std::numeric_limits<double>::infinity(), intervals);
            double length = intervals_length(intervals);
            if (length <= 0)
                continue;
            probe[p].chords = medium.source_chords(ray, 0.0, std::numeric_limits<double>::infinity());
            probe[p].length = length;
            length = std::min(length, cap);
            const double n = length / scene.march.step * rays_per_probe;
            probe[p].n = n;
            // Four points a quarter of the capped length apart, through the intervals.
            for (int q = 0; q < 4; ++q) {
                const V3d ws_x = ray.origin + t_at_length(intervals, (q + 0.5) * 0.25 * length) * ray.dir;
                for (size_t l = 0; l < L; ++l) {
                    const LightArrival a = lights[l]->at(ws_x);
                    probe_V[p * L + l] = std::max(probe_V[p * L + l], a.V);
                    if (a.D <= 0 || a.V <= 0)
                        continue;
                    const double ls = medium.length_within({ws_x, a.omega}, 0.0, a.D, cap);
                    shadow_samples[p * L + l] += 0.25 * n * (ls / scene.march.shadow_step + 1);
                }
            }
        }
    });
    std::vector<double> out(L, 0.0);
    peak_V.assign(L, 0.0);
    camera_samples = 0;
    double chords = 0, lengths = 0; // Σ puffs' chords and Σ lengths in puffs, of the probes
    for (size_t p = 0; p < probes; ++p) {
        camera_samples += probe[p].n;
        chords += probe[p].chords;
        lengths += probe[p].length;
        for (size_t l = 0; l < L; ++l) {
            out[l] += shadow_samples[p * L + l];
            peak_V[l] = std::max(peak_V[l], probe_V[p * L + l]);
        }
    }
    overlap = lengths > 0 ? std::max(1.0, chords / lengths) : 1.0;
    return out;
}

// The spacing of pixels at unit distance from the camera, world units (the vertical field of
// view over the image's height).
double pixel_at_unit_depth(const Scene &scene) {
    return 2 * std::tan(scene.camera.fov * M_PI / 360) / scene.image.height;
}

// The camera samples a source takes (for its set-up, DensitySource::set_up): about its bounding
// sphere's area on screen in pixels times its rays per pixel times the mean chord 4R/3 of the
// sphere in steps. A source the camera is near or inside counts as large; one wholly outside
// the view as taking none.
Medium::SampleEstimate camera_samples_of(const Scene &scene) {
    const Camera camera(scene.camera, scene.image.width, scene.image.height);
    const double W = scene.image.width, H = scene.image.height, pixel = pixel_at_unit_depth(scene);
    const double rays = scene.image.samples, step = scene.march.step;
    return [=](const Sphere &s) {
        const double R = s.radius;
        const double z = (s.center - camera.position()).dot(camera.forward());
        double x, y;
        if (!(z > 2 * R && camera.project(s.center, x, y)))
            return std::numeric_limits<double>::infinity();
        const double r_px = R / (z * pixel);
        const bool off_screen = x + r_px < 0 || x - r_px > W || y + r_px < 0 || y - r_px > H;
        const double area = std::min(M_PI * r_px * r_px, W * H);
        return off_screen ? 0.0 : area * rays * (4.0 / 3.0) * R / step;
    };
}

} // namespace

ScatterFootprint scattering_footprint(const Scene &scene, const Medium &medium) {
    ScatterFootprint f;
    double nearest = std::numeric_limits<double>::infinity();
    for (const Sphere &s : medium.spheres())
        nearest = std::min(nearest, (s.center - scene.camera.position).length() - s.radius);
    // A camera inside the medium sees its nearest parts at every scale: no bound from it.
    if (std::isfinite(nearest))
        f.pixel = std::max(0.0, nearest) * pixel_at_unit_depth(scene) / std::sqrt(double(scene.image.samples));
    if (const double rho_max = medium.max_density(); rho_max > 0)
        f.free_path = 1 / (scene.march.kappa * rho_max);
    return f;
}

RayMarcher::RayMarcher(const Scene &scene, const Cancel &cancel)
    : cancel_(cancel), medium_(scene, camera_samples_of(scene), cancel), bound_(enclosing_sphere(medium_.spheres())),
      step_(scene.march.step), shadow_step_(scene.march.shadow_step),
      kappa_(scene.march.kappa), inv_kappa_(1.0 / scene.march.kappa), lit_(scene.march.lighting == Lighting::Lit) {
    // A black light adds nothing: leaving it out changes no pixel and saves its shadow rays.
    std::vector<LightPlace> places;
    std::vector<double> peak_V; // per light, the largest V the camera's points see (set with the plan)
    for (const Light &light : scene.lights)
        if (std::unique_ptr<LightSource> source = make_light(light)) {
            places.push_back(source->place());
            lights_.push_back(std::move(source));
        }
    tail_ = lit_ && scene.march.shadows == Shadows::Cached;
    if (lit_ && scene.march.shadows == Shadows::Cached && !lights_.empty()) {
        // The cache's layout per light and its spacing per puff follow what the camera sees;
        // a light whose cache would cost more than marching its shadow rays is marched.
        // Camera rays lie a pixel over k apart with k×k rays per pixel.
        const CameraFootprint footprint{scene.camera.position,
                                        pixel_at_unit_depth(scene) / std::sqrt(double(scene.image.samples))};
        double camera_samples = 0, overlap = 1;
        const std::vector<double> exact =
            exact_shadow_samples(scene, medium_, lights_, camera_samples, overlap, peak_V);
        plan_ = plan_light_cache(medium_, places, shadow_step_, kappa_, footprint, exact, camera_samples, overlap,
                                 light_cache_memory_budget(scene));
        if (std::any_of(plan_.layout.begin(), plan_.layout.end(), [](CacheLayout l) { return l != CacheLayout::Exact; })) {
            medium_.build_cache_tables(plan_.source_coarsening, cancel);
            cache_ = std::make_unique<LightCache>(medium_, places, shadow_step_, kappa_, &plan_, cancel);
        }
    }
    if (lit_ && scene.sky.lights()) {
        // The sky: its quadrature's channels, their mean Q cached on grids over the sources
        // (their maps built for it where no light's cache built them) or marched. Channels:
        // above and below the horizon where the phase is isotropic, or shared and baked into
        // the cache (every camera ray leaves the eye); else groups of directions in the cache,
        // and every direction its own where each one is marched.
        const bool cached = scene.march.shadows == Shadows::Cached && !medium_.spheres().empty();
        baked_phase_ = cached && medium_.anisotropic() && medium_.uniform_phase();
        sky_ = std::make_unique<SkyQuadrature>(scene.sky, !medium_.anisotropic() || baked_phase_ ? 1
                                                          : cached ? kSkyChannelsPerHemisphere
                                                                   : kSkyDirectionsPerHemisphere);
        if (cached) {
            const double spacing = sky_cache_spacing(medium_, kappa_);
            if (!cache_)
                medium_.build_cache_tables(
                    SkyCache::table_coarsening(medium_, SkyCache::layout(medium_, spacing, sky_->channels().size())), cancel);
            const SkyView view{scene.camera.position, medium_.phase()};
            sky_cache_ = std::make_unique<SkyCache>(medium_, *sky_, spacing, shadow_step_, kappa_, cancel,
                                                    baked_phase_ ? &view : nullptr);
        }
        sky_W_.resize(sky_->channels().size());
        sky_->weights(V3d(0, 0, 1), nullptr, sky_W_.data());
    }
    emits_ = medium_.emits();
    // The phase: none to apply (isotropic, the default), one the sources share (P(μ) per sample
    // and light), or their density-weighted mixture (Medium::sample_on_ray_phased).
    if (lit_ && (!lights_.empty() || sky_) && medium_.anisotropic()) {
        uniform_phase_ = medium_.uniform_phase();
        mixed_phases_ = !uniform_phase_;
        phase_ = PhaseEvaluator(medium_.phase());
    }
    phase_dirs_ = lights_.size() + (sky_ ? sky_->channels().size() : 0);
    if (cache_) {
        // The cache resolves nothing finer than its spacing, so the march between lookups need
        // not either: half a spacing, or the shadow step where that is coarser. Its cost per
        // camera sample then stays bounded as Δs shrinks (linear time overall).
        near_step_ = std::max(shadow_step_, std::min(0.5 * cache_->spacing(), cache_->extinction_step()));
        hop_steps_ = std::max<int64_t>(1, int64_t(std::ceil(kNearMarchSpacings * cache_->spacing() / near_step_)));
        // An error δ_l of Q towards light l arriving as F_l·V is an error F_l·V·δ_l of the
        // pixel: lights brighter than 1 where the camera sees the medium (F times the largest
        // V there) are asked to agree proportionally more. Between lights, the agreements
        // a_l ∝ 1/√F_l keep the sum Σ F_l·a_l of equal ones (a·ΣF) for the fewest marches (they
        // grow about as 1/a_l: minimise Σ 1/a_l at fixed Σ F_l·a_l): a dim fill light agrees
        // less, the key light more.
        double sum_F = 0, sum_root_F = 0;
        auto brightest = [&](size_t l) {
            const Color &F = lights_[l]->color();
            return std::max(1e-6, double(std::max({F.x, F.y, F.z})) * peak_V[l]);
        };
        for (size_t l = 0; l < lights_.size(); ++l) {
            const double F = brightest(l);
            sum_F += F;
            sum_root_F += std::sqrt(F);
        }
        for (size_t l = 0; l < lights_.size(); ++l) {
            const double F = brightest(l);
            const double share = sum_F / (std::sqrt(F) * sum_root_F);
            agreement_.push_back(cache_->agreement() * share / std::max(1.0, F));
            budget_.push_back(kLightCacheBudget / std::max(1.0, F));
        }
        knot_stride_ = std::max<size_t>(1, size_t(std::floor(kKnotSpacings * cache_->spacing() / step_)));
    }
    if (lit_ && scene.march.scattering == Scattering::Multiple)
        build_scattering(scene);
}

void RayMarcher::build_scattering(const Scene &scene) {
    // The walks come from each light and from the sky, and start where the medium emits.
    std::vector<ScatterSource> sources;
    for (size_t l = 0; l < lights_.size(); ++l) {
        ScatterSource source;
        source.light = [this, l](const V3d &ws_x) { return lights_[l]->color() * float(lights_[l]->at(ws_x).V); };
        source.place = lights_[l]->place();
        sources.push_back(std::move(source));
    }
    if (sky_) {
        ScatterSource source;
        const Color up = to_color(scene.sky.color), down = to_color(scene.sky.ground_color());
        source.sky = [up, down](const V3d &ws_omega) { return ws_omega.y > 0 ? up : down; };
        source.sky_mean = 0.5f * (up + down);
        sources.push_back(std::move(source));
    }
    if (emits_)
        sources.emplace_back();
    // A phase the sources share steers every scattering; where phases differ, the mean cosine
    // of their mixture at each collision does (docs/multiple-scattering.md).
    const Phase *phase = medium_.anisotropic() && medium_.uniform_phase() ? &medium_.phase() : nullptr;
    scattering_ = std::make_unique<ScatteringGrid>(medium_, kappa_, sources, phase, scene.march.seed,
                                                   scattering_footprint(scene, medium_), cancel_);
}

double RayMarcher::light_transmittance(size_t light, const V3d &ws_x, double T_cam, double w, double &budget,
                                       MarchStats &stats) const {
    if (!cache_ || !cache_->cached(light))
        return marched_transmittance(light, ws_x, stats);
    double Q, spread;
    const bool inside = cache_->transmittance(light, ws_x, Q, spread);
    return from_cache(light, ws_x, inside, Q, spread, T_cam, w, budget, stats);
}

double RayMarcher::from_cache(size_t light, const V3d &ws_x, bool inside, double Q, double spread, double T_cam,
                              double w, double &budget, MarchStats &stats) const {
    // A sample behind camera transmittance T_cam adds w ∝ T_cam·(1 − ΔT) of its Q to the pixel:
    // an error δ ≤ a/√T_cam there adds at most a·Σ√T_i·(1 − ΔT_i) ≤ 2a over the whole ray
    // (∫ e^(−x/2) dx = 2), so deep samples may take the cache's answer where it agrees less.
    // Whether to take the cache's blend, whose four rays spread by `spread`, behind a march of
    // transmittance T_hop from ws_x: an error δ of that blend is an error T_hop·δ of Q, asked
    // to stay within a/√T_cam (squared here: no root or division per lookup). Past the
    // agreement, the ray's budget pays for it while it lasts: the pixel is then off by at most
    // F·budget of a fully lit opaque pixel more.
    const double a = agreement_[light];
    auto take = [&](double spread, double T_hop) {
        const double delta = spread * T_hop;
        if (delta * delta * T_cam <= a * a)
            return true;
        const double cost = w * T_hop * spread;
        if (cost > budget)
            return false;
        budget -= cost;
        return true;
    };
    if (inside && take(spread, 1.0))
        return Q;
    // Where the cache's rays disagree (the point lies near the lit side of a bumpy surface, or
    // near a shadow edge), march a short stretch towards the light, where that detail is, and
    // ask the cache again at its end (on the same cache rays, closer to the light); hop on
    // until the cache agrees, the light is reached or the way is opaque.
    const LightSource &source = *lights_[light];
    const int64_t steps = hop_steps_;
    const double hop = double(steps) * near_step_;
    V3d ws_p = ws_x;
    double tau = 0;
    for (;;) {
        const LightArrival to = source.at(ws_p);
        const double D = to.D;
        if (inside) {
            if (hop >= D) // the light is within the hop: the rest, its last step clipped at the light
                return std::exp(-kappa_ * (tau + optical_depth(ws_p, to.omega, D, near_step_, steps, true, stats)));
            const Ray shadow{ws_p, to.omega};
            tau += hop_depth(shadow, stats);
            if (kappa_ * tau > kMaxOpticalDepth)
                return std::exp(-kappa_ * tau);
            ws_p = shadow.origin + hop * shadow.dir;
        } else {
            // Outside every bounding sphere, where the density is zero: on to the next sphere
            // towards the light, just inside it, and ask its cache there.
            const Ray ray{ws_p, to.omega};
            std::vector<Interval> &intervals = interval_scratch(1);
            medium_.intersect(ray, 0.0, D, intervals);
            if (intervals.empty())
                return std::exp(-kappa_ * tau);
            ws_p = ray.origin + (intervals.front().t0 + kSphereNudge) * ray.dir;
        }
        const double T_hop = std::exp(-kappa_ * tau);
        const bool was_inside = inside;
        inside = cache_->transmittance(light, ws_p, Q, spread);
        if (inside && take(spread, T_hop))
            return T_hop * Q;
        if (!inside && !was_inside)
            // Still outside just past a sphere's surface (rounding, or a sphere the cache holds
            // no window for): the rest by marching.
            return T_hop * std::exp(-kappa_ * optical_depth(ws_p, to.omega, D, shadow_step_,
                                                            std::numeric_limits<int64_t>::max(), true, stats));
    }
}

void RayMarcher::in_scatter_batch(const V3d *ws_x, const MediumSample *m, const double *T_cam, const double *dT,
                                  size_t n, double *Q_last, double *budget, Color *in_scatter, MarchStats &stats,
                                  const Medium::PhaseTerms *phased, const Color *sky_W) const {
    // Σ_l F_l·Q_l at the samples with density. With the light cache, Q is found at knots at
    // most kKnotSpacings cache spacings apart along the ray; a sample between two knots whose
    // Q agree within kKnotAgreement of what the cache is asked to agree there takes their
    // linear blend, others are looked up. The cache resolves nothing finer than its spacing:
    // reading it at every camera sample as Δs shrinks would cost more and tell no more. Behind
    // a camera transmittance below kTailTransmittance a sample keeps the last Q found (see there).
    size_t lit[kCameraBatch], count = 0;
    for (size_t k = 0; k < n; ++k) {
        in_scatter[k] = Color(0, 0, 0);
        if (m[k].rho > 0)
            lit[count++] = k;
    }
    if (count == 0)
        return;
    // Samples [0, head) are looked up or blended; T falls along the ray, so the rest are the tail.
    size_t head = count;
    if (tail_)
        while (head > 0 && T_cam[lit[head - 1]] < kTailTransmittance && !std::isnan(Q_last[0]))
            --head;
    // Knots: every stride-th sample with density, and those next to an empty one, so that no
    // blend spans a gap (where the ray leaves a bump and enters another).
    size_t knots[kCameraBatch], n_knots = 0;
    for (size_t a = 0, phase = 0; a < head; ++a, phase = phase + 1 == knot_stride_ ? 0 : phase + 1)
        if (phase == 0 || a == 0 || a + 1 == head || lit[a] - lit[a - 1] > 1 || lit[a + 1] - lit[a] > 1)
            knots[n_knots++] = a;
    V3d ws_knot[kCameraBatch];
    for (size_t k = 0; cache_ && k < n_knots; ++k)
        ws_knot[k] = ws_x[lit[knots[k]]];
    for (size_t l = 0; l < lights_.size(); ++l) {
        // V at each sample (falloff, a spot's cone): a batch that the light does not reach at
        // all needs no Q.
        double V[kCameraBatch];
        bool reached = false;
        // A point light without falloff or a sun has V ≡ 1: nothing to ask per sample.
        const bool unit_V = lights_[l]->unit_V();
        for (size_t a = 0; a < count; ++a) {
            V[a] = unit_V ? 1.0 : lights_[l]->at(ws_x[lit[a]]).V;
            reached = reached || V[a] > 0;
        }
        if (!reached)
            continue;
        // The cache's answers at the knots first, a SIMD vector of them at a time, then in order
        // what each answer leaves to do.
        bool inside[kCameraBatch];
        double Q_cache[kCameraBatch], spread[kCameraBatch];
        size_t n_cached = n_knots;
        if (cache_ && cache_->cached(l))
            cache_->transmittance_batch(l, ws_knot, n_knots, inside, Q_cache, spread);
        double Q[kCameraBatch];
        const double agree2 = cache_ ? agreement_[l] * agreement_[l] : 0.0;
        size_t prev = 0; // the last knot, an index into lit
        if (cache_ && !cache_->cached(l)) {
            // Marched by the plan: every sample, as without a cache.
            for (size_t a = 0; a < head; ++a)
                Q[a] = V[a] > 0 ? marched_transmittance(l, ws_x[lit[a]], stats) : 0.0;
            n_cached = 0;
        }
        for (size_t k = 0; k < n_cached; ++k) {
            const size_t a = knots[k], i = lit[a];
            if (!cache_)
                Q[a] = V[a] > 0 ? marched_transmittance(l, ws_x[i], stats) : 0.0;
            else if (inside[k] && spread[k] * spread[k] * T_cam[i] <= agree2)
                Q[a] = Q_cache[k]; // the cache's rays agree (from_cache's first test, most knots)
            else
                Q[a] = from_cache(l, ws_x[i], inside[k], Q_cache[k], spread[k], T_cam[i], T_cam[i] * (1 - dT[i]),
                                  budget[l], stats);
            // The samples between the previous knot and this one (none without the cache, where
            // every sample with density is a knot).
            if (a > prev + 1) {
                const double dQ = Q[a] - Q[prev], blend = kKnotAgreement * agreement_[l];
                const double inv_gap = 1.0 / double(lit[a] - lit[prev]);
                for (size_t b = prev + 1; b < a; ++b) {
                    // |ΔQ| ≤ kKnotAgreement·a/√T, squared.
                    if (dQ * dQ * T_cam[lit[b]] <= blend * blend) {
                        Q[b] = Q[prev] + double(lit[b] - lit[prev]) * inv_gap * dQ;
                    } else {
                        Q[b] = light_transmittance(l, ws_x[lit[b]], T_cam[lit[b]], T_cam[lit[b]] * (1 - dT[lit[b]]),
                                                   budget[l], stats);
                    }
                }
            }
            prev = a;
        }
        if (head > 0)
            Q_last[l] = Q[head - 1];
        // A tail whose ray has no Q yet towards this light (the light reached none of its
        // earlier samples: a spot's cone) finds one at its first sample.
        if (head < count && std::isnan(Q_last[l])) {
            const size_t i = lit[head];
            Q_last[l] = light_transmittance(l, ws_x[i], T_cam[i], T_cam[i] * (1 - dT[i]), budget[l], stats);
        }
        for (size_t a = head; a < count; ++a)
            Q[a] = Q_last[l];
        // F·V·Q; V is exactly 1 for a point light without falloff, which keeps earlier images' bits.
        if (phased) {
            // Where sources overlap, the density-weighted mixture of their phases, the whole
            // scattered colour F·V·Q ⊙ Σ_i ρ_i·c_i·P_i(μ) / ρ; elsewhere, and everywhere for a
            // shared phase, F·V·Q·P(μ) (c applied by the caller).
            for (size_t a = 0; a < count; ++a) {
                const size_t k = lit[a];
                const size_t at = l * phased->stride + a;
                if (phased->mixed[a])
                    in_scatter[k] += lights_[l]->color() * phased->scatter[at] * float(V[a] * Q[a] / double(m[k].rho));
                else
                    in_scatter[k] += lights_[l]->color() * float(V[a] * Q[a] * phased->P[at]);
            }
        } else {
            for (size_t a = 0; a < count; ++a)
                in_scatter[lit[a]] += lights_[l]->color() * float(V[a] * Q[a]);
        }
    }
    if (sky_)
        sky_batch(ws_x, m, lit, count, in_scatter, stats, sky_W, mixed_phases_ ? phased : nullptr);
}

void RayMarcher::sky_batch(const V3d *ws_x, const MediumSample *m, const size_t *lit, size_t n, Color *in_scatter,
                           MarchStats &stats, const Color *sky_W, const Medium::PhaseTerms *phased) const {
    const std::vector<SkyChannel> &channels = sky_->channels();
    const size_t C = channels.size();
    float Q[2 * kSkyDirectionsPerHemisphere];
    for (size_t a = 0; a < n; ++a) {
        const size_t k = lit[a];
        if (!(sky_cache_ && sky_cache_->channels(ws_x[k], Q)))
            marched_sky(ws_x[k], Q, stats);
        Color S(0, 0, 0);
        if (phased && phased->mixed[a]) {
            // The mixture of the sources' phases towards each channel's mean direction.
            const Color *scatter = phased->scatter + lights_.size() * phased->stride + a;
            for (size_t c = 0; c < C; ++c)
                S += channels[c].K * scatter[c * phased->stride] * Q[c];
            S *= 1.0f / m[k].rho;
        } else if (phased) {
            // One source's phase towards each channel's mean direction (c applied by the caller).
            const double *P = phased->P + lights_.size() * phased->stride + a;
            for (size_t c = 0; c < C; ++c)
                S += channels[c].K * float(P[c * phased->stride] * Q[c]);
        } else {
            for (size_t c = 0; c < C; ++c)
                S += sky_W[c] * Q[c];
        }
        in_scatter[k] += S;
    }
}

void RayMarcher::marched_sky(const V3d &ws_x, float *Q, MarchStats &stats) const {
    const std::vector<V3d> &omega = sky_->directions();
    const std::vector<uint32_t> &channel_of = sky_->channel_of();
    const size_t C = sky_->channels().size();
    std::fill(Q, Q + C, 0.0f);
    for (size_t i = 0; i < omega.size(); ++i)
        Q[channel_of[i]] += float(std::exp(-kappa_ * optical_depth(ws_x, omega[i], std::numeric_limits<double>::infinity(),
                                                                   shadow_step_, std::numeric_limits<int64_t>::max(),
                                                                   false, stats)));
    for (size_t c = 0; c < C; ++c)
        Q[c] /= float(sky_->members(c));
}

RaySample RayMarcher::march(const Ray &ray, double zeta, MarchStats &stats) const {
    std::vector<Interval> &intervals = interval_scratch(0);
    // The sources the ray crosses, copied: the shadow rays' queries reuse the scratch list.
    thread_local std::vector<Medium::SourceHit> hits;
    hits = medium_.intersect_with_hits(ray, 0.0, std::numeric_limits<double>::infinity(), intervals);

    RaySample out;
    double T = 1;
    // The last Q found towards each light along this ray (NaN: none yet), for its tail, and
    // what is left of its error budget towards each light.
    thread_local std::vector<double> Q_last, budget;
    // The cosines and phase terms of the samples with density (shared phase: mu, P).
    thread_local std::vector<double> mu, P;
    thread_local std::vector<Color> scatter, sky_W;
    bool mixed[kCameraBatch];
    // With a shared phase each sample takes P(μ) towards each light: the mixture's terms where
    // no sources overlap (the sky's phase is in its weights, sky_W).
    const bool phased = mixed_phases_ || uniform_phase_;
    if (phased) {
        mu.resize(phase_dirs_ * kCameraBatch);
        P.resize(phase_dirs_ * kCameraBatch);
        if (mixed_phases_) // only a mixture has terms of several sources
            scatter.resize(phase_dirs_ * kCameraBatch);
    }
    // The sky's channel weights for this ray: with a shared phase P(ω_i·n̂) summed per channel.
    const Color *sky_weights = sky_W_.data();
    if (sky_ && uniform_phase_ && !baked_phase_) {
        sky_W.resize(sky_W_.size());
        sky_->weights(ray.dir, &phase_, sky_W.data());
        sky_weights = sky_W.data();
    }
    Q_last.assign(std::max<size_t>(1, lights_.size()), std::numeric_limits<double>::quiet_NaN());
    budget.assign(budget_.begin(), budget_.end());
    int64_t next = 0; // first sample index not yet taken
    for (const Interval &iv : intervals) {
        const int64_t i0 = std::max(next, static_cast<int64_t>(std::ceil(iv.t0 / step_ - zeta)));
        const int64_t i1 = static_cast<int64_t>(std::floor(iv.t1 / step_ - zeta));
        // Samples in batches, their densities evaluated together (SIMD over samples), then
        // accumulated one by one in order; a ray that ends mid-batch wastes the rest of it.
        for (int64_t b0 = i0; b0 <= i1; b0 += int64_t(kCameraBatch)) {
            cancel_.check(); // a relaxed load a batch: far below a sample's cost
            const size_t n = size_t(std::min<int64_t>(int64_t(kCameraBatch), i1 - b0 + 1));
            V3d ws_x[kCameraBatch];
            double s_of[kCameraBatch];
            MediumSample m[kCameraBatch];
            for (size_t k = 0; k < n; ++k) {
                s_of[k] = (double(b0 + int64_t(k)) + zeta) * step_;
                ws_x[k] = ray.origin + s_of[k] * ray.dir;
            }
            const Medium::PhaseTerms phase_terms{P.data(), scatter.data(), mixed, kCameraBatch};
            // Where some source is anisotropic, each sample with density is weighted by the
            // phase towards each light, μ = ω_l · n̂ from where the lights lie, and each sky
            // channel's mean direction.
            auto cosines = [&](const size_t *idx, size_t count, double *mu_rows, size_t stride) {
                double s_lit[kCameraBatch];
                for (size_t a = 0; a < count; ++a)
                    s_lit[a] = s_of[idx[a]];
                const size_t L = lights_.size();
                for (size_t l = 0; l < L; ++l)
                    lights_[l]->cosines_along(ray.origin, ray.dir, s_lit, count, mu_rows + l * stride);
                // (A shared phase has the sky's in its weights, sky_W.)
                for (size_t c = L; mixed_phases_ && c < phase_dirs_; ++c)
                    std::fill_n(mu_rows + c * stride, count, sky_->channels()[c - L].omega.dot(ray.dir));
            };
            if (mixed_phases_) {
                // std::ref: a std::function of the lambda itself would allocate every batch.
                medium_.sample_on_ray_phased(hits, ws_x, s_of, n, m, phase_dirs_, std::ref(cosines), phase_terms);
            } else {
                medium_.sample_on_ray(hits, ws_x, s_of, n, m);
                if (uniform_phase_) {
                    // The shared phase towards each light (the sky's is in sky_W).
                    size_t idx[kCameraBatch], count = 0;
                    for (size_t k = 0; k < n; ++k)
                        if (m[k].rho > 0)
                            idx[count++] = k;
                    cosines(idx, count, mu.data(), kCameraBatch);
                    for (size_t l = 0; l < lights_.size(); ++l)
                        phase_.batch(mu.data() + l * kCameraBatch, count, P.data() + l * kCameraBatch);
                    std::fill_n(mixed, count, false);
                }
            }
            stats.camera_samples += n;
            // T before each sample depends on ρ alone: find it, and where the ray stops, first.
            double T_before[kCameraBatch], dT[kCameraBatch];
            size_t end = n;
            {
                double t = T;
                // Runs of saturated samples share their ρ: one exp per distinct value.
                float rho_prev = 0;
                double dT_prev = 1;
                for (size_t k = 0; k < n; ++k) {
                    T_before[k] = t;
                    if (m[k].rho != rho_prev) {
                        rho_prev = m[k].rho;
                        dT_prev = rho_prev > 0 ? std::exp(-kappa_ * step_ * double(rho_prev)) : 1.0;
                    }
                    dT[k] = dT_prev;
                    t *= dT[k];
                    if (m[k].rho > 0 && t < kMinTransmittance) {
                        end = k + 1;
                        break;
                    }
                }
            }
            Color in_scatter[kCameraBatch];
            if (lit_)
                in_scatter_batch(ws_x, m, T_before, dT, end, Q_last.data(), budget.data(), in_scatter, stats,
                                 phased ? &phase_terms : nullptr, sky_weights);
            if (scattering_) {
                // The orders past the first arrive from every direction: c ⊙ u (P ≡ 1).
                for (size_t k = 0, a = 0; k < end; ++k)
                    if (m[k].rho > 0) {
                        const Color u = scattering_->radiance(ws_x[k], ray.dir);
                        in_scatter[k] += phased && mixed[a++] ? m[k].rho_c * u * (1.0f / m[k].rho) : u;
                    }
            }
            for (size_t k = 0, a = 0; k < end; ++k) {
                if (m[k].rho <= 0)
                    continue;
                const bool mixture = phased && mixed[a++]; // its colour is in in_scatter
                // Step form: ΔT = exp(−κ Δs ρ); C += (1 − ΔT)/κ · c [⊙ Σ F·Q] · T, with T
                // before the step; T *= ΔT.
                const double w = (1.0 - dT[k]) * inv_kappa_ * T;
                // c(x) = ρc/ρ, with one division; lit, c ⊙ Σ F·V·Q (or the phased sum itself);
                // and the emission ρe/ρ in either lighting (format 5: a lit puff's scattered light
                // and its own, an emissive puff's colour and its own).
                const float inv_rho = 1.0f / m[k].rho;
                Color c = m[k].rho_c * inv_rho;
                if (mixture)
                    c = in_scatter[k];
                else if (lit_)
                    c *= in_scatter[k];
                if (emits_)
                    c += m[k].rho_e * inv_rho;
                out.L += float(w) * c;
                out.s_alpha += (double(b0 + int64_t(k)) + zeta) * step_ * T * (1.0 - dT[k]);
                T *= dT[k];
                if (T < kMinTransmittance) {
                    out.T = T;
                    return out;
                }
            }
        }
        next = std::max(next, i1 + 1);
    }
    out.T = T;
    return out;
}

double RayMarcher::light_transmittance(const V3d &ws_x, const V3d &ws_light, MarchStats &stats, bool mapped) const {
    const V3d to = ws_light - ws_x;
    const double D = to.length();
    if (D <= 0)
        return 1.0;
    return std::exp(-kappa_ * optical_depth(ws_x, to / D, D, shadow_step_, std::numeric_limits<int64_t>::max(), mapped,
                                            stats));
}

double RayMarcher::marched_transmittance(size_t light, const V3d &ws_x, MarchStats &stats) const {
    const LightArrival a = lights_[light]->at(ws_x);
    if (a.D <= 0)
        return 1.0;
    return std::exp(-kappa_ *
                    optical_depth(ws_x, a.omega, a.D, shadow_step_, std::numeric_limits<int64_t>::max(), false, stats));
}

double RayMarcher::hop_depth(const Ray &shadow, MarchStats &stats) const {
    // Whole steps only, read from the maps, in one call along the ray per batch: steps outside
    // every bounding sphere read 0, so the hop needs no search for the spheres it crosses (the
    // medium tests the segment against each).
    double tau = 0;
    for (int64_t b0 = 0; b0 < hop_steps_; b0 += int64_t(kShadowBatch)) {
        const size_t n = size_t(std::min<int64_t>(int64_t(kShadowBatch), hop_steps_ - b0));
        float rho[kShadowBatch];
        medium_.density_mapped_along(shadow, b0, near_step_, n, rho);
        stats.shadow_samples += n;
        tau += sum_of(rho, n) * near_step_;
    }
    return tau;
}

double RayMarcher::optical_depth(const V3d &ws_x, const V3d &omega, double D, double ds, int64_t max_steps,
                                 bool mapped, MarchStats &stats) const {
    if (D <= 0 || max_steps <= 0)
        return 0.0;
    // Divisions are the march's slowest operations: one reciprocal for Δs'.
    const double inv_ds = 1.0 / ds;
    const Ray shadow{ws_x, omega};
    // The step clipped at the light; none towards a light at infinity, whose march ends past the
    // last bounding sphere.
    const int64_t k_last = std::isfinite(D) ? std::max<int64_t>(0, static_cast<int64_t>(std::ceil(D * inv_ds)) - 1)
                                            : std::numeric_limits<int64_t>::max() - 1;
    const int64_t k_end = std::min(k_last, max_steps - 1); // last step to take
    std::vector<Interval> &intervals = interval_scratch(1);
    const double t_end = std::min(D, double(k_end + 1) * ds);
    double tau = 0; // ∫ρ ds' so far
    int64_t next = 0;
    // An exact march reads the sources it crosses with their stretches, found with its
    // intervals a stretch of the ray at a time: twice the steps this thread's last exact shadow
    // ray took (at least kShadowSegmentSteps), then twice as long each time. Into dense smoke a
    // shadow ray turns opaque within a few steps, and finding every sphere to the light had cost
    // more than its samples (100 000 overlapping particles); through thin puffs the rays run to
    // their end and one stretch takes the whole ray, as before. A stretch ends at a step's start
    // and takes the steps whose samples lie in it: the samples, their densities and their sum
    // are the same as from one search of the whole ray, whatever the stretches.
    double t0_bound, t_out = 0; // where the ray leaves the sphere around every source
    if (!sphere_chord(bound_, shadow, t0_bound, t_out))
        t_out = 0;
    thread_local int64_t last_steps = kShadowSegmentSteps;
    int64_t k_begin = 0, segment = std::max(kShadowSegmentSteps, 2 * last_steps);
    for (;;) {
        int64_t k_stop = k_begin + segment - 1; // the stretch's last step
        const bool last = mapped || k_stop >= k_end || double(k_stop + 1) * ds >= t_out;
        if (last)
            k_stop = k_end;
        const double t_a = double(k_begin) * ds, t_b = last ? t_end : double(k_stop + 1) * ds;
        intervals.clear();
        const std::vector<Medium::SourceHit> *hits = nullptr;
        if (mapped)
            medium_.intersect(shadow, t_a, t_b, intervals);
        else
            hits = &medium_.intersect_with_hits(shadow, t_a, t_b, intervals);
        const bool opaque = march_stretch(shadow, D, ds, inv_ds, k_last, k_stop, mapped, hits, intervals, tau, next, stats);
        if (opaque || last) {
            if (!mapped) // the steps it took, to opacity or out of the medium
                last_steps = opaque ? next : int64_t(std::min(t_out, t_end) * inv_ds) + 1;
            return tau;
        }
        k_begin = k_stop + 1;
        segment *= 2;
    }
}

bool RayMarcher::march_stretch(const Ray &shadow, double D, double ds, double inv_ds, int64_t k_last, int64_t k_end,
                               bool mapped, const std::vector<Medium::SourceHit> *hits,
                               const std::vector<Interval> &intervals, double &tau, int64_t &next,
                               MarchStats &stats) const {
    const V3d &ws_x = shadow.origin;
    for (const Interval &iv : intervals) {
        const int64_t k0 = std::max(next, static_cast<int64_t>(std::ceil(iv.t0 * inv_ds - 0.5)));
        // One past the last full-step sample in the interval: the clipped last step's sample lies
        // before (k + ½)Δs', so it may fall inside even where the full-step one would not.
        const int64_t k1 = std::min(k_end, static_cast<int64_t>(std::floor(iv.t1 * inv_ds - 0.5)) + 1);
        for (int64_t b0 = k0; b0 <= k1; b0 += int64_t(kShadowBatch)) {
            cancel_.check();
            const size_t n = size_t(std::min<int64_t>(int64_t(kShadowBatch), k1 - b0 + 1));
            float rho[kShadowBatch];
            if (mapped && b0 + int64_t(n) - 1 < k_last) {
                // Whole steps only (the light is farther): the same points, found along the ray.
                medium_.density_mapped_along(shadow, b0, ds, n, rho);
                stats.shadow_samples += n;
                // The batch's ∫ρ in four sums (they depend on the batch, which depends on the ray
                // alone); only a batch that turns the way opaque is summed again in order, to
                // stop at its first sample past the threshold.
                const double batch = sum_of(rho, n) * ds;
                if (kappa_ * (tau + batch) <= kMaxOpticalDepth) {
                    tau += batch;
                    continue;
                }
                for (size_t j = 0; j < n; ++j) {
                    tau += double(rho[j]) * ds;
                    if (kappa_ * tau > kMaxOpticalDepth) {
                        next = b0 + int64_t(j) + 1;
                        return true;
                    }
                }
                continue;
            }
            double w[kShadowBatch], s_of[kShadowBatch];
            V3d ws_p[kShadowBatch];
            for (size_t j = 0; j < n; ++j) {
                const int64_t k = b0 + int64_t(j);
                double s = (double(k) + 0.5) * ds;
                w[j] = ds;
                if (k == k_last) {
                    s = 0.5 * (double(k) * ds + D);
                    w[j] = D - double(k) * ds;
                }
                s_of[j] = s;
                ws_p[j] = ws_x + s * shadow.dir;
            }
            if (mapped)
                medium_.density_mapped_batch(ws_p, n, rho);
            else
                medium_.density_on_ray(*hits, ws_p, s_of, n, rho);
            stats.shadow_samples += n;
            // Stop at the first sample past the threshold, wherever the batches and intervals
            // fall, so that the result depends on the samples alone.
            for (size_t j = 0; j < n; ++j) {
                tau += double(rho[j]) * w[j];
                if (kappa_ * tau > kMaxOpticalDepth) {
                    next = b0 + int64_t(j) + 1;
                    return true;
                }
            }
        }
        next = std::max(next, k1 + 1);
    }
    return false;
}

} // namespace pyroclast
