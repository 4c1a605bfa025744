// OpenVDB grids as sparse block volumes: a float or double grid is read whole (it is sparse already),
// and its samples are handed out box by box, only for the blocks that can hold the surface.
//
// The sample grid is the active voxel bounding box grown by one voxel on every side, so that a
// surface reaching the active voxels closes in the background. Voxel (x, y, z) of the grid is sample
// (x, y, z) - (bbox.min - 1). Which blocks can hold the surface is decided from the tree's nodes: a
// leaf by the values of its 512 voxels, a tile by its value, everywhere else the background value.
#include "file_util.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/read_volume.hpp"

#ifdef WARPCUBES_HAVE_OPENVDB
#include <cmath>
#include <cstdint>
#include <unordered_map>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#endif

namespace warpcubes {

#ifdef WARPCUBES_HAVE_OPENVDB
namespace {

using detail::quote_text;
using detail::throw_input_error;
using Index3 = std::array<std::size_t, 3>;

/// The first line of an exception message, for a one-line error.
std::string first_line(const char* what) {
    std::string s(what ? what : "");
    const std::size_t nl = s.find_first_of("\r\n");
    if (nl != std::string::npos) s.resize(nl);
    return s;
}

/// Per block: which sides of iso its nodes have, and how many of its samples lie in nodes that are
/// entirely on the side opposite to the background.
struct BlockMarks {
    bool mixed = false;
    bool opposite = false;
    std::uint64_t opposite_samples = 0;
};

template <class GridT> class VdbBlocks {
public:
    using ValueT = typename GridT::ValueType;

    VdbBlocks(typename GridT::ConstPtr grid, openvdb::Coord lo, Index3 dims)
        : grid_(std::move(grid)), lo_(lo), dims_(dims) {}

    Volume read_box(const Index3& first, const Index3& count) const {
        constexpr ScalarType type = std::is_same_v<ValueT, float> ? ScalarType::f32 : ScalarType::f64;
        Volume box(type, count);
        ValueT* out = static_cast<ValueT*>(box.mutable_data());
        auto accessor = grid_->getConstAccessor();
        openvdb::Coord c;
        for (std::size_t k = 0; k < count[2]; ++k) {
            c[2] = lo_[2] + static_cast<openvdb::Int32>(first[2] + k);
            for (std::size_t j = 0; j < count[1]; ++j) {
                c[1] = lo_[1] + static_cast<openvdb::Int32>(first[1] + j);
                for (std::size_t i = 0; i < count[0]; ++i) {
                    c[0] = lo_[0] + static_cast<openvdb::Int32>(first[0] + i);
                    *out++ = accessor.getValue(c);
                }
            }
        }
        return box;
    }

    std::vector<Index3> candidate_blocks(std::size_t b, double iso) const {
        for (int a = 0; a < 3; ++a) nb_[a] = (dims_[a] - 2) / b + 1;
        marks_.clear();
        const auto& tree = grid_->tree();
        const bool bg_inside = double(tree.background()) >= iso;
        auto side = [&](ValueT v) { return double(v) >= iso; }; // NaN: outside
        for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
            const ValueT* v = leaf->buffer().data();
            bool opposite = false, same = false;
            for (openvdb::Index n = 0; n < leaf->size(); ++n)
                (side(v[n]) != bg_inside ? opposite : same) = true;
            if (opposite) mark(leaf->getNodeBoundingBox(), b, same);
        }
        auto tile = tree.cbeginValueAll();
        tile.setMaxDepth(tile.getLeafDepth() - 1);
        for (; tile; ++tile) {
            if (side(*tile) == bg_inside) continue;
            openvdb::CoordBBox box;
            tile.getBoundingBox(box);
            mark(box, b, false);
        }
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
    /// Records a node whose samples are all opposite to the background (`mixed` false) or on both sides.
    void mark(const openvdb::CoordBBox& box, std::size_t b, bool mixed) const {
        std::int64_t s0[3], s1[3];
        for (int a = 0; a < 3; ++a) {
            s0[a] = std::max<std::int64_t>(0, std::int64_t(box.min()[a]) - lo_[a]);
            s1[a] = std::min<std::int64_t>(std::int64_t(dims_[a]) - 1, std::int64_t(box.max()[a]) - lo_[a]);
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

    typename GridT::ConstPtr grid_;
    openvdb::Coord lo_;
    Index3 dims_;
    mutable Index3 nb_{};
    mutable std::unordered_map<std::uint64_t, BlockMarks> marks_;
};

/// world = origin + index * spacing: only an axis-aligned, uniformly scaled linear transform.
void placement(const std::string& path, const openvdb::math::Transform& xf, const openvdb::Coord& lo,
               BlockVolume& out) {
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
        out.spacing[a] = m(a, a);
        out.origin[a] = m(3, a) + double(lo[a]) * m(a, a);
    }
}

template <class GridT>
BlockVolume block_volume(const std::string& path, const std::string& name, typename GridT::ConstPtr grid) {
    const openvdb::CoordBBox active = grid->evalActiveVoxelBoundingBox();
    if (active.empty()) throw_input_error(path, "grid " + quote_text(name) + " has no active voxels");
    const openvdb::Coord lo = active.min() - openvdb::Coord(1);
    Index3 dims{};
    std::size_t samples = 1;
    for (int a = 0; a < 3; ++a) {
        dims[a] = std::size_t(std::int64_t(active.max()[a]) - active.min()[a] + 3);
        if (!detail::checked_mul(samples, dims[a], samples) || samples > (std::size_t{1} << 58))
            throw_input_error(path, "grid " + quote_text(name) + ": active bounding box is too large");
    }
    BlockVolume out;
    placement(path, grid->transform(), lo, out);
    detail::check_geometry(
        path, {std::abs(out.spacing[0]), std::abs(out.spacing[1]), std::abs(out.spacing[2])}, out.origin);
    if (grid->getGridClass() == openvdb::GRID_LEVEL_SET) {
        out.default_iso = 0.0;
    } else {
        double low = INFINITY, high = -INFINITY;
        for (auto v = grid->cbeginValueOn(); v; ++v) {
            const double x = double(*v);
            if (!std::isfinite(x)) continue;
            low = std::min(low, x);
            high = std::max(high, x);
        }
        out.default_iso = std::isfinite(low) ? (low + high) / 2 : 0.0;
    }
    out.description = path + " grid " + name;
    out.source.dims = dims;
    const auto blocks = std::make_shared<VdbBlocks<GridT>>(grid, lo, dims);
    out.source.read_box = [blocks](const Index3& first, const Index3& count) {
        return blocks->read_box(first, count);
    };
    out.source.candidate_blocks = [blocks](std::size_t b, double iso) {
        return blocks->candidate_blocks(b, iso);
    };
    return out;
}

/// Walks the file's header and grid descriptors (VDB file versions 218 to 224: header, file metadata,
/// then per grid its name, type, instance parent, and the offsets of its data), checking every length
/// and offset against the file size, so that OpenVDB only reads files whose grids are all there.
void check_layout(const detail::InputFile& file) {
    const std::uint64_t size = file.size();
    std::uint64_t pos = 0;
    auto need = [&](std::uint64_t n) {
        if (n > size || pos > size - n) file.fail("truncated OpenVDB file");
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
        pos = std::uint64_t(end);
    }
}

std::string grid_list(openvdb::io::File& file) {
    std::string names;
    for (auto it = file.beginName(); it != file.endName(); ++it) {
        if (!names.empty()) names += ", ";
        names += quote_text(*it);
    }
    return names.empty() ? "none" : names;
}

} // namespace
#endif

BlockVolume read_openvdb(const std::string& path, const std::string& grid_name) {
#ifndef WARPCUBES_HAVE_OPENVDB
    (void)grid_name;
    detail::throw_input_error(path, "built without OpenVDB support");
#else
    {
        // Checked here, so that OpenVDB only ever sees files that start like a VDB file.
        const detail::InputFile probe(path);
        unsigned char magic[8] = {};
        if (probe.read_some(0, magic, sizeof magic) < sizeof magic || magic[0] != 0x20 || magic[1] != 0x42 ||
            magic[2] != 0x44 || magic[3] != 0x56)
            probe.fail("not an OpenVDB file (bad magic number)");
        check_layout(probe);
    }
    static const bool initialized = [] {
        openvdb::initialize();
        return true;
    }();
    (void)initialized;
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
        const openvdb::GridBase::Ptr base = file.readGrid(name);
        file.close();
        if (auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(base))
            return block_volume<openvdb::FloatGrid>(path, name, g);
        if (auto g = openvdb::gridPtrCast<openvdb::DoubleGrid>(base))
            return block_volume<openvdb::DoubleGrid>(path, name, g);
        throw_input_error(path, "grid " + quote_text(name) + " holds " + base->valueType() +
                                    " values; only float and double grids are supported");
    } catch (const InputError&) {
        throw;
    } catch (const std::bad_alloc&) {
        throw;
    } catch (const std::exception& e) {
        throw_input_error(path, "cannot read OpenVDB file: " + first_line(e.what()));
    }
#endif
}

} // namespace warpcubes
