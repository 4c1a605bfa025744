// OpenVDB grids as sparse block volumes. OpenVDB's reader is not safe on damaged files (fuzzing
// found it overflowing a buffer, allocating what a header claims, and looping over counts it read),
// so it runs in a child process: the child reads the file with OpenVDB, through a stream that throws
// at its first failed read, after the layout has been checked here, and passes the grid back as plain
// arrays (its leaves and its tiles). A child that dies or hangs is an error message. TBB's workers
// are joined before the fork (tbb_workers_joined); only while another thread keeps TBB busy does
// OpenVDB read the file in this process.
//
// The sample grid is the active voxel bounding box grown by one voxel on every side, so that a
// surface reaching the active voxels closes in the background. Voxel (x, y, z) of the grid is sample
// (x, y, z) - (bbox.min - 1). Which blocks can hold the surface is decided from the tree's nodes: a
// leaf by the values of its 512 voxels, a tile by its value, everywhere else the background value.
#include "file_util.hpp"
#include "isolated_call.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/read_volume.hpp"

#ifdef WARPCUBES_HAVE_OPENVDB
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <type_traits>
#include <unordered_map>
#include <utility>
#include <vector>

#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/version.h>
#include <openvdb/io/Archive.h>
#include <openvdb/io/File.h>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/io/io.h>
#include <openvdb/openvdb.h>
#endif

