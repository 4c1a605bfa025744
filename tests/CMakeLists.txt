find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB WARPCUBES_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(warpcubes_tests ${WARPCUBES_TEST_SOURCES})
target_compile_options(warpcubes_tests PRIVATE -Wall -Wextra)
target_include_directories(warpcubes_tests PRIVATE ${PROJECT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(warpcubes_tests PRIVATE warpcubes GTest::gtest GTest::gtest_main ZLIB::ZLIB)
target_compile_definitions(warpcubes_tests PRIVATE
  WARPCUBES_CLI="$<TARGET_FILE:warpcubes_cli>"
  WARPCUBES_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
add_dependencies(warpcubes_tests warpcubes_cli)
gtest_discover_tests(warpcubes_tests DISCOVERY_TIMEOUT 60)
