#include "pyroclast/medium.h"

#include "pyroclast/light_cache.h"
#include "pyroclast/test_images.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

namespace pyroclast {
namespace {

// Three overlapping default puffs in the demo's layout, each with its own seed.
std::vector<Puff> demo_puffs() {
    std::vector<Puff> puffs(3);
    puffs[0].center = {-1.7, -0.2, 0};
    puffs[1].center = {1.5, 0.1, -0.6};
    puffs[1].radius = 1.2;
    puffs[2].center = {0.0, 1.5, -1.4};
    puffs[2].radius = 0.8;
    for (size_t i = 0; i < puffs.size(); ++i)
        puffs[i].seed = uint32_t(i + 1);
    return puffs;
}

TEST(Medium, LengthAlongIntervalsSkipsTheirGaps) {
    // [1, 2] and [4, 6]: 0.5 into the medium lies at t = 1.5, 1.5 at 4.5 (the gap skipped), and
    // what passes their 3 units goes on past the last end.
    const std::vector<Interval> intervals = {{1, 2}, {4, 6}};
    EXPECT_DOUBLE_EQ(t_at_length(intervals, 0.5), 1.5);
    EXPECT_DOUBLE_EQ(t_at_length(intervals, 1.0), 2.0);
    EXPECT_DOUBLE_EQ(t_at_length(intervals, 1.5), 4.5);
    EXPECT_DOUBLE_EQ(t_at_length(intervals, 3.0), 6.0);
    EXPECT_DOUBLE_EQ(t_at_length(intervals, 4.0), 7.0);
    EXPECT_EQ(t_at_length({}, 1.0), 0.0);
}

TEST(Medium, LengthWithinIsTheCappedSumOfTheIntervals) {
    // A row of 40 smooth balls of radius 0.3 along x, 0.5 apart (each overlapping the next by
    // 0.1), and rays through them in both directions, from inside and outside:
    // the stretches' answer is the whole ray's intervals summed, at most the cap.
    std::vector<Puff> puffs;
    for (int i = 0; i < 40; ++i)
        puffs.push_back(smooth_puff({0.5 * i, 0.05 * (i % 3), 0}, 0.3, 1));
    const Medium medium(scene_of(puffs));
    auto summed = [&](const Ray &ray, double t_min, double t_max) {
        std::vector<Interval> iv;
        medium.intersect(ray, t_min, t_max, iv);
        return intervals_length(iv);
    };
    const double inf = std::numeric_limits<double>::infinity();
    const Ray rays[] = {{{-5, 0, 0}, {1, 0, 0}}, {{21, 0.02, 0}, {-1, 0, 0}}, {{7.3, 0, 0}, {1, 0, 0}},
                        {{-5, 0, 0.05}, V3d(1, 0, 0.01).normalized()}};
    for (const Ray &ray : rays)
        for (double cap : {0.01, 0.7, 3.0, 11.0, 1e3, inf})
            for (double t_max : {6.0, 25.0, inf}) {
                const double whole = summed(ray, 0.0, t_max);
                ASSERT_GT(whole, 0);
                // Within the rounding of the stretches' ends (a few ulps of the ray's length).
                EXPECT_NEAR(medium.length_within(ray, 0.0, t_max, cap), std::min(whole, cap), 1e-12 * (1 + whole))
                    << ray.origin << " cap " << cap << " t_max " << t_max;
            }
    // A ray that misses the row, or points away from it, has none.
    EXPECT_EQ(medium.length_within({{0, 5, 0}, {1, 0, 0}}, 0.0, inf, 10.0), 0.0);
    EXPECT_EQ(medium.length_within({{-5, 0, 0}, {-1, 0, 0}}, 0.0, inf, 10.0), 0.0);
}

TEST(Medium, MappedDensityAlongARayIsTheBatchNearItsPoints) {
    // The segment's two ends must bound every point for the puffs it leaves out, whatever the
    // direction's signs.
    Medium medium(scene_of(demo_puffs()));
    medium.build_cache_tables();
    // The along-ray points are found in float from the first, puff-local: they lie within
    // δ ≈ 3·10⁻⁷ world units of the double ones the batch takes (float rounding of coordinates
    // below 4). ρ changes at most density/softness·(|∇q| + |∇|fBm||)·δ there: 80·(4 + 49)·δ ≈
    // 1.3·10⁻³ at the ramp's steepest (|∇q| = 2|l|/r² ≤ 4, the maps' slope ≤ the fBm's Lipschitz
    // constant 39 over |l| ≥ 0.8). A point a whole step off moves ρ by up to 8.
    constexpr float kTolerance = 1.5e-3f;
    std::mt19937 rng(31);
    std::normal_distribution<double> g;
    std::uniform_real_distribution<double> u(-2.5, 2.5);
    size_t nonzero = 0;
    for (int r = 0; r < 500; ++r) {
        const Ray ray{{u(rng), u(rng), u(rng)}, V3d(g(rng), g(rng), g(rng)).normalized()};
        const double ds = 0.013;
        const int64_t k0 = int64_t(r % 40) - 20;
        const size_t n = 1 + size_t(r) % Medium::kMaxBatch;
        V3d ws_p[Medium::kMaxBatch];
        for (size_t k = 0; k < n; ++k)
            ws_p[k] = ray.origin + ((double(k0 + int64_t(k)) + 0.5) * ds) * ray.dir;
        float expected[Medium::kMaxBatch], along[Medium::kMaxBatch];
        medium.density_mapped_batch(ws_p, n, expected);
        medium.density_mapped_along(ray, k0, ds, n, along);
        for (size_t k = 0; k < n; ++k) {
            EXPECT_NEAR(along[k], expected[k], kTolerance) << "ray " << r << " point " << k;
            nonzero += expected[k] > 0;
        }
    }
    EXPECT_GT(nonzero, 1000u) << "the rays must meet the puffs";
}

// 400 puffs of radius 0.12 in a slab 5 × 2 × 2 around the origin, each its own seed: many
// leaves of the hierarchy, and batches that pass many spheres.
std::vector<Puff> small_puff_bank() {
    std::vector<Puff> bank;
    std::mt19937 rng(29);
    std::uniform_real_distribution<double> u(-2.5, 2.5);
    for (int i = 0; i < 400; ++i) {
        Puff p;
        p.center = {u(rng), 0.4 * u(rng), 0.4 * u(rng)};
        p.radius = 0.12;
        p.seed = uint32_t(i + 1);
        bank.push_back(p);
    }
    return bank;
}

TEST(Medium, MappedDensityOnARayIsTheSegmentsBitForBit) {
    // A cache ray's batches with the sources found once for the whole ray (widened by the
    // points' float rounding): the same floats as each batch's own search, for rays from near
    // and from a light 1000 units off through a bank of 400 small puffs.
    const std::vector<Puff> bank = small_puff_bank();
    std::mt19937 rng(43);
    Medium medium(scene_of(bank), Medium::no_samples);
    medium.build_cache_tables(std::vector<double>(bank.size(), 4.0));
    std::normal_distribution<double> g;
    size_t nonzero = 0;
    for (int r = 0; r < 400; ++r) {
        const V3d target = bank[size_t(r) % bank.size()].center + 0.1 * V3d(g(rng), g(rng), g(rng));
        const double distance = r % 2 ? 1000.0 : 3.0;
        const V3d origin = target + distance * V3d(g(rng), g(rng), g(rng)).normalized();
        const Ray ray{origin, (target - origin).normalized()};
        // t_far short of the bank's far side, as a frustum over one puff ends: puffs lie past it.
        const double ds = 0.01, t_far = distance + 0.05 * double(r % 8);
        const V3d far = ray.origin + t_far * ray.dir;
        const double rounding = 1e-6 * std::max({1.0, std::abs(origin.x), std::abs(origin.y), std::abs(origin.z),
                                                 std::abs(far.x), std::abs(far.y), std::abs(far.z)});
        // As ShadowFrustum's build takes them: the steps of each interval, whose last midpoint
        // may lie half a step past t_far, the hits a step further.
        std::vector<Interval> intervals;
        const std::vector<Medium::SourceHit> hits = medium.intersect_with_hits(ray, 0.0, t_far, intervals, rounding, ds);
        for (const Interval &iv : intervals)
            for (int64_t b0 = int64_t(std::floor(iv.t0 / ds)), m1 = int64_t(std::ceil(iv.t1 / ds)); b0 < m1; b0 += 48) {
                const size_t n = size_t(std::min<int64_t>(48, m1 - b0));
                float along[Medium::kMaxBatch], on_ray[Medium::kMaxBatch];
                medium.density_mapped_along(ray, b0, ds, n, along);
                medium.density_mapped_on_ray(hits, ray, b0, ds, n, on_ray);
                for (size_t k = 0; k < n; ++k) {
                    ASSERT_EQ(std::memcmp(&along[k], &on_ray[k], sizeof(float)), 0) << "ray " << r << " step " << b0 + int64_t(k);
                    nonzero += along[k] > 0;
                }
            }
    }
    EXPECT_GT(nonzero, 2000u) << "the rays must meet the puffs";
}

// Samples (k + 0.37)·ds along `ray` from k0, as a march takes them: their positions and distances.
void points_on_ray(const Ray &ray, int64_t k0, double ds, size_t n, V3d *ws_p, double *s) {
    for (size_t k = 0; k < n; ++k) {
        s[k] = (double(k0 + int64_t(k)) + 0.37) * ds;
        ws_p[k] = ray.origin + s[k] * ray.dir;
    }
}

TEST(Medium, SamplesOnARayAreTheBatch) {
    // Samples of one ray, each source asked for its stretch alone: the same floats as the
    // batch's search, for rays in every direction through the demo's three overlapping puffs
    // (one leaf of the hierarchy) and through a bank of 400 small ones (many leaves, a batch
    // passing many spheres), grazing ones included.
    const std::vector<Puff> bank = small_puff_bank();
    std::mt19937 rng(37);
    std::uniform_real_distribution<double> u(-2.5, 2.5);
    for (const auto &puffs : {demo_puffs(), bank}) {
        // The bank's puffs without their bounds (a thumbnail's), the demo's with them.
        const Medium medium = puffs.size() > 3 ? Medium(scene_of(puffs), Medium::no_samples)
                                               : Medium(scene_of(puffs));
        std::normal_distribution<double> g;
        size_t nonzero = 0;
        for (int r = 0; r < 1000; ++r) {
            // Through a puff's centre, give or take a radius, from 0.6 before it.
            const V3d dir = V3d(g(rng), g(rng), g(rng)).normalized();
            const V3d target = puffs[size_t(r) % puffs.size()].center + 0.1 * V3d(g(rng), g(rng), g(rng));
            const Ray ray{target - 0.6 * dir, dir};
            const size_t n = 1 + size_t(r) % Medium::kMaxBatch;
            const int64_t k0 = r % 7;
            V3d ws_p[Medium::kMaxBatch];
            double s[Medium::kMaxBatch];
            points_on_ray(ray, k0, 0.02, n, ws_p, s);
            std::vector<Interval> intervals;
            const std::vector<Medium::SourceHit> hits = medium.intersect_with_hits(ray, 0.0, 1e3, intervals);
            MediumSample batch[Medium::kMaxBatch], on_ray[Medium::kMaxBatch];
            float rho_batch[Medium::kMaxBatch], rho_on_ray[Medium::kMaxBatch];
            medium.sample_batch(ws_p, n, batch);
            medium.sample_on_ray(hits, ws_p, s, n, on_ray);
            medium.density_batch(ws_p, n, rho_batch);
            medium.density_on_ray(hits, ws_p, s, n, rho_on_ray);
            for (size_t k = 0; k < n; ++k) {
                ASSERT_EQ(std::memcmp(&batch[k], &on_ray[k], sizeof(MediumSample)), 0) << "ray " << r << " point " << k;
                ASSERT_EQ(std::memcmp(&rho_batch[k], &rho_on_ray[k], sizeof(float)), 0) << "ray " << r << " point " << k;
                nonzero += batch[k].rho > 0;
            }
        }
        EXPECT_GT(nonzero, 1000u) << "the rays must meet the puffs";
    }
}

TEST(Medium, HitsHoldEverySphereTheRayCrosses) {
    // intersect_with_hits: the same intervals as intersect, and a hit for every sphere the ray
    // passes within its safe radius, found by testing each one.
    std::vector<Puff> bank;
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(-2, 2);
    for (int i = 0; i < 200; ++i) {
        Puff p;
        p.center = {u(rng), u(rng), u(rng)};
        p.radius = 0.2;
        bank.push_back(p);
    }
    const Medium medium(scene_of(bank), Medium::no_samples);
    std::normal_distribution<double> g;
    for (int r = 0; r < 300; ++r) {
        const Ray ray{{u(rng), u(rng), u(rng)}, V3d(g(rng), g(rng), g(rng)).normalized()};
        std::vector<Interval> plain, with;
        medium.intersect(ray, 0.0, 3.0, plain);
        const std::vector<Medium::SourceHit> hits = medium.intersect_with_hits(ray, 0.0, 3.0, with);
        ASSERT_EQ(plain.size(), with.size());
        for (size_t i = 0; i < plain.size(); ++i)
            ASSERT_TRUE(plain[i].t0 == with[i].t0 && plain[i].t1 == with[i].t1);
        size_t expected = 0;
        for (uint32_t i = 0; i < medium.spheres().size(); ++i) {
            const Sphere &sp = medium.spheres()[i];
            const double t = std::clamp((sp.center - ray.origin).dot(ray.dir), 0.0, 3.0);
            if ((ray.origin + t * ray.dir - sp.center).length() >= safe_radius(sp))
                continue;
            ++expected;
            const auto it = std::find_if(hits.begin(), hits.end(), [&](const Medium::SourceHit &h) { return h.source == i; });
            ASSERT_NE(it, hits.end()) << "ray " << r << " misses sphere " << i;
            EXPECT_LE(it->t0, t);
            EXPECT_GE(it->t1, t);
        }
        EXPECT_LE(expected, hits.size());
        for (size_t i = 1; i < hits.size(); ++i)
            EXPECT_LT(hits[i - 1].source, hits[i].source) << "hits come in the sources' order";
    }
}

TEST(Medium, PhasedSamplesAreTheDensityWeightedMixture) {
    // Three overlapping puffs, one isotropic, one forward and one two-lobed: ρ and ρc keep
    // sample_on_ray's bits; where puffs overlap the scattered colour is Σ ρ_i·c_i·P_i(μ) over
    // them, each found alone (a one-puff medium) at the same points, and where one puff has
    // density its phase is the point's.
    std::vector<Puff> puffs = demo_puffs();
    puffs[1].anisotropy = 0.7;
    puffs[2].anisotropy = 0.5;
    puffs[2].anisotropy2 = -0.4;
    puffs[2].lobe_mix = 0.3;
    puffs[1].color = {0.2, 0.5, 1.0};
    puffs[1].center = {-0.9, 0.1, -0.3}; // overlapping the first and the third
    puffs[2].center = {-1.0, 0.9, -0.4};
    const Medium medium(scene_of(puffs));
    ASSERT_TRUE(medium.anisotropic());
    EXPECT_FALSE(Medium(scene_of(demo_puffs())).anisotropic());
    std::vector<std::unique_ptr<Medium>> alone;
    for (const Puff &p : puffs)
        alone.push_back(std::make_unique<Medium>(scene_of({p})));
    std::mt19937 rng(41);
    std::normal_distribution<double> g;
    std::uniform_real_distribution<double> u(-2.5, 2.5), c(-1, 1);
    size_t mixed = 0;
    for (int r = 0; r < 300; ++r) {
        const Ray ray{{u(rng), u(rng), u(rng)}, V3d(g(rng), g(rng), g(rng)).normalized()};
        constexpr size_t n = 24, m = 2;
        V3d ws_p[n];
        double mu[n * m];
        for (size_t k = 0; k < n; ++k) {
            ws_p[k] = ray.origin + ((double(k) + 0.5) * 0.05) * ray.dir;
            for (size_t j = 0; j < m; ++j)
                mu[j * n + k] = c(rng);
        }
        double s[n];
        for (size_t k = 0; k < n; ++k)
            s[k] = (double(k) + 0.5) * 0.05;
        std::vector<Interval> intervals;
        const std::vector<Medium::SourceHit> hits = medium.intersect_with_hits(ray, 0.0, 10.0, intervals);
        MediumSample along[n], phased[n];
        Color scatter[n * m];
        double P_of[n * m];
        bool several[n];
        medium.sample_on_ray(hits, ws_p, s, n, along);
        std::vector<size_t> asked; // the points whose cosines were asked for
        medium.sample_on_ray_phased(hits, ws_p, s, n, phased, m, [&](const size_t *idx, size_t count, double *out,
                                                                      size_t stride) {
            asked.assign(idx, idx + count);
            for (size_t a = 0; a < count; ++a)
                for (size_t j = 0; j < m; ++j)
                    out[j * stride + a] = mu[j * n + idx[a]];
        }, {P_of, scatter, several, n});
        std::vector<size_t> with_density;
        for (size_t k = 0; k < n; ++k)
            if (along[k].rho > 0)
                with_density.push_back(k);
        EXPECT_EQ(asked, with_density) << "cosines only where some source has density";
        for (size_t k = 0, a = 0; k < n; ++k) {
            ASSERT_EQ(std::memcmp(&along[k], &phased[k], sizeof(MediumSample)), 0);
            if (!(along[k].rho > 0))
                continue;
            int inside = 0;
            for (size_t j = 0; j < m; ++j) {
                Color expected(0, 0, 0);
                double P_only = 0;
                inside = 0;
                for (size_t i = 0; i < puffs.size(); ++i) {
                    const MediumSample own = alone[i]->sample(ws_p[k]);
                    const Phase P{puffs[i].anisotropy, puffs[i].anisotropy2, puffs[i].lobe_mix};
                    expected += own.rho_c * float(P(mu[j * n + k]));
                    if (own.rho > 0)
                        P_only = P(mu[j * n + k]);
                    inside += own.rho > 0;
                }
                ASSERT_EQ(several[a], inside > 1);
                // Float sums in the same order: within a few ulps of the largest term. One
                // puff's P within the rounding of its constants (PhaseEvaluator).
                for (int ch = 0; inside > 1 && ch < 3; ++ch)
                    EXPECT_NEAR(scatter[j * n + a][ch], expected[ch], 1e-5f * (1 + std::abs(expected[ch])));
                if (inside == 1)
                    EXPECT_NEAR(P_of[j * n + a], P_only, 1e-12 * P_only);
            }
            mixed += inside > 1;
            ++a;
        }
    }
    EXPECT_GT(mixed, 50u) << "points where the puffs overlap";
}

// A kind of source that only this test knows: a homogeneous ball, ρ = D inside radius R.
class UniformBall final : public DensitySource {
  public:
    UniformBall(const V3d &c, double R, double D) : c_(c), R_(R), D_(D) {}
    const char *kind() const override { return "ball"; }
    std::string summary() const override { return "a uniform ball"; }
    Sphere bounding_sphere() const override { return {c_, R_}; }
    Box bounds() const override { return {c_ - V3d(R_, R_, R_), c_ + V3d(R_, R_, R_)}; }
    double max_density() const override { return D_; }
    double support_volume() const override { return 4.0 / 3.0 * M_PI * R_ * R_ * R_; }
    double mass() const override { return D_ * support_volume(); }
    double finest_feature() const override { return 0.05; }
    void add_sample_batch(const V3d *ws_p, size_t n, MediumSample *out) const override {
        for (size_t i = 0; i < n; ++i)
            if ((ws_p[i] - c_).length2() < R_ * R_) {
                out[i].rho += float(D_);
                out[i].rho_c += float(D_) * Color(0.2f, 0.4f, 0.8f);
            }
    }
    void add_density_batch(const V3d *ws_p, size_t n, float *rho) const override {
        for (size_t i = 0; i < n; ++i)
            if ((ws_p[i] - c_).length2() < R_ * R_)
                rho[i] += float(D_);
    }
    void intersect(const Ray &ray, double t_min, double t_max, std::vector<Interval> &out) const override {
        const V3d oc = ray.origin - c_;
        const double b = oc.dot(ray.dir), disc = b * b - (oc.length2() - R_ * R_);
        if (disc <= 0)
            return;
        const double t0 = std::max(t_min, -b - std::sqrt(disc)), t1 = std::min(t_max, -b + std::sqrt(disc));
        if (t0 < t1)
            out.push_back({t0, t1});
    }

