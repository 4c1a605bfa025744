// Giving memory pages back to the system while an array or a mapping stays in use. (The advice that
// puts the large arrays on transparent huge pages, detail::advise_huge_pages, is declared with the
// mesh arrays' allocator in warpcubes/mesh.hpp and defined beside release_pages.)
#pragma once

#include <cstddef>
#include <vector>

namespace warpcubes::detail {

/// Gives the whole pages inside [data, data + bytes) back to the system: anonymous memory reads as
/// zero if touched again, a file mapping reads the file again.
void release_pages(const void* data, std::size_t bytes);
/// Returns the whole pages of a vector's unused capacity to the system (their contents are not needed).
template <class T, class A> void release_unused_capacity(std::vector<T, A>& v) {
    if (v.capacity() > v.size()) release_pages(v.data() + v.size(), (v.capacity() - v.size()) * sizeof(T));
}

} // namespace warpcubes::detail
