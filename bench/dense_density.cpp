// Writes a scene's density on a dense grid, for bench/vdb_compare.sh to hand to OpenVDB:
//   pyroclast_dense_density SCENE.toml VOXEL_SIZE OUT.raw
// OUT.raw holds float32 voxels, x fastest; the grid's shape and origin (the centre of voxel
// (0,0,0), world units) go to stdout as "nx ny nz ox oy oz".
#include "pyroclast/animation.h"
#include "pyroclast/medium.h"
#include "pyroclast/scene_file.h"

#include <tbb/parallel_for.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>

int main(int argc, char **argv) {
    using namespace pyroclast;
    if (argc != 4) {
        std::fprintf(stderr, "usage: %s SCENE.toml VOXEL_SIZE OUT.raw\n", argv[0]);
        return 2;
    }
    try {
        // The scene at its first frame: [[points]] files read into puffs.
        const Scene file = load_scene(argv[1]);
        const Scene scene = scene_at_frame(file, file.animation.start);
        const double h = std::stod(argv[2]);
        const Medium medium(scene);
        V3d lo(1e30, 1e30, 1e30), hi(-1e30, -1e30, -1e30);
        for (const auto &s : medium.sources())
            if (const Box b = s->bounds(); !b.empty())
                for (int a = 0; a < 3; ++a) {
                    lo[a] = std::min(lo[a], b.lo[a]);
                    hi[a] = std::max(hi[a], b.hi[a]);
                }
        if (!(lo.x <= hi.x)) {
            std::fprintf(stderr, "error: %s has no density\n", argv[1]);
            return 2;
        }
        const int nx = int(std::ceil((hi.x - lo.x) / h)), ny = int(std::ceil((hi.y - lo.y) / h)),
                  nz = int(std::ceil((hi.z - lo.z) / h));
        std::vector<float> voxels(size_t(nx) * size_t(ny) * size_t(nz));
        tbb::parallel_for(0, nz * ny, [&](int row) {
            const int z = row / ny, y = row % ny;
            float *dst = &voxels[size_t(row) * size_t(nx)];
            for (int x0 = 0; x0 < nx; x0 += int(Medium::kMaxBatch)) {
                const size_t n = size_t(std::min(int(Medium::kMaxBatch), nx - x0));
                V3d p[Medium::kMaxBatch];
                for (size_t i = 0; i < n; ++i)
                    p[i] = lo + V3d((x0 + int(i) + 0.5) * h, (y + 0.5) * h, (z + 0.5) * h);
                medium.density_batch(p, n, dst + x0);
            }
        });
        std::ofstream(argv[3], std::ios::binary)
            .write(reinterpret_cast<const char *>(voxels.data()), std::streamsize(voxels.size() * sizeof(float)));
        std::printf("%d %d %d %.9g %.9g %.9g\n", nx, ny, nz, lo.x + 0.5 * h, lo.y + 0.5 * h, lo.z + 0.5 * h);
    } catch (const std::exception &e) {
        std::fprintf(stderr, "error: %s\n", e.what());
        return 1;
    }
}
