#include "pyroclast/density_source.h"

#include "pyroclast/puff.h"
#include "pyroclast/volume_grid.h"

namespace pyroclast {

void DensitySource::add_cache_density_along(const Ray &ray, int64_t k0, double ds, size_t n, float *rho) const {
    V3d ws_p[kMaxBatch];
    for (size_t i = 0; i < n; ++i)
        ws_p[i] = ray.origin + ((double(k0 + int64_t(i)) + 0.5) * ds) * ray.dir;
    add_density_batch(ws_p, n, rho);
}

DensitySources make_density_sources(const Scene &scene) {
    // Every kind, in the order their densities add up: a new kind is one more line.
    DensitySources out;
    append_puff_sources(scene, out);
    append_volume_sources(scene, out);
    return out;
}

} // namespace pyroclast
