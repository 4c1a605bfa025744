// marching_cubes_blocks: block meshes merged by global grid edge equal the dense Marching Cubes mesh.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "test_volumes.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/extract.hpp"
#include "warpcubes/mesh_blocks.hpp"

using namespace warpcubes;
using warpcubes::testing::gaussian_blobs;
using warpcubes::testing::white_noise;

namespace {

using Index3 = std::array<std::size_t, 3>;

/// A source that copies boxes out of a dense volume, counting the samples it hands out.
struct DenseSource {
    const Volume* volume;
    std::shared_ptr<std::atomic<std::size_t>> samples_read = std::make_shared<std::atomic<std::size_t>>(0);

    BlockSource source() const {
        BlockSource s;
        s.dims = volume->dims();
        const Volume* v = volume;
        auto counter = samples_read;
        s.read_box = [v, counter](const Index3& first, const Index3& count) {
            Volume box(ScalarType::f64, count);
            double* out = static_cast<double*>(box.mutable_data());
            for (std::size_t k = 0; k < count[2]; ++k)
                for (std::size_t j = 0; j < count[1]; ++j)
                    for (std::size_t i = 0; i < count[0]; ++i)
                        *out++ = v->value(first[0] + i, first[1] + j, first[2] + k);
            *counter += box.sample_count();
            return box;
        };
        return s;
    }
};

/// Blocks whose samples (overlap included) have values on both sides of iso, found by brute force.
std::vector<Index3> crossing_blocks(const Volume& v, std::size_t b, double iso) {
    const Index3 n = v.dims();
    std::vector<Index3> out;
    for (std::size_t bz = 0; bz * b < n[2] - 1; ++bz)
        for (std::size_t by = 0; by * b < n[1] - 1; ++by)
            for (std::size_t bx = 0; bx * b < n[0] - 1; ++bx) {
                bool in = false, outside = false;
                for (std::size_t k = bz * b; k <= std::min(n[2] - 1, bz * b + b); ++k)
                    for (std::size_t j = by * b; j <= std::min(n[1] - 1, by * b + b); ++j)
                        for (std::size_t i = bx * b; i <= std::min(n[0] - 1, bx * b + b); ++i)
                            (v.value(i, j, k) >= iso ? in : outside) = true;
                if (in && outside) out.push_back({bx, by, bz});
            }
    return out;
}

/// Exact equality of everything but positions; positions within `tolerance` (0: bit for bit).
void expect_same_mesh(const Mesh& dense, const Mesh& blocks, double tolerance) {
    ASSERT_EQ(dense.vertex_count(), blocks.vertex_count());
    ASSERT_EQ(dense.triangle_count(), blocks.triangle_count());
    EXPECT_EQ(dense.triangles, blocks.triangles);
    EXPECT_EQ(dense.vertex_grid_edge, blocks.vertex_grid_edge);
    double worst = 0;
    for (std::size_t n = 0; n < dense.positions.size(); ++n)
        worst = std::max(worst, std::abs(double(dense.positions[n]) - double(blocks.positions[n])));
    EXPECT_LE(worst, tolerance);
}

} // namespace

TEST(MeshBlocks, EqualsDenseMarchingCubesForEveryBlockSize) {
    const Volume v = gaussian_blobs(11, {37, 29, 41}, 9);
    ExtractOptions options;
    options.threads = 2;
    const Mesh dense = marching_cubes(v, options);
    ASSERT_GT(dense.triangle_count(), 1000u);
    const DenseSource src{&v};
    for (std::size_t b : {1, 2, 3, 5, 8, 13, 32, 64}) {
        SCOPED_TRACE("block " + std::to_string(b));
        BlockStats stats;
        const Mesh blocks = marching_cubes_blocks(src.source(), options, b, &stats);
        expect_same_mesh(dense, blocks, 0.0);
        EXPECT_EQ(stats.blocks_total, ((36 + b - 1) / b) * ((28 + b - 1) / b) * ((40 + b - 1) / b));
        EXPECT_EQ(stats.blocks_meshed, stats.blocks_total);
    }
}

TEST(MeshBlocks, FlippedOrientationAndIntegerSamplesOnTheIsoValue) {
    // u8 samples with iso equal to a sample value put vertices on grid corners (t = 0).
    const Volume f = gaussian_blobs(11, {20, 26, 23}, 9);
    const Volume v = warpcubes::testing::quantize_u8(f, 100.0, 100.0);
    ExtractOptions options;
    options.iso = 100.0;
    options.normals_toward_increasing = true;
    const Mesh dense = marching_cubes(v, options);
    ASSERT_GT(dense.triangle_count(), 100u);
    const DenseSource src{&v};
    expect_same_mesh(dense, marching_cubes_blocks(src.source(), options, 7), 0.0);
}

TEST(MeshBlocks, Mc33WithInteriorVerticesOnNoise) {
    const Volume v = white_noise(3, {19, 17, 21});
    ExtractOptions options;
    options.topology = Topology::mc33;
    const Mesh dense = marching_cubes(v, options);
    std::size_t interior = 0;
    for (std::uint64_t e : dense.vertex_grid_edge) interior += e == no_grid_edge;
    ASSERT_GT(interior, 10u);
    const DenseSource src{&v};
    for (std::size_t b : {2, 5, 32}) {
        SCOPED_TRACE("block " + std::to_string(b));
        expect_same_mesh(dense, marching_cubes_blocks(src.source(), options, b), 1e-5);
    }
}

TEST(MeshBlocks, SkippedBlocksAreNeverRead) {
    // One small sphere in a large grid: only the blocks around it are read.
    const Volume v = warpcubes::testing::float_volume({97, 97, 97}, [](double x, double y, double z) {
        return 9.0 - std::sqrt((x - 30) * (x - 30) + (y - 41) * (y - 41) + (z - 52) * (z - 52));
    });
    ExtractOptions options;
    const Mesh dense = marching_cubes(v, options);
    DenseSource src{&v};
    BlockSource s = src.source();
    std::size_t asked_block = 0;
    s.candidate_blocks = [&](std::size_t b, double iso) {
        asked_block = b;
        return crossing_blocks(v, b, iso);
    };
    BlockStats stats;
    expect_same_mesh(dense, marching_cubes_blocks(s, options, 16, &stats), 0.0);
    EXPECT_EQ(asked_block, 16u);
    EXPECT_EQ(stats.blocks_total, 216u);
    // The sphere spans samples [21, 39] x [32, 50] x [43, 61]: at most 2 x 3 x 2 blocks of 16 cubes.
    EXPECT_GE(stats.blocks_meshed, 1u);
    EXPECT_LE(stats.blocks_meshed, 12u);
    EXPECT_LE(*src.samples_read, 12u * 17 * 17 * 17);
}

TEST(MeshBlocks, RejectsWrongBoxSizeAndNormals) {
    const Volume v = gaussian_blobs(1, {10, 10, 10}, 3);
    BlockSource s = DenseSource{&v}.source();
    s.read_box = [](const Index3&, const Index3&) { return Volume(ScalarType::f32, {3, 3, 3}); };
    EXPECT_THROW(marching_cubes_blocks(s, ExtractOptions{}, 4), RuntimeError);
    ExtractOptions normals;
    normals.compute_normals = true;
    EXPECT_THROW(marching_cubes_blocks(DenseSource{&v}.source(), normals, 4), InputError);
}
