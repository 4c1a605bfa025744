// Giving memory pages back to the system while an array or a mapping stays in use.
//
// The mesh arrays are not advised onto transparent huge pages: on the 2-core development machine (a
// virtual machine, THP "madvise"), the first touch of advised memory was slower and far less steady
// than of 4 KiB pages. With the advice, Marching Cubes on the 512³ gyroid took 0.41-0.88 s at 2 threads
// in the command line (four runs), and without it 0.37-0.38 s; the warp's editable mesh took 0.8-1.4 s
// to build instead of 0.3 s.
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
