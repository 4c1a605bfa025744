// The OpenVDB reader: files written with OpenVDB's own API, meshed block by block, compared with the
// dense Marching Cubes of the same values read through OpenVDB's accessor.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>
#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetSphere.h>

#include "input_error.hpp"
#include "test_files.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/extract.hpp"
#include "warpcubes/mesh_blocks.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/read_volume.hpp"

using namespace warpcubes;
using warpcubes::testing::TempDir;

namespace {

class OpenVdb : public ::testing::Test {
protected:
    static void SetUpTestSuite() { openvdb::initialize(); }

    void write(const std::string& path, const openvdb::GridPtrVec& grids) {
        openvdb::io::File file(path);
        file.write(grids);
        file.close();
    }

    TempDir dir;
};

/// The grid's values over its active bounding box grown by one voxel, read voxel by voxel.
template <class GridT> Volume dense_copy(const GridT& grid) {
    const openvdb::CoordBBox box = grid.evalActiveVoxelBoundingBox();
    const openvdb::Coord lo = box.min() - openvdb::Coord(1);
    const std::array<std::size_t, 3> dims{std::size_t(box.dim()[0] + 2), std::size_t(box.dim()[1] + 2),
                                          std::size_t(box.dim()[2] + 2)};
    constexpr ScalarType type =
        std::is_same_v<typename GridT::ValueType, float> ? ScalarType::f32 : ScalarType::f64;
    Volume v(type, dims);
    auto* out = static_cast<typename GridT::ValueType*>(v.mutable_data());
    const auto acc = grid.getConstAccessor();
    for (std::size_t k = 0; k < dims[2]; ++k)
        for (std::size_t j = 0; j < dims[1]; ++j)
            for (std::size_t i = 0; i < dims[0]; ++i)
                *out++ = acc.getValue(lo + openvdb::Coord(int(i), int(j), int(k)));
    return v;
}

void expect_same_mesh(const Mesh& dense, const Mesh& blocks) {
    ASSERT_EQ(dense.vertex_count(), blocks.vertex_count());
    ASSERT_EQ(dense.triangle_count(), blocks.triangle_count());
    EXPECT_EQ(dense.triangles, blocks.triangles);
    EXPECT_EQ(dense.vertex_grid_edge, blocks.vertex_grid_edge);
    EXPECT_EQ(dense.positions, blocks.positions);
}

/// A torus narrow band set voxel by voxel: |sdf| < 3 voxels active, background 3 elsewhere.
openvdb::FloatGrid::Ptr torus_band(double major, double minor) {
    auto grid = openvdb::FloatGrid::create(3.0f);
    grid->setName("torus");
    auto acc = grid->getAccessor();
    const int r = int(major + minor + 4);
    for (int z = -int(minor) - 4; z <= int(minor) + 4; ++z)
        for (int y = -r; y <= r; ++y)
            for (int x = -r; x <= r; ++x) {
                const double q = std::sqrt(double(x) * x + double(y) * y) - major;
                const double d = std::sqrt(q * q + double(z) * z) - minor;
                if (std::abs(d) < 3.0) acc.setValue(openvdb::Coord(x + 7, y - 5, z + 300), float(d));
            }
    return grid;
}

} // namespace

