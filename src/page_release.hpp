// Giving memory pages back to the system while an array or a mapping stays in use.
//
// The mesh arrays are not advised onto transparent huge pages. The 2-core development machine is a
// virtual machine whose kernel reports large free blocks to the host (free page reporting), so the
// first touch of a huge page, which is carved from such a block, waits on the host; 4 KiB pages
// come from smaller, unreported fragments. With the advice, Marching Cubes on the 512³ gyroid took
// 0.41-0.88 s at 2 threads in the command line (four runs), and without it 0.37-0.38 s; the warp's
// editable mesh took 0.8-1.4 s to build instead of 0.3 s. (Repeated runs in one process reuse freed
// huge pages before they are reported, and there the advice was faster: bench/README.md.)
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
