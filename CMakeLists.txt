cmake_minimum_required(VERSION 3.25)
project(warpcubes VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(WARPCUBES_BUILD_TESTS "Build the test suite" ON)
option(WARPCUBES_BUILD_BENCH "Build the benchmarks" OFF)
option(WARPCUBES_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

include(GNUInstallDirs)
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)

if(WARPCUBES_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# ---- fuzzing ----
# libFuzzer harnesses in tests/fuzz (clang only): the library is instrumented for coverage and
# built with ASan and UBSan; the harnesses link libFuzzer's main.
option(WARPCUBES_FUZZ "Build the libFuzzer harnesses (needs clang)" OFF)
if(WARPCUBES_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "WARPCUBES_FUZZ needs clang (e.g. -DCMAKE_CXX_COMPILER=clang++-14)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
# ---- end fuzzing ----

file(GLOB WARPCUBES_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cpp)
add_library(warpcubes ${WARPCUBES_SOURCES})
add_library(warpcubes::warpcubes ALIAS warpcubes)
target_include_directories(warpcubes
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_options(warpcubes PRIVATE -Wall -Wextra)
target_link_libraries(warpcubes PUBLIC Threads::Threads PRIVATE ZLIB::ZLIB)
target_compile_definitions(warpcubes PRIVATE WARPCUBES_VERSION="${PROJECT_VERSION}")
if(WARPCUBES_SANITIZE)
  # A sanitized static library needs the sanitizer runtimes wherever it is linked.
  target_link_options(warpcubes INTERFACE -fsanitize=address,undefined)
endif()
set_target_properties(warpcubes PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_executable(warpcubes_cli apps/warpcubes/main.cpp)
set_target_properties(warpcubes_cli PROPERTIES OUTPUT_NAME warpcubes)
target_compile_options(warpcubes_cli PRIVATE -Wall -Wextra)
target_compile_definitions(warpcubes_cli PRIVATE WARPCUBES_VERSION="${PROJECT_VERSION}")
target_link_libraries(warpcubes_cli PRIVATE warpcubes)

# Install: the CLI, the library, its headers and a CMake package for find_package(warpcubes).
include(CMakePackageConfigHelpers)
install(TARGETS warpcubes_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS warpcubes EXPORT warpcubesTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/warpcubes DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT warpcubesTargets NAMESPACE warpcubes:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/warpcubes)
configure_package_config_file(cmake/warpcubesConfig.cmake.in ${PROJECT_BINARY_DIR}/warpcubesConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/warpcubes)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/warpcubesConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${PROJECT_BINARY_DIR}/warpcubesConfig.cmake ${PROJECT_BINARY_DIR}/warpcubesConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/warpcubes)

if(WARPCUBES_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(WARPCUBES_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(WARPCUBES_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