TEST_F(OpenVdb, SparseSphereNarrowBandEqualsDenseAndSkipsBlocks) {
    // Radius 60 world units, voxel 0.5: radius 120 voxels, half width 3 voxels.
    auto sphere =
        openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(60.0f, {10.0f, -20.0f, 5.0f}, 0.5f, 3.0f);
    sphere->setName("ls_sphere");
    const std::string path = dir.file("sphere.vdb");
    write(path, {sphere});

    const BlockVolume bv = read_openvdb(path);
    EXPECT_EQ(bv.default_iso, 0.0);
    const Volume dense = dense_copy(*sphere);
    EXPECT_EQ(bv.source.dims, dense.dims());
    ExtractOptions options;
    BlockStats stats;
    const Mesh blocks = marching_cubes_blocks(bv.source, options, 32, &stats);
    const Mesh reference = marching_cubes(dense, options);
    ASSERT_GT(reference.triangle_count(), 100000u);
    expect_same_mesh(reference, blocks);
    // Blocks whose samples have values on both sides of iso, by brute force over the dense copy: the
    // reader must propose each of them (else the meshes would differ) and not many more.
    std::size_t crossing = 0;
    const auto n = dense.dims();
    for (std::size_t bz = 0; bz * 32 < n[2] - 1; ++bz)
        for (std::size_t by = 0; by * 32 < n[1] - 1; ++by)
            for (std::size_t bx = 0; bx * 32 < n[0] - 1; ++bx) {
                bool in = false, out = false;
                for (std::size_t k = bz * 32; k <= std::min(n[2] - 1, bz * 32 + 32); ++k)
                    for (std::size_t j = by * 32; j <= std::min(n[1] - 1, by * 32 + 32); ++j)
                        for (std::size_t i = bx * 32; i <= std::min(n[0] - 1, bx * 32 + 32); ++i)
                            (dense.value(i, j, k) >= 0.0 ? in : out) = true;
                crossing += in && out;
            }
    EXPECT_EQ(stats.blocks_total, 512u);
    EXPECT_GE(stats.blocks_meshed, crossing);
    EXPECT_LE(double(stats.blocks_meshed), 1.25 * double(crossing));
    EXPECT_LT(stats.blocks_meshed, 350u);

    // World placement: voxel centres at index * 0.5; the sphere's points are 60 from its centre.
    EXPECT_EQ(bv.spacing, (std::array<double, 3>{0.5, 0.5, 0.5}));
    const openvdb::Coord lo = sphere->evalActiveVoxelBoundingBox().min() - openvdb::Coord(1);
    for (int a = 0; a < 3; ++a) EXPECT_DOUBLE_EQ(bv.origin[a], 0.5 * lo[a]);
    PipelineOptions po;
    po.warp = false;
    const PipelineResult r = mesh_isosurface(bv, po);
    double worst = 0;
    const double centre[3] = {10, -20, 5};
    for (std::size_t v = 0; v < r.mesh.vertex_count(); ++v) {
        double d2 = 0;
        for (int a = 0; a < 3; ++a) d2 += std::pow(r.mesh.positions[3 * v + a] - centre[a], 2);
        worst = std::max(worst, std::abs(std::sqrt(d2) - 60.0));
    }
    EXPECT_LT(worst, 0.05);
}

TEST_F(OpenVdb, TorusBandWarpsToTheBound) {
    const auto torus = torus_band(40, 12);
    const std::string path = dir.file("torus.vdb");
    write(path, {torus});
    const BlockVolume bv = read_openvdb(path, "torus");
    const Volume dense = dense_copy(*torus);
    ExtractOptions options;
    options.iso = 0.5;
    expect_same_mesh(marching_cubes(dense, options), marching_cubes_blocks(bv.source, options, 16));
    options.topology = Topology::mc33;
    const Mesh mc33_dense = marching_cubes(dense, options);
    const Mesh mc33_blocks = marching_cubes_blocks(bv.source, options, 16);
    EXPECT_EQ(mc33_dense.triangles, mc33_blocks.triangles);

    PipelineOptions po;
    po.extract.iso = 0.5;
    const PipelineResult r = mesh_isosurface(bv, po);
    EXPECT_TRUE(r.warped);
    EXPECT_LE(r.quality.B_max, 1.5);
    EXPECT_TRUE(r.quality.manifold);
    EXPECT_TRUE(r.quality.closed);
}

