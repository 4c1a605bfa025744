// The arithmetic every shape measure of a triangle shares (measure_quality, triangle_shape), so that
// they agree to the last bit.
#pragma once

#include <cmath>
#include <limits>

namespace warpcubes::detail {

/// Edges, squared lengths, twice the area and B of a triangle, in double.
struct TriangleGeometry {
    double e[3][3];        ///< e[i]: the edge opposite corner i
    double squared[3];     ///< squared length of e[i]
    double cross_squared;  ///< |(p1 - p0) x (p2 - p0)|^2
    double twice_area;     ///< |(p1 - p0) x (p2 - p0)|
    int shortest, longest; ///< the edges of least and greatest length (the first on ties)
    bool zero_area;        ///< area <= 1e-12 * L^2 (NaN positions included)
    double B;              ///< R / l; +inf for a zero-area triangle

    /// The dot product of the two edges leaving corner i: e[(i + 2) % 3] and -e[(i + 1) % 3] (corner
    /// 0: p1 - p0 = e2 and p2 - p0 = -e1).
    double corner_dot(int i) const {
        const double* u = e[(i + 1) % 3];
        const double* w = e[(i + 2) % 3];
        return -(u[0] * w[0] + u[1] * w[1] + u[2] * w[2]);
    }
};

/// Lengths are compared squared, and B takes one square root: R = abc / (4A) and l is one of a, b,
/// c, so B = R / l = (the other two lengths) / (2 * 2A).
inline TriangleGeometry triangle_geometry(const float* a, const float* b, const float* c) {
    constexpr double zero_area_ratio = 1e-12;
    TriangleGeometry g;
    for (int k = 0; k < 3; ++k) {
        const double pa = a[k], pb = b[k], pc = c[k];
        g.e[0][k] = pc - pb;
        g.e[1][k] = pa - pc;
        g.e[2][k] = pb - pa;
    }
    for (int i = 0; i < 3; ++i)
        g.squared[i] = g.e[i][0] * g.e[i][0] + g.e[i][1] * g.e[i][1] + g.e[i][2] * g.e[i][2];
    // (p1 - p0) x (p2 - p0) = e2 x (-e1).
    const double cx = -(g.e[2][1] * g.e[1][2] - g.e[2][2] * g.e[1][1]);
    const double cy = -(g.e[2][2] * g.e[1][0] - g.e[2][0] * g.e[1][2]);
    const double cz = -(g.e[2][0] * g.e[1][1] - g.e[2][1] * g.e[1][0]);
    g.cross_squared = cx * cx + cy * cy + cz * cz;
    g.twice_area = std::sqrt(g.cross_squared);
    g.shortest = 0, g.longest = 0;
    for (int i = 1; i < 3; ++i) {
        if (g.squared[i] < g.squared[g.shortest]) g.shortest = i;
        if (g.squared[i] > g.squared[g.longest]) g.longest = i;
    }
    // area > zero_area_ratio * L^2, with area = twice_area / 2.
    g.zero_area = !(g.twice_area > 2.0 * zero_area_ratio * g.squared[g.longest]);
    g.B = g.zero_area ? std::numeric_limits<double>::infinity()
                      : std::sqrt(g.squared[(g.shortest + 1) % 3] * g.squared[(g.shortest + 2) % 3]) /
                            (2.0 * g.twice_area);
    return g;
}

} // namespace warpcubes::detail