namespace warpcubes {

#ifdef WARPCUBES_HAVE_OPENVDB
namespace {

using detail::quote_text;
using detail::throw_input_error;
using Index3 = std::array<std::size_t, 3>;
using Coord3 = std::array<std::int32_t, 3>;

/// The first line of an exception message, for a one-line error.
std::string first_line(const char* what) {
    std::string s(what ? what : "");
    const std::size_t nl = s.find_first_of("\r\n");
    if (nl != std::string::npos) s.resize(nl);
    return s;
}

struct Coord3Hash {
    std::size_t operator()(const Coord3& c) const {
        std::uint64_t h = std::uint32_t(c[0]);
        h = h * 0x9e3779b97f4a7c15ull ^ std::uint32_t(c[1]);
        h = h * 0x9e3779b97f4a7c15ull ^ std::uint32_t(c[2]);
        return std::size_t(h ^ (h >> 29));
    }
};

/// Edges of the nodes of OpenVDB's standard 5-4-3 tree: leaves hold 8^3 voxels; tiles of the two
/// internal levels and of the root cover 8^3, 128^3 and 4096^3 voxels.
constexpr int leaf_edge = 8;
constexpr int tile_edges[3] = {8, 128, 4096};

Coord3 aligned(const Coord3& c, int edge) {
    const std::int32_t mask = ~std::int32_t(edge - 1);
    return {c[0] & mask, c[1] & mask, c[2] & mask};
}

/// A float or double grid as plain arrays: the leaves (origin, 512 values, x slowest as in OpenVDB,
/// active mask) and the tiles (origin, edge, value, active) that differ from the background.
template <class T> struct SparseGrid {
    T background{};
    bool level_set = false;
    std::array<double, 3> voxel_size{}, translation{};
    std::vector<Coord3> leaf_origins;
    std::vector<T> leaf_values;             // 512 per leaf
    std::vector<std::uint64_t> leaf_active; // 8 words per leaf
    struct Tile {
        Coord3 origin;
        int edge;
        T value;
        bool active;
    };
    std::vector<Tile> tiles;
    std::unordered_map<Coord3, std::uint32_t, Coord3Hash> leaf_at;
    std::unordered_map<Coord3, std::uint32_t, Coord3Hash> tile_at[3];

    void index() {
        for (std::uint32_t n = 0; n < leaf_origins.size(); ++n) leaf_at.emplace(leaf_origins[n], n);
        for (std::uint32_t n = 0; n < tiles.size(); ++n)
            for (int level = 0; level < 3; ++level)
                if (tiles[n].edge == tile_edges[level]) tile_at[level].emplace(tiles[n].origin, n);
    }

    /// The values at c, c + (1, 0, 0), ... within c's leaf-sized cell: `values` (with x stride 64, as
    /// OpenVDB lays out a leaf) when a leaf holds them, otherwise null and every value is `constant`.
    void cell(const Coord3& c, const T*& values, T& constant) const {
        const Coord3 o = aligned(c, leaf_edge);
        const auto leaf = leaf_at.find(o);
        if (leaf != leaf_at.end()) {
            const int offset = ((c[0] - o[0]) << 6) | ((c[1] - o[1]) << 3) | (c[2] - o[2]);
            values = leaf_values.data() + std::size_t(leaf->second) * 512 + std::size_t(offset);
            return;
        }
        values = nullptr;
        constant = background;
        for (int level = 0; level < 3; ++level) {
            const auto tile = tile_at[level].find(aligned(c, tile_edges[level]));
            if (tile != tile_at[level].end()) {
                constant = tiles[tile->second].value;
                return;
            }
        }
    }
};

/// The grid as the child process passes it back.
template <class T> void pack_grid(const SparseGrid<T>& g, detail::Packer& out) {
    out.u64(g.level_set);
    out.f64(double(g.background));
    for (int a = 0; a < 3; ++a) {
        out.f64(g.voxel_size[a]);
        out.f64(g.translation[a]);
    }
    out.u64(g.leaf_origins.size());
    out.bytes(g.leaf_origins.data(), g.leaf_origins.size() * sizeof(Coord3));
    out.bytes(g.leaf_active.data(), g.leaf_active.size() * sizeof(std::uint64_t));
    out.bytes(g.leaf_values.data(), g.leaf_values.size() * sizeof(T));
    out.u64(g.tiles.size());
    for (const auto& t : g.tiles) {
        out.bytes(t.origin.data(), sizeof(Coord3));
        out.u64(std::uint64_t(t.edge));
        out.f64(double(t.value));
        out.u64(t.active);
    }
}

template <class T> SparseGrid<T> unpack_grid(detail::Unpacker& in) {
    SparseGrid<T> g;
    g.level_set = in.u64() != 0;
    g.background = T(in.f64());
    for (int a = 0; a < 3; ++a) {
        g.voxel_size[a] = in.f64();
        g.translation[a] = in.f64();
    }
    const std::uint64_t leaves = in.u64();
    g.leaf_origins.resize(leaves);
    in.bytes(g.leaf_origins.data(), leaves * sizeof(Coord3));
    g.leaf_active.resize(leaves * 8);
    in.bytes(g.leaf_active.data(), g.leaf_active.size() * sizeof(std::uint64_t));
    g.leaf_values.resize(leaves * 512);
    in.bytes(g.leaf_values.data(), g.leaf_values.size() * sizeof(T));
    const std::uint64_t tiles = in.u64();
    for (std::uint64_t n = 0; n < tiles; ++n) {
        typename SparseGrid<T>::Tile t;
        in.bytes(t.origin.data(), sizeof(Coord3));
        t.edge = int(in.u64());
        t.value = T(in.f64());
        t.active = in.u64() != 0;
        g.tiles.push_back(t);
    }
    if (!in.done()) throw RuntimeError("internal error: a bad grid from the OpenVDB child process");
    g.index();
    return g;
}

/// Per block: which sides of iso its nodes have, and how many of its samples lie in nodes that are
/// entirely on the side opposite to the background.
struct BlockMarks {
    bool mixed = false;
    bool opposite = false;
    std::uint64_t opposite_samples = 0;
};

template <class T> class VdbBlocks {
public:
    VdbBlocks(std::shared_ptr<const SparseGrid<T>> grid, Coord3 lo, Index3 dims)
        : grid_(std::move(grid)), lo_(lo), dims_(dims) {}

    Volume read_box(const Index3& first, const Index3& count) const {
        constexpr ScalarType type = std::is_same_v<T, float> ? ScalarType::f32 : ScalarType::f64;
        Volume box(type, count);
        T* out = static_cast<T*>(box.mutable_data());
        Coord3 c;
        for (std::size_t k = 0; k < count[2]; ++k) {
            c[2] = lo_[2] + std::int32_t(first[2] + k);
            for (std::size_t j = 0; j < count[1]; ++j) {
                c[1] = lo_[1] + std::int32_t(first[1] + j);
                // One lookup per leaf-sized cell along the row.
                for (std::size_t i = 0; i < count[0];) {
                    c[0] = lo_[0] + std::int32_t(first[0] + i);
                    const std::size_t run = std::min<std::size_t>(
                        count[0] - i, std::size_t(leaf_edge - (c[0] & (leaf_edge - 1))));
                    const T* values = nullptr;
                    T constant{};
                    grid_->cell(c, values, constant);
                    for (std::size_t r = 0; r < run; ++r) *out++ = values ? values[r * 64] : constant;
                    i += run;
                }
            }
        }
        return box;
    }

    std::vector<Index3> candidate_blocks(std::size_t b, double iso) const {
        for (int a = 0; a < 3; ++a) nb_[a] = (dims_[a] - 2) / b + 1;
        marks_.clear();
        const SparseGrid<T>& g = *grid_;
        const bool bg_inside = double(g.background) >= iso;
        auto side = [&](T v) { return double(v) >= iso; }; // NaN: outside
        for (std::size_t n = 0; n < g.leaf_origins.size(); ++n) {
            const T* v = g.leaf_values.data() + n * 512;
            bool opposite = false, same = false;
            for (int i = 0; i < 512; ++i) (side(v[i]) != bg_inside ? opposite : same) = true;
            if (opposite) mark(g.leaf_origins[n], leaf_edge, b, same);
        }
        for (const auto& t : g.tiles)
            if (side(t.value) != bg_inside) mark(t.origin, t.edge, b, false);
        std::vector<Index3> blocks;
        for (const auto& [key, m] : marks_) {
            const Index3 bc{key % nb_[0], (key / nb_[0]) % nb_[1], key / (nb_[0] * nb_[1])};
            std::uint64_t region = 1;
            for (int a = 0; a < 3; ++a) region *= std::min(dims_[a] - 1, bc[a] * b + b) - bc[a] * b + 1;
            if (m.mixed || (m.opposite && m.opposite_samples < region)) blocks.push_back(bc);
        }
        return blocks;
    }

private:
    /// Records a node (origin, edge) whose samples are all opposite to the background (`mixed`
    /// false) or on both sides.
    void mark(const Coord3& origin, int edge, std::size_t b, bool mixed) const {
        std::int64_t s0[3], s1[3];
        for (int a = 0; a < 3; ++a) {
            s0[a] = std::max<std::int64_t>(0, std::int64_t(origin[a]) - lo_[a]);
            s1[a] = std::min<std::int64_t>(std::int64_t(dims_[a]) - 1,
                                           std::int64_t(origin[a]) + edge - 1 - lo_[a]);
            if (s0[a] > s1[a]) return;
        }
        std::size_t b0[3], b1[3];
        for (int a = 0; a < 3; ++a) {
            // Block c reads samples [c b, c b + b]: a sample on a block face belongs to two blocks.
            const std::size_t lo = std::size_t(s0[a]), hi = std::size_t(s1[a]);
            b0[a] = lo <= b ? 0 : (lo - 1) / b;
            b1[a] = std::min(nb_[a] - 1, hi / b);
        }
        for (std::size_t z = b0[2]; z <= b1[2]; ++z)
            for (std::size_t y = b0[1]; y <= b1[1]; ++y)
                for (std::size_t x = b0[0]; x <= b1[0]; ++x) {
                    BlockMarks& m = marks_[x + nb_[0] * (y + nb_[1] * z)];
                    m.opposite = true;
                    if (mixed) {
                        m.mixed = true;
                        continue;
                    }
                    const std::size_t c[3] = {x, y, z};
                    std::uint64_t inside = 1;
                    for (int a = 0; a < 3; ++a) {
                        const std::int64_t lo = std::max<std::int64_t>(s0[a], std::int64_t(c[a] * b));
                        const std::int64_t hi = std::min<std::int64_t>(s1[a], std::int64_t(c[a] * b + b));
                        inside *= std::uint64_t(hi - lo + 1);
                    }
                    m.opposite_samples += inside;
                }
    }

    std::shared_ptr<const SparseGrid<T>> grid_;
    Coord3 lo_;
    Index3 dims_;
    mutable Index3 nb_{};
    mutable std::unordered_map<std::uint64_t, BlockMarks> marks_;
};

/// The voxel size and translation of an axis-aligned, uniformly scaled linear transform.
void placement(const std::string& path, const openvdb::math::Transform& xf, std::array<double, 3>& voxel_size,
               std::array<double, 3>& translation) {
    if (!xf.isLinear()) throw_input_error(path, "unsupported transform '" + xf.mapType() + "' (not linear)");
    const openvdb::Mat4d m = xf.baseMap()->getAffineMap()->getMat4();
    const double scale = std::abs(m(0, 0));
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
            if (!std::isfinite(m(r, c)) || !std::isfinite(m(3, c)))
                throw_input_error(path, "the transform is not finite");
            if (r != c && std::abs(m(r, c)) > 1e-9 * scale)
                throw_input_error(path, "unsupported transform: rotated or sheared voxel axes");
        }
    for (int a = 0; a < 3; ++a) {
        if (!(std::abs(m(a, a)) > 0) || std::abs(std::abs(m(a, a)) - scale) > 1e-9 * scale) {
            throw_input_error(path, "unsupported transform: non-uniform voxel size (" +
                                        std::to_string(m(0, 0)) + ", " + std::to_string(m(1, 1)) + ", " +
                                        std::to_string(m(2, 2)) + ")");
        }
        voxel_size[a] = m(a, a);
        translation[a] = m(3, a);
    }
}

/// In the child process: the grid's leaves and tiles, copied out of OpenVDB's tree.
template <class GridT>
SparseGrid<typename GridT::ValueType> copy_grid(const std::string& path, const GridT& grid) {
    using T = typename GridT::ValueType;
    SparseGrid<T> g;
    const auto& tree = grid.tree();
    g.background = tree.background();
    g.level_set = grid.getGridClass() == openvdb::GRID_LEVEL_SET;
    placement(path, grid.transform(), g.voxel_size, g.translation);
    for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
        const openvdb::Coord o = leaf->origin();
        g.leaf_origins.push_back({o[0], o[1], o[2]});
        const T* v = leaf->buffer().data();
        g.leaf_values.insert(g.leaf_values.end(), v, v + 512);
        for (openvdb::Index w = 0; w < 8; ++w)
            g.leaf_active.push_back(leaf->getValueMask().template getWord<openvdb::Index64>(w));
    }
    auto tile = tree.cbeginValueAll();
    tile.setMaxDepth(tile.getLeafDepth() - 1);
    for (; tile; ++tile) {
        const T value = *tile;
        const bool active = tile.isValueOn();
        if (!active && std::memcmp(&value, &g.background, sizeof(T)) == 0) continue;
        openvdb::CoordBBox box;
        tile.getBoundingBox(box);
        const int edge = box.dim()[0];
        if (edge != tile_edges[0] && edge != tile_edges[1] && edge != tile_edges[2])
            throw_input_error(path,
                              "unsupported tree layout (a tile of " + std::to_string(edge) + " voxels)");
        g.tiles.push_back({{box.min()[0], box.min()[1], box.min()[2]}, edge, value, active});
    }
    return g;
}

