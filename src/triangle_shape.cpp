// The shape of a single triangle: B and the smallest angle, with the arithmetic of measure_quality().
#include <cmath>
#include <numbers>

#include "triangle_geometry.hpp"
#include "warpcubes/quality.hpp"

namespace warpcubes {

TriangleShape triangle_shape(const float* a, const float* b, const float* c) {
    const detail::TriangleGeometry g = detail::triangle_geometry(a, b, c);
    TriangleShape shape;
    shape.B = g.B;
    shape.min_angle_deg =
        g.zero_area ? 0.0 : std::atan2(g.twice_area, g.corner_dot(g.shortest)) * (180.0 / std::numbers::pi);
    return shape;
}

} // namespace warpcubes