TEST_F(OpenVdb, DenseFogVolumeAndDoubleGrid) {
    auto fog = openvdb::FloatGrid::create(0.0f);
    fog->setName("density");
    fog->setGridClass(openvdb::GRID_FOG_VOLUME);
    auto dgrid = openvdb::DoubleGrid::create(0.0);
    dgrid->setName("density64");
    auto fa = fog->getAccessor();
    auto da = dgrid->getAccessor();
    for (int z = 0; z < 40; ++z)
        for (int y = 0; y < 35; ++y)
            for (int x = 0; x < 30; ++x) {
                const double v = std::sin(0.3 * x) * std::cos(0.25 * y) + 0.3 * std::sin(0.2 * z) + 1.0;
                fa.setValue({x - 100, y, z}, float(v));
                da.setValue({x - 100, y, z}, v);
            }
    fog->setTransform(openvdb::math::Transform::createLinearTransform(2.0));
    const std::string path = dir.file("fog.vdb");
    write(path, {fog, dgrid});
    const BlockVolume f = read_openvdb(path);
    EXPECT_NE(f.description.find("density"), std::string::npos);
    EXPECT_EQ(f.source.dims, (std::array<std::size_t, 3>{32, 37, 42}));
    EXPECT_EQ(f.origin, (std::array<double, 3>{-202.0, -2.0, -2.0}));
    const Volume dense = dense_copy(*fog);
    ExtractOptions options;
    options.iso = f.default_iso;
    EXPECT_GT(options.iso, 0.2);
    expect_same_mesh(marching_cubes(dense, options), marching_cubes_blocks(f.source, options, 8));

    const BlockVolume d = read_openvdb(path, "density64");
    EXPECT_EQ(d.source.read_box({0, 0, 0}, {2, 2, 2}).type(), ScalarType::f64);
    expect_same_mesh(marching_cubes(dense_copy(*dgrid), options),
                     marching_cubes_blocks(d.source, options, 8));
    // read_volume densifies the same values.
    const Volume whole = read_volume(path);
    EXPECT_EQ(whole.dims(), dense.dims());
    EXPECT_EQ(0, std::memcmp(whole.data(), dense.data(), dense.byte_size()));
}

TEST_F(OpenVdb, GridNamesAndErrors) {
    auto labels = openvdb::Int32Grid::create(0);
    labels->setName("labels");
    labels->tree().setValue({1, 2, 3}, 5);
    auto a = openvdb::FloatGrid::create(1.0f);
    a->setName("first");
    a->tree().setValue({0, 0, 0}, -1.0f);
    auto b = openvdb::FloatGrid::create(1.0f);
    b->setName("second");
    b->tree().setValue({5, 5, 5}, -1.0f);
    b->tree().setValue({6, 5, 5}, -1.0f);
    const std::string path = dir.file("named.vdb");
    write(path, {labels, a, b});
    EXPECT_NE(read_openvdb(path).description.find("grid first"), std::string::npos);
    EXPECT_EQ(read_openvdb(path, "second").source.dims, (std::array<std::size_t, 3>{4, 3, 3}));
    const std::string missing = warpcubes::testing::input_error(path, [&] { read_openvdb(path, "nope"); });
    EXPECT_NE(missing.find("no grid named 'nope'"), std::string::npos) << missing;
    EXPECT_NE(missing.find("'second'"), std::string::npos) << missing;
    EXPECT_INPUT_ERROR(path, read_openvdb(path, "labels"), "only float and double grids");

    auto scaled = a->deepCopy();
    scaled->setTransform(openvdb::math::Transform::Ptr(new openvdb::math::Transform(
        openvdb::math::MapBase::Ptr(new openvdb::math::ScaleMap({1.0, 2.0, 1.0})))));
    const std::string nonuniform = dir.file("nonuniform.vdb");
    write(nonuniform, {scaled});
    EXPECT_INPUT_ERROR(nonuniform, read_openvdb(nonuniform), "non-uniform voxel size");

    auto rotated = a->deepCopy();
    rotated->transform().preRotate(0.3, openvdb::math::Z_AXIS);
    const std::string turned = dir.file("rotated.vdb");
    write(turned, {rotated});
    EXPECT_INPUT_ERROR(turned, read_openvdb(turned), "rotated or sheared");

    const std::string empty = dir.file("empty.vdb");
    write(empty, {openvdb::FloatGrid::create(0.0f)});
    EXPECT_INPUT_ERROR(empty, read_openvdb(empty), "no active voxels");

    const std::string garbage = dir.file("garbage.vdb");
    warpcubes::testing::write_file(garbage, "this is not a vdb file, just text\n");
    EXPECT_INPUT_ERROR(garbage, read_openvdb(garbage), "not an OpenVDB file");

    // A real file cut short.
    std::ifstream in(path, std::ios::binary);
    std::stringstream bytes;
    bytes << in.rdbuf();
    const std::string cut = dir.file("cut.vdb");
    warpcubes::testing::write_file(cut, bytes.str().substr(0, bytes.str().size() / 2));
    EXPECT_INPUT_ERROR(cut, read_openvdb(cut, "second"), "");
}

