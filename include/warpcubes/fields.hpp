// Built-in scalar fields, sampled on a grid: test shapes that need no input file.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "warpcubes/volume.hpp"

namespace warpcubes {

struct FieldInfo {
    std::string name;
    /// The iso value the shape is defined at; inside (value >= iso) is the solid.
    double iso;
    std::string description;
};

/// The built-in fields: sphere, torus, gyroid, marschner-lobb, tangle, blobs.
const std::vector<FieldInfo>& builtin_fields();

/// Samples a built-in field at resolution^3 over its domain (spacing and origin set so that world
/// coordinates are the field's own). Throws InputError for an unknown name or resolution < 2.
Volume make_field(const std::string& name, std::size_t resolution, unsigned threads = 0);

/// Parses "NAME" or "NAME:RES" (default resolution 64). Throws InputError.
Volume make_field_from_spec(const std::string& spec, unsigned threads = 0);

/// The iso value of a built-in field (throws InputError for an unknown name; accepts "NAME:RES").
double field_iso(const std::string& spec);

/// Samples f(x, y, z) at world positions origin + index * spacing into a volume of `type`
/// (values rounded and clamped for integer types).
Volume sample_function(std::array<std::size_t, 3> dims, std::array<double, 3> origin,
                       std::array<double, 3> spacing, const std::function<double(double, double, double)>& f,
                       ScalarType type = ScalarType::f32, unsigned threads = 0);

/// A smooth random field: a sum of `count` Gaussians of random centres, widths and signs in [0, 1]^3,
/// deterministic for a seed. Positive values mark the inside at iso 0.
std::function<double(double, double, double)> random_blobs(std::uint64_t seed, int count);

} // namespace warpcubes