/// In this process: the block volume of a grid passed back by the child.
template <class T>
BlockVolume block_volume(const std::string& path, const std::string& name, SparseGrid<T> grid) {
    // Active voxels: the leaves' active masks and the active tiles.
    std::int64_t lo[3] = {INT64_MAX, INT64_MAX, INT64_MAX}, hi[3] = {INT64_MIN, INT64_MIN, INT64_MIN};
    double low = INFINITY, high = -INFINITY;
    auto active_value = [&](T v) {
        if (!std::isfinite(double(v))) return;
        low = std::min(low, double(v));
        high = std::max(high, double(v));
    };
    for (std::size_t n = 0; n < grid.leaf_origins.size(); ++n)
        for (int i = 0; i < 512; ++i) {
            if (!(grid.leaf_active[n * 8 + i / 64] >> (i % 64) & 1)) continue;
            const Coord3& o = grid.leaf_origins[n];
            const std::int64_t c[3] = {o[0] + (i >> 6), o[1] + (i >> 3 & 7), o[2] + (i & 7)};
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], c[a]);
                hi[a] = std::max(hi[a], c[a]);
            }
            active_value(grid.leaf_values[n * 512 + std::size_t(i)]);
        }
    for (const auto& t : grid.tiles) {
        if (!t.active) continue;
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min<std::int64_t>(lo[a], t.origin[a]);
            hi[a] = std::max<std::int64_t>(hi[a], std::int64_t(t.origin[a]) + t.edge - 1);
        }
        active_value(t.value);
    }
    if (lo[0] > hi[0]) throw_input_error(path, "grid " + quote_text(name) + " has no active voxels");
    Index3 dims{};
    Coord3 first{};
    std::size_t samples = 1;
    for (int a = 0; a < 3; ++a) {
        if (lo[a] - 1 < INT32_MIN || hi[a] + 1 > INT32_MAX)
            throw_input_error(path, "grid " + quote_text(name) + ": active bounding box is too large");
        first[a] = std::int32_t(lo[a] - 1);
        dims[a] = std::size_t(hi[a] - lo[a] + 3);
        if (!detail::checked_mul(samples, dims[a], samples) || samples > (std::size_t{1} << 58))
            throw_input_error(path, "grid " + quote_text(name) + ": active bounding box is too large");
    }
    BlockVolume out;
    for (int a = 0; a < 3; ++a) {
        out.spacing[a] = grid.voxel_size[a];
        out.origin[a] = grid.translation[a] + double(first[a]) * grid.voxel_size[a];
    }
    detail::check_geometry(
        path, {std::abs(out.spacing[0]), std::abs(out.spacing[1]), std::abs(out.spacing[2])}, out.origin);
    out.default_iso = grid.level_set ? 0.0 : (std::isfinite(low) ? (low + high) / 2 : 0.0);
    out.description = path + " grid " + name;
    out.source.dims = dims;
    const auto blocks =
        std::make_shared<VdbBlocks<T>>(std::make_shared<const SparseGrid<T>>(std::move(grid)), first, dims);
    out.source.read_box = [blocks](const Index3& f, const Index3& count) {
        return blocks->read_box(f, count);
    };
    out.source.candidate_blocks = [blocks](std::size_t b, double iso) {
        return blocks->candidate_blocks(b, iso);
    };
    return out;
}

