// Errors thrown by the library.
#pragma once

#include <stdexcept>
#include <string>

namespace warpcubes {

/// The input (a file, its header, its data, or an option) is invalid. The CLI exits with status 2.
class InputError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// Any other failure (I/O error while writing, out of memory, ...). The CLI exits with status 1.
class RuntimeError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

} // namespace warpcubes