std::size_t threads_in_this_process() {
    std::size_t n = 0;
    for (const auto& task : std::filesystem::directory_iterator("/proc/self/task")) n += task.exists();
    return n;
}

/// The thread count once it has not changed for 20 ms (at most 2 s): a thread that was joined can
/// stay listed for a moment while the kernel ends it.
std::size_t settled_thread_count() {
    std::size_t n = threads_in_this_process();
    for (int i = 0; i < 100; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        const std::size_t now = threads_in_this_process();
        if (now == n) break;
        n = now;
    }
    return n;
}

void some_parallel_work() {
    std::atomic<long> sum{0};
    tbb::parallel_for(0, 20000, [&](int k) { sum += k; });
    ASSERT_EQ(sum.load(), 20000L * 19999 / 2);
}

/// Every sample of the volume, in x-fastest order.
std::vector<float> all_samples(const BlockVolume& v) {
    const Volume box = v.source.read_box({0, 0, 0}, v.source.dims);
    const float* f = static_cast<const float*>(box.data());
    return std::vector<float>(f, f + box.sample_count());
}

TEST_F(OpenVdb, TbbWorkersAreJoinedBeforeTheReaderForks) {
    // A child forked while TBB's workers linger after parallel work of this process inherits a
    // scheduler whose workers do not exist there, and OpenVDB's first parallel_for in it can wait
    // for them forever (a test run once ended so: "did not finish reading this file in 60 s").
    // So no worker may be left when the reader has forked. Threads that are not TBB's (OpenVDB's
    // logging library keeps four) are counted once TBB's are joined here.
    {
        tbb::task_scheduler_handle handle{tbb::attach{}};
        ASSERT_TRUE(tbb::finalize(handle, std::nothrow));
    }
    const std::size_t threads_not_tbb = settled_thread_count();
    auto sphere = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(8.0f, {0, 0, 0}, 1.0f, 3.0f);
    const std::string path = dir.file("ball.vdb");
    write(path, {sphere});
    const std::vector<float> expected = all_samples(read_openvdb(path));
    ASSERT_FALSE(expected.empty());
    for (int round = 0; round < 40; ++round) {
        some_parallel_work();
        if (round == 0 && std::thread::hardware_concurrency() > 1) {
            ASSERT_GT(threads_in_this_process(), threads_not_tbb)
                << "TBB started no workers: nothing is tested";
        }
        EXPECT_EQ(all_samples(read_openvdb(path)), expected) << "round " << round;
        EXPECT_EQ(settled_thread_count(), threads_not_tbb) << "round " << round;
    }
    // While a task arena is alive, or from inside a TBB task, TBB's workers cannot be joined: the
    // file is then read in this process, to the same samples, and what OpenVDB finds wrong is still
    // an input error.
    tbb::task_arena arena(2);
    arena.execute(some_parallel_work);
    EXPECT_EQ(all_samples(read_openvdb(path)), expected);
    tbb::parallel_for(0, 1, [&](int) { EXPECT_EQ(all_samples(read_openvdb(path)), expected); });
    // OpenVDB's own complaint (not the layout check's, which comes before either path).
    EXPECT_INPUT_ERROR(path, read_openvdb(path, "nope"), "no grid named 'nope'");
}

TEST_F(OpenVdb, CommandLine) {
    auto sphere = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(20.0f, {0, 0, 0}, 1.0f, 3.0f);
    const std::string path = dir.file("ball.vdb"), out = dir.file("ball.ply"), stats = dir.file("ball.json");
    write(path, {sphere});
    const std::string cmd = std::string(WARPCUBES_CLI) + " extract " + path + " -o " + out + " --stats " +
                            stats + " --quiet --flip";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    std::ifstream s(stats);
    std::stringstream text;
    text << s.rdbuf();
    EXPECT_NE(text.str().find("\"warped\": true"), std::string::npos);
    EXPECT_NE(text.str().find("\"b_max\": 1."), std::string::npos) << text.str();
    const std::string normals =
        std::string(WARPCUBES_CLI) + " extract " + path + " --normals --quiet 2>/dev/null";
    EXPECT_EQ(WEXITSTATUS(std::system(normals.c_str())), 2);
}