/// The size OpenVDB reads for a metadata value of a built-in fixed-size type; 0 for the others.
std::uint32_t metadata_value_size(const std::string& type) {
    static const std::pair<const char*, std::uint32_t> sizes[] = {
        {"bool", 1},   {"int32", 4},  {"int64", 8},  {"float", 4},  {"double", 8}, {"vec2i", 8},
        {"vec2s", 8},  {"vec2d", 16}, {"vec3i", 12}, {"vec3s", 12}, {"vec3d", 24}, {"vec4i", 16},
        {"vec4s", 16}, {"vec4d", 32}, {"mat4s", 64}, {"mat4d", 128}};
    for (const auto& [name, size] : sizes)
        if (type == name) return size;
    return 0;
}

/// Walks the file's header and grid descriptors (VDB file versions 218 to 224: header, file metadata,
/// then per grid its name, type, instance parent, and the offsets of its data), checking every length
/// and offset against the file size, so that OpenVDB only reads files whose grids are all there.
void check_layout(const detail::InputFile& file) {
    const std::uint64_t size = file.size();
    std::uint64_t pos = 0;
    std::uint64_t limit = size; // what the bytes being read must lie within
    auto need = [&](std::uint64_t n) {
        if (n > limit || pos > limit - n)
            file.fail(limit == size ? "truncated OpenVDB file"
                                    : "damaged OpenVDB file: a grid's metadata run past its topology");
    };
    auto u32 = [&]() {
        need(4);
        unsigned char b[4];
        file.read_exact(pos, b, 4);
        pos += 4;
        return std::uint32_t(b[0]) | std::uint32_t(b[1]) << 8 | std::uint32_t(b[2]) << 16 |
               std::uint32_t(b[3]) << 24;
    };
    auto i64 = [&]() {
        const std::uint64_t lo = u32();
        return std::int64_t(lo | std::uint64_t(u32()) << 32);
    };
    auto read_short_string = [&]() {
        const std::uint32_t n = u32();
        need(n);
        std::string text(std::min<std::uint32_t>(n, 64), '\0');
        file.read_exact(pos, text.data(), text.size());
        pos += n;
        return text;
    };
    auto skip_string = [&]() {
        const std::uint32_t n = u32();
        need(n);
        pos += n;
    };
    pos = 8; // magic number, checked by the caller
    const std::uint32_t version = u32();
    if (version < openvdb::OPENVDB_FILE_VERSION_BOOST_UUID ||
        version > openvdb::OPENVDB_FILE_VERSION_MULTIPASS_IO)
        file.fail("unsupported VDB file version " + std::to_string(version));
    u32(); // library major version
    u32(); // library minor version
    need(1);
    unsigned char offsets = 0;
    file.read_exact(pos, &offsets, 1);
    pos += 1;
    if (offsets != 1) file.fail("unsupported OpenVDB file: no grid offsets");
    need(36); // UUID
    pos += 36;
    const std::uint32_t entries = u32();
    if (entries > size / 12) file.fail("truncated OpenVDB file");
    for (std::uint32_t n = 0; n < entries; ++n) {
        skip_string(); // name
        skip_string(); // type
        skip_string(); // value, size-prefixed
    }
    const std::uint32_t grids = u32();
    if (grids > size / 40) file.fail("truncated OpenVDB file");
    for (std::uint32_t n = 0; n < grids; ++n) {
        skip_string(); // unique name
        skip_string(); // grid type
        skip_string(); // instance parent
        const std::int64_t grid = i64(), block = i64(), end = i64();
        if (grid < std::int64_t(pos) || block < grid || end < block || std::uint64_t(end) > size)
            file.fail("truncated OpenVDB file: grid " + std::to_string(n + 1) + " of " +
                      std::to_string(grids) + " ends past the end of the file");
        // The grid itself, up to its topology: OpenVDB allocates (and zero-fills) every string and
        // metadata value at the length it reads, so those lengths must fit before the data block.
        const std::uint64_t next = std::uint64_t(end);
        pos = std::uint64_t(grid);
        limit = std::uint64_t(block);
        if (version >= openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION) u32(); // compression flags
        const std::uint32_t metadata = u32();
        if (metadata > (limit - pos) / 12)
            file.fail("damaged OpenVDB file: a grid's metadata run past its topology");
        for (std::uint32_t m = 0; m < metadata; ++m) {
            skip_string(); // name
            const std::string type = read_short_string();
            const std::uint32_t bytes = u32();
            need(bytes);
            // OpenVDB reads a value of a known type at its own size, whatever the file says.
            const std::uint32_t expected = metadata_value_size(type);
            if (expected != 0 && bytes != expected)
                file.fail("damaged OpenVDB file: " + type + " metadata of " + std::to_string(bytes) +
                          " bytes");
            if (type == "__delayedload" && bytes >= 4) {
                // Its first word counts the entries that OpenVDB allocates for.
                const std::uint64_t at = pos;
                if (u32() > bytes) file.fail("damaged OpenVDB file: delayed-load metadata of a bad count");
                pos = at;
            }
            pos += bytes;
        }
        if (version >= openvdb::OPENVDB_FILE_VERSION_GRID_INSTANCING) skip_string(); // transform type
        limit = size;
        pos = next;
    }
}

