// Mesh: an indexed triangle mesh in flat arrays.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

namespace warpcubes {

namespace detail {
/// Advises the kernel to back the whole 2 MiB pages inside [data, data + bytes) with transparent huge
/// pages, before the memory is first touched. It does nothing for ranges under huge_page_advice_min,
/// off Linux, or when the environment sets WARPCUBES_HUGE_PAGES=0. The large arrays are written once,
/// front to back, and then read at random by the warp: a 2 MiB page takes one page fault where 4 KiB
/// pages take 512, and one TLB entry. (bench/README.md gives the measurements.)
void advise_huge_pages(void* data, std::size_t bytes) noexcept;
inline constexpr std::size_t huge_page_advice_min = std::size_t{8} << 20;
} // namespace detail

/// Marker in Mesh::vertex_grid_edge for a vertex that does not lie on a grid edge.
inline constexpr std::uint64_t no_grid_edge = ~std::uint64_t{0};

/// Key of the grid edge that starts at sample (i, j, k) and runs along `axis` (0 = x, 1 = y, 2 = z):
/// 3 * (i + nx * (j + ny * k)) + axis.
inline std::uint64_t grid_edge_key(std::uint64_t i, std::uint64_t j, std::uint64_t k, unsigned axis,
                                   std::uint64_t nx, std::uint64_t ny) {
    return 3 * (i + nx * (j + ny * k)) + axis;
}

/// The allocator of the mesh arrays: like std::allocator, except that an array of 8 MiB or more is
/// advised onto huge pages (detail::advise_huge_pages), and that an element made without a value
/// (resize(n), vector(n)) is left uninitialised instead of zeroed. Whoever sizes an array that way
/// writes every element: Marching Cubes sizes its output from its counting pass and fills it from
/// all threads, and a serial zero fill first would cost a tenth of the job. resize(n, value) and
/// assign() fill as usual.
template <class T> struct MeshAllocator : std::allocator<T> {
    using value_type = T;
    MeshAllocator() noexcept = default;
    template <class U> MeshAllocator(const MeshAllocator<U>&) noexcept {}
    template <class U> struct rebind { using other = MeshAllocator<U>; };
    T* allocate(std::size_t n) {
        T* p = std::allocator<T>::allocate(n);
        if (n * sizeof(T) >= detail::huge_page_advice_min) detail::advise_huge_pages(p, n * sizeof(T));
        return p;
    }
    template <class U> void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
        ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... Args> void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
    template <class U> bool operator==(const MeshAllocator<U>&) const noexcept { return true; }
};

/// A flat array of a mesh.
template <class T> using MeshArray = std::vector<T, MeshAllocator<T>>;

struct Mesh {
    /// x, y, z per vertex.
    MeshArray<float> positions;
    /// Three vertex indices per triangle, counter-clockwise seen from the side the normal points to.
    MeshArray<std::uint32_t> triangles;
    /// Optional: x, y, z unit normal per vertex (empty when not computed).
    MeshArray<float> normals;
    /// Optional: per vertex, the grid edge it was created on (grid_edge_key) or no_grid_edge.
    /// Filled by extraction, consumed by warping; empty for meshes read from files.
    MeshArray<std::uint64_t> vertex_grid_edge;

    std::size_t vertex_count() const { return positions.size() / 3; }
    std::size_t triangle_count() const { return triangles.size() / 3; }
    bool empty() const { return triangles.empty(); }
};

} // namespace warpcubes