  private:
    V3d c_;
    double R_, D_;
};

TEST(DensitySource, ANewKindWorksThroughTheMediumAndTheLightCache) {
    // The medium and the light cache know sources only through the interface: a kind defined
    // here, beside a puff, is sampled, intersected and shadowed with no other change.
    DensitySources sources = make_density_sources(scene_of(demo_puffs()));
    sources.push_back(std::make_unique<UniformBall>(V3d(0, -3, 0), 0.5, 2.0));
    Medium medium(std::move(sources));
    const MediumSample inside = medium.sample(V3d(0.1, -3, 0.2));
    EXPECT_FLOAT_EQ(inside.rho, 2.0f) << "no puff reaches y = −3";
    EXPECT_FLOAT_EQ(inside.color().z, 0.8f);
    // A ray down the y axis from below crosses the ball's chord of 1 first.
    std::vector<Interval> iv;
    medium.intersect({V3d(0, -5, 0), V3d(0, 1, 0)}, 0, 1.9, iv);
    ASSERT_EQ(iv.size(), 1u);
    EXPECT_DOUBLE_EQ(iv[0].t0, 1.5);
    EXPECT_DOUBLE_EQ(iv[0].t1, 1.9);
    // The cache's frustum over it from a light below: Beer–Lambert through a uniform medium,
    // Q = exp(−κ·D·(depth below the entry)), at two depths. The ball's hard edge falls anywhere
    // in a step of the cache's midpoint march (Δs = max(Δs′, h/2) = 0.02 for h = 0.8·0.05):
    // optical depth off by up to κ·D·Δs/2 = 0.02, so Q by up to 2%, plus its 16 bits.
    medium.build_cache_tables();
    const double kappa = 1.0;
    const LightCache cache(medium, {V3d(0, -6, 0)}, 0.01, kappa);
    for (double depth : {0.3, 0.8}) {
        double Q = -1, spread = -1;
        ASSERT_TRUE(cache.transmittance(0, V3d(0.01, -3.5 + depth, 0.01), Q, spread));
        const double expected = std::exp(-kappa * 2.0 * depth);
        EXPECT_NEAR(Q, expected, 0.02 * expected + 1e-4) << "depth " << depth;
    }
}

} // namespace
} // namespace pyroclast