/// Loads one grid of a VDB file through a stream that throws at its first failed read. OpenVDB's
/// readers loop over the counts they read and do not check the stream between reads, so a count
/// that lies in a small file would otherwise make it attempt billions of reads; here the first
/// read past the end of the file ends the load with an error. The steps are those of OpenVDB's own
/// file reader: header, file metadata, then per grid its descriptor, the grid at its offsets.
class GuardedGridLoader : public openvdb::io::Archive {
public:
    openvdb::GridBase::Ptr load(const std::string& path, const std::string& name) {
        std::ifstream is(path, std::ios::binary);
        if (!is) throw_input_error(path, "cannot open the file");
        is.exceptions(std::ios::failbit | std::ios::badbit);
        readHeader(is);
        openvdb::io::StreamMetadata::Ptr stream_metadata(new openvdb::io::StreamMetadata);
        openvdb::io::setStreamMetadataPtr(is, stream_metadata, /*transfer=*/false);
        openvdb::io::setVersion(is, libraryVersion(), fileVersion());
        openvdb::io::setDataCompression(is, compression());
        openvdb::MetaMap file_metadata;
        file_metadata.readMeta(is);
        const std::int32_t grids = readGridCount(is);
        for (std::int32_t n = 0; n < grids; ++n) {
            openvdb::io::GridDescriptor descriptor;
            openvdb::GridBase::Ptr grid = descriptor.read(is);
            // `name` as OpenVDB's file lists it: the unique name, "[N]" marking the N-th of a name.
            if (openvdb::io::GridDescriptor::nameAsString(descriptor.uniqueName()) == name) {
                if (descriptor.isInstance())
                    throw_input_error(path, "grid " + quote_text(name) + " is an instance of another grid");
                if (!grid) throw_input_error(path, "grid " + quote_text(name) + " has an unknown type");
                is.seekg(descriptor.getGridPos());
                readGrid(grid, descriptor, is);
                return grid;
            }
            is.seekg(descriptor.getEndPos());
        }
        throw_input_error(path, "no grid named " + quote_text(name));
    }
};

