add_executable(warpcubes_stage_bench stage_bench.cpp)
target_compile_options(warpcubes_stage_bench PRIVATE -Wall -Wextra)
target_link_libraries(warpcubes_stage_bench PRIVATE warpcubes)

# Side-by-side comparison with VTK and scikit-image (run through bench/peers.py).
find_package(ZLIB REQUIRED)
add_executable(warpcubes_compare compare.cpp)
target_compile_options(warpcubes_compare PRIVATE -Wall -Wextra)
target_link_libraries(warpcubes_compare PRIVATE warpcubes ZLIB::ZLIB)

# Mesh writer throughput against one write() of the same size.
add_executable(warpcubes_write_bench write_bench.cpp)
target_compile_options(warpcubes_write_bench PRIVATE -Wall -Wextra)
target_link_libraries(warpcubes_write_bench PRIVATE warpcubes)

# What first touching memory costs here, in 4 KiB and in huge pages (no library needed).
add_executable(warpcubes_page_faults page_faults.cpp)
target_compile_options(warpcubes_page_faults PRIVATE -Wall -Wextra)
find_package(Threads REQUIRED)
target_link_libraries(warpcubes_page_faults PRIVATE Threads::Threads)

# Rough random volumes (noise, blurred, rounded to a lattice of levels) beyond what the suite runs.
add_executable(warpcubes_rough_campaign rough_campaign.cpp)
target_compile_options(warpcubes_rough_campaign PRIVATE -Wall -Wextra)
target_link_libraries(warpcubes_rough_campaign PRIVATE warpcubes)
# The rough volumes are made as the tests make theirs (tests/test_volumes.hpp).
target_include_directories(warpcubes_rough_campaign PRIVATE ${PROJECT_SOURCE_DIR}/tests)
