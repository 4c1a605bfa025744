#include "warpcubes/fields.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "parallel.hpp"
#include "warpcubes/error.hpp"

namespace warpcubes {
namespace {

struct FieldDef {
    FieldInfo info;
    double lo, hi; // cubic domain [lo, hi]^3
    std::function<double(double, double, double)> f;
};

double marschner_lobb(double x, double y, double z) {
    const double alpha = 0.25, fm = 6.0, pi = std::numbers::pi;
    const double r = std::sqrt(x * x + y * y);
    const double rho_r = std::cos(2.0 * pi * fm * std::cos(pi * r / 2.0));
    return (1.0 - std::sin(pi * z / 2.0) + alpha * (1.0 + rho_r)) / (2.0 * (1.0 + alpha));
}

const std::vector<FieldDef>& field_defs() {
    static const std::vector<FieldDef> defs = [] {
        const double pi = std::numbers::pi;
        std::vector<FieldDef> d;
        d.push_back(
            {{"sphere", 0.0, "signed distance to a sphere of radius 0.8 in [-1,1]^3 (positive inside)"},
             -1.0,
             1.0,
             [](double x, double y, double z) { return 0.8 - std::sqrt(x * x + y * y + z * z); }});
        d.push_back({{"torus", 0.0, "signed distance to a torus R=0.6 r=0.25 in [-1,1]^3 (positive inside)"},
                     -1.0,
                     1.0,
                     [](double x, double y, double z) {
                         const double q = std::sqrt(x * x + y * y) - 0.6;
                         return 0.25 - std::sqrt(q * q + z * z);
                     }});
        d.push_back(
            {{"gyroid", 0.0, "sin x cos y + sin y cos z + sin z cos x over two periods, [-2pi,2pi]^3"},
             -2.0 * pi,
             2.0 * pi,
             [](double x, double y, double z) {
                 return std::sin(x) * std::cos(y) + std::sin(y) * std::cos(z) + std::sin(z) * std::cos(x);
             }});
        d.push_back({{"marschner-lobb", 0.5, "Marschner-Lobb test signal (alpha 0.25, fM 6) in [-1,1]^3"},
                     -1.0,
                     1.0,
                     marschner_lobb});
        d.push_back(
            {{"tangle", 0.0, "tangle cube -(x^4 - 5x^2 + y^4 - 5y^2 + z^4 - 5z^2 + 11.8) in [-3,3]^3"},
             -3.0,
             3.0,
             [](double x, double y, double z) {
                 auto q = [](double t) { return t * t * t * t - 5.0 * t * t; };
                 return -(q(x) + q(y) + q(z) + 11.8);
             }});
        d.push_back({{"blobs", 0.0, "sum of 24 random Gaussians (seed 1) in [0,1]^3"},
                     0.0,
                     1.0,
                     random_blobs(1, 24)});
        return d;
    }();
    return defs;
}

const FieldDef& find_field(const std::string& name) {
    for (const FieldDef& d : field_defs())
        if (d.info.name == name) return d;
    std::string known;
    for (const FieldDef& d : field_defs()) known += (known.empty() ? "" : ", ") + d.info.name;
    throw InputError("unknown field '" + name + "' (known: " + known + ")");
}

void split_spec(const std::string& spec, std::string& name, std::size_t& resolution) {
    const auto colon = spec.find(':');
    name = spec.substr(0, colon);
    resolution = 64;
    if (colon == std::string::npos) return;
    const std::string res = spec.substr(colon + 1);
    const auto r = std::from_chars(res.data(), res.data() + res.size(), resolution);
    if (r.ec != std::errc() || r.ptr != res.data() + res.size())
        throw InputError("field '" + spec + "': resolution must be an integer");
}

} // namespace

const std::vector<FieldInfo>& builtin_fields() {
    static const std::vector<FieldInfo> infos = [] {
        std::vector<FieldInfo> v;
        for (const FieldDef& d : field_defs()) v.push_back(d.info);
        return v;
    }();
    return infos;
}

Volume make_field(const std::string& name, std::size_t resolution, unsigned threads) {
    const FieldDef& def = find_field(name);
    if (resolution < 2 || resolution > 4096)
        throw InputError("field '" + name + "': resolution must be between 2 and 4096");
    const double h = (def.hi - def.lo) / double(resolution - 1);
    Volume v = sample_function({resolution, resolution, resolution}, {def.lo, def.lo, def.lo}, {h, h, h},
                               def.f, ScalarType::f32, threads);
    v.description =
        "built-in field " + name + " at " + std::to_string(resolution) + "^3: " + def.info.description;
    return v;
}

Volume make_field_from_spec(const std::string& spec, unsigned threads) {
    std::string name;
    std::size_t resolution;
    split_spec(spec, name, resolution);
    return make_field(name, resolution, threads);
}

double field_iso(const std::string& spec) {
    std::string name;
    std::size_t resolution;
    split_spec(spec, name, resolution);
    return find_field(name).info.iso;
}

Volume sample_function(std::array<std::size_t, 3> dims, std::array<double, 3> origin,
                       std::array<double, 3> spacing, const std::function<double(double, double, double)>& f,
                       ScalarType type, unsigned threads) {
    Volume v(type, dims);
    v.origin = origin;
    v.spacing = spacing;
    void* out = v.mutable_data();
    auto store = [&](auto* typed) {
        using T = std::remove_pointer_t<decltype(typed)>;
        detail::parallel_for(dims[2], threads, [&](std::size_t k0, std::size_t k1) {
            for (std::size_t k = k0; k < k1; ++k)
                for (std::size_t j = 0; j < dims[1]; ++j)
                    for (std::size_t i = 0; i < dims[0]; ++i) {
                        const double value =
                            f(origin[0] + double(i) * spacing[0], origin[1] + double(j) * spacing[1],
                              origin[2] + double(k) * spacing[2]);
                        T& dst = typed[i + dims[0] * (j + dims[1] * k)];
                        if constexpr (std::is_integral_v<T>) {
                            const double lo = double(std::numeric_limits<T>::min());
                            const double hi = double(std::numeric_limits<T>::max());
                            dst = static_cast<T>(std::clamp(std::round(value), lo, hi));
                        } else {
                            dst = static_cast<T>(value);
                        }
                    }
        });
    };
    switch (type) {
    case ScalarType::u8:
        store(static_cast<std::uint8_t*>(out));
        break;
    case ScalarType::i8:
        store(static_cast<std::int8_t*>(out));
        break;
    case ScalarType::u16:
        store(static_cast<std::uint16_t*>(out));
        break;
    case ScalarType::i16:
        store(static_cast<std::int16_t*>(out));
        break;
    case ScalarType::u32:
        store(static_cast<std::uint32_t*>(out));
        break;
    case ScalarType::i32:
        store(static_cast<std::int32_t*>(out));
        break;
    case ScalarType::f32:
        store(static_cast<float*>(out));
        break;
    case ScalarType::f64:
        store(static_cast<double*>(out));
        break;
    }
    return v;
}

std::function<double(double, double, double)> random_blobs(std::uint64_t seed, int count) {
    struct Blob {
        double cx, cy, cz, inv_two_sigma2, weight;
    };
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    std::vector<Blob> blobs;
    for (int n = 0; n < count; ++n) {
        const double sigma = 0.04 + 0.1 * unit(rng);
        const double weight = (n % 4 == 3 ? -0.6 : 1.0) * (0.5 + unit(rng));
        blobs.push_back({0.1 + 0.8 * unit(rng), 0.1 + 0.8 * unit(rng), 0.1 + 0.8 * unit(rng),
                         1.0 / (2.0 * sigma * sigma), weight});
    }
    return [blobs](double x, double y, double z) {
        double sum = -0.3;
        for (const Blob& b : blobs) {
            const double dx = x - b.cx, dy = y - b.cy, dz = z - b.cz;
            sum += b.weight * std::exp(-(dx * dx + dy * dy + dz * dz) * b.inv_two_sigma2);
        }
        return sum;
    };
}

} // namespace warpcubes
