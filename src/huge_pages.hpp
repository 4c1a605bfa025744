// Large flat arrays on transparent huge pages. A page fault costs far more than filling the page, and
// a 2 MiB page takes one fault where 4 KiB pages take 512; the mesh arrays are written once, front to
// back, so they lose nothing by it.
#pragma once

#include <cstddef>
#include <vector>

namespace warpcubes::detail {

/// Asks the kernel to back the whole 2 MiB pages inside [data, data + bytes) with huge pages. Call it
/// before the memory is first touched; it does nothing for ranges under 4 MiB or where unsupported.
void advise_huge_pages(void* data, std::size_t bytes);

/// Allocates room for `n` elements of an empty vector and advises huge pages for it, so that the
/// resize() which follows faults the memory in 2 MiB pages.
template <class T, class A> void reserve_huge(std::vector<T, A>& v, std::size_t n) {
    if (!v.empty() || v.capacity() >= n) return;
    v.reserve(n);
    advise_huge_pages(v.data(), n * sizeof(T));
}

/// Gives the whole pages inside [data, data + bytes) back to the system: anonymous memory reads as
/// zero if touched again, a file mapping reads the file again.
void release_pages(const void* data, std::size_t bytes);
/// Returns the whole pages of a vector's unused capacity to the system (their contents are not needed).
template <class T, class A> void release_unused_capacity(std::vector<T, A>& v) {
    if (v.capacity() > v.size()) release_pages(v.data() + v.size(), (v.capacity() - v.size()) * sizeof(T));
}

} // namespace warpcubes::detail