std::string grid_list(openvdb::io::File& file) {
    std::string names;
    for (auto it = file.beginName(); it != file.endName(); ++it) {
        if (!names.empty()) names += ", ";
        names += quote_text(*it);
    }
    return names.empty() ? "none" : names;
}

/// OpenVDB runs TBB algorithms in the child (a tree's clear() is a parallel_for). A child forked
/// while TBB's worker threads are still about (after any parallel work in this process: OpenVDB's
/// own deep copies, the caller's) inherits a scheduler whose workers do not exist there, and its
/// first parallel_for can wait for them forever (seen about once in 600 forks on a loaded machine).
/// So the workers are joined first: finalize() ends them, and TBB starts new ones at its next
/// parallel work. It fails while another thread is inside TBB work or holds a task arena; true when
/// the workers are gone, false when they stayed for 50 ms (a read from inside a TBB task never joins them).
bool tbb_workers_joined() {
#if TBB_INTERFACE_VERSION >= 12060
    for (int attempt = 0; attempt < 10; ++attempt) {
        tbb::task_scheduler_handle handle{tbb::attach{}};
        if (tbb::finalize(handle, std::nothrow)) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return false;
#else
    return true; // no way to join them: fork as before
#endif
}

} // namespace
#endif

BlockVolume read_openvdb(const std::string& path, const std::string& grid_name) {
#ifndef WARPCUBES_HAVE_OPENVDB
    (void)grid_name;
    detail::throw_input_error(path, "built without OpenVDB support");
#else
    std::uint64_t file_size = 0;
    {
        // Checked here, so that OpenVDB only ever sees files that start like a VDB file.
        const detail::InputFile probe(path);
        unsigned char magic[8] = {};
        if (probe.read_some(0, magic, sizeof magic) < sizeof magic || magic[0] != 0x20 || magic[1] != 0x42 ||
            magic[2] != 0x44 || magic[3] != 0x56)
            probe.fail("not an OpenVDB file (bad magic number)");
        check_layout(probe);
        file_size = probe.size();
    }
    static const bool initialized = [] {
        openvdb::initialize();
        return true;
    }();
    (void)initialized;
    // The reply: the grid's name, its value type (0 float, 1 double), then the grid.
    const auto read = [&](std::size_t) -> std::string {
        try {
            openvdb::io::File file(path);
            file.open(false);
            std::string name = grid_name;
            if (name.empty()) {
                for (auto it = file.beginName(); it != file.endName() && name.empty(); ++it) {
                    const openvdb::GridBase::ConstPtr meta = file.readGridMetadata(*it);
                    if (meta->isType<openvdb::FloatGrid>() || meta->isType<openvdb::DoubleGrid>()) name = *it;
                }
                if (name.empty())
                    throw_input_error(path,
                                      "no float or double grid in the file (grids: " + grid_list(file) + ")");
            } else if (!file.hasGrid(name)) {
                throw_input_error(path,
                                  "no grid named " + quote_text(name) + " (grids: " + grid_list(file) + ")");
            }
            file.close();
            const openvdb::GridBase::Ptr base = GuardedGridLoader().load(path, name);
            detail::Packer out;
            out.text(name);
            if (auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(base)) {
                out.u64(0);
                pack_grid(copy_grid(path, *g), out);
                return out.take();
            }
            if (auto g = openvdb::gridPtrCast<openvdb::DoubleGrid>(base)) {
                out.u64(1);
                pack_grid(copy_grid(path, *g), out);
                return out.take();
            }
            throw_input_error(path, "grid " + quote_text(name) + " holds " + base->valueType() +
                                        " values; only float and double grids are supported");
        } catch (const InputError&) {
            throw;
        } catch (const std::bad_alloc&) {
            // The grids fit in the file (check_layout), so a failed allocation while reading
            // them comes from a size the file claims.
            throw_input_error(path, "cannot read OpenVDB file: it claims a buffer too large to allocate "
                                    "(damaged file?)");
        } catch (const std::exception& e) {
            throw_input_error(path, "cannot read OpenVDB file: " + first_line(e.what()));
        }
    };
    // While another thread keeps TBB busy, a child could hang on the scheduler it inherits; the
    // file is then read here, after the same layout check, through the same throwing stream.
    const std::vector<std::string> reply = tbb_workers_joined()
                                               ? detail::run_isolated(
                                                     1, [&](std::size_t) { return path; }, "OpenVDB",
                                                     detail::isolated_time_limit(file_size), read)
                                               : std::vector<std::string>{read(0)};
    detail::Unpacker in(reply[0]);
    const std::string name = in.text();
    if (in.u64() != 0) return block_volume<double>(path, name, unpack_grid<double>(in));
    return block_volume<float>(path, name, unpack_grid<float>(in));
#endif
}

} // namespace warpcubes
