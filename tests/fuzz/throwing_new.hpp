// Included by exactly one translation unit of a harness: the global allocation functions, on top of
// malloc, as a build without the sanitizer has them. AddressSanitizer's own operator new reports a
// failed allocation and stops the process; this one throws std::bad_alloc, so that with the options
// fuzz.sh sets (allocator_may_return_null, max_allocation_size_mb) an allocation that a lying header
// asks of a third-party reader (GDCM, OpenVDB) fails the way it does for a user, and the reader's
// handling of it is what the harness tests. malloc and free are still the sanitizer's.
#pragma once

#include <cstdlib>
#include <new>

namespace warpcubes::fuzz::detail {

inline void* allocate(std::size_t n) {
    if (void* p = std::malloc(n ? n : 1)) return p;
    throw std::bad_alloc();
}
inline void* allocate(std::size_t n, std::align_val_t a) {
    std::size_t alignment = static_cast<std::size_t>(a);
    if (alignment < sizeof(void*)) alignment = sizeof(void*);
    void* p = nullptr;
    if (::posix_memalign(&p, alignment, n ? n : 1) == 0) return p;
    throw std::bad_alloc();
}
inline void* allocate_or_null(std::size_t n) noexcept {
    return std::malloc(n ? n : 1);
}
inline void* allocate_or_null(std::size_t n, std::align_val_t a) noexcept {
    try {
        return allocate(n, a);
    } catch (...) {
        return nullptr;
    }
}

} // namespace warpcubes::fuzz::detail

void* operator new(std::size_t n) {
    return warpcubes::fuzz::detail::allocate(n);
}
void* operator new[](std::size_t n) {
    return warpcubes::fuzz::detail::allocate(n);
}
void* operator new(std::size_t n, std::align_val_t a) {
    return warpcubes::fuzz::detail::allocate(n, a);
}
void* operator new[](std::size_t n, std::align_val_t a) {
    return warpcubes::fuzz::detail::allocate(n, a);
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
    return warpcubes::fuzz::detail::allocate_or_null(n);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
    return warpcubes::fuzz::detail::allocate_or_null(n);
}
void* operator new(std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
    return warpcubes::fuzz::detail::allocate_or_null(n, a);
}
void* operator new[](std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
    return warpcubes::fuzz::detail::allocate_or_null(n, a);
}
void operator delete(void* p) noexcept {
    std::free(p);
}
void operator delete[](void* p) noexcept {
    std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
    std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
    std::free(p);
}
void operator delete(void* p, std::align_val_t) noexcept {
    std::free(p);
}
void operator delete[](void* p, std::align_val_t) noexcept {
    std::free(p);
}
void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
    std::free(p);
}
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
    std::free(p);
}
void operator delete(void* p, const std::nothrow_t&) noexcept {
    std::free(p);
}
void operator delete[](void* p, const std::nothrow_t&) noexcept {
    std::free(p);
}
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept {
    std::free(p);
}
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept {
    std::free(p);
}
