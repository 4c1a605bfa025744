// The shape of a single triangle: B and the smallest angle, with the arithmetic of measure_quality().
#include <cmath>
#include <limits>
#include <numbers>

#include "warpcubes/quality.hpp"

namespace warpcubes {

TriangleShape triangle_shape(const float* a, const float* b, const float* c) {
    const float* corner[3] = {a, b, c};
    double p[3][3];
    for (int i = 0; i < 3; ++i)
        for (int k = 0; k < 3; ++k) p[i][k] = static_cast<double>(corner[i][k]);
    // e[i] is the edge opposite corner i.
    double e[3][3];
    for (int k = 0; k < 3; ++k) {
        e[0][k] = p[2][k] - p[1][k];
        e[1][k] = p[0][k] - p[2][k];
        e[2][k] = p[1][k] - p[0][k];
    }
    double len[3];
    for (int i = 0; i < 3; ++i) len[i] = std::sqrt(e[i][0] * e[i][0] + e[i][1] * e[i][1] + e[i][2] * e[i][2]);
    const double cx = -(e[2][1] * e[1][2] - e[2][2] * e[1][1]);
    const double cy = -(e[2][2] * e[1][0] - e[2][0] * e[1][2]);
    const double cz = -(e[2][0] * e[1][1] - e[2][1] * e[1][0]);
    const double twice_area = std::sqrt(cx * cx + cy * cy + cz * cz);
    const double area = 0.5 * twice_area;

    int shortest = 0, longest = 0;
    for (int i = 1; i < 3; ++i) {
        if (len[i] < len[shortest]) shortest = i;
        if (len[i] > len[longest]) longest = i;
    }
    const double l_min = len[shortest], l_max = len[longest];
    TriangleShape shape;
    if (!(area > 1e-12 * l_max * l_max)) {
        shape.B = std::numeric_limits<double>::infinity();
        shape.min_angle_deg = 0.0;
        return shape;
    }
    const double R = len[0] * len[1] * len[2] / (4.0 * area);
    shape.B = R / l_min;
    // The edges leaving corner i are e[(i + 2) % 3] and -e[(i + 1) % 3].
    const double* u = e[(shortest + 1) % 3];
    const double* w = e[(shortest + 2) % 3];
    const double dot = -(u[0] * w[0] + u[1] * w[1] + u[2] * w[2]);
    shape.min_angle_deg = std::atan2(twice_area, dot) * (180.0 / std::numbers::pi);
    return shape;
}

} // namespace warpcubes
