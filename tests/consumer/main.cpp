#include <cstdio>

#include <warpcubes/extract.hpp>
#include <warpcubes/fields.hpp>
#include <warpcubes/quality.hpp>

int main() {
    const warpcubes::Volume v = warpcubes::make_field("sphere", 24);
    warpcubes::ExtractOptions options;
    const warpcubes::Mesh mesh = warpcubes::marching_cubes(v, options);
    const warpcubes::QualityReport q = warpcubes::measure_quality(mesh);
    std::printf("%zu triangles, chi %lld\n", mesh.triangle_count(),
                static_cast<long long>(q.euler_characteristic));
    return mesh.empty() || q.euler_characteristic != 2;
}
