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

# ---- TIFF stacks ----
# libtiff (Debian: libtiff-dev) is optional; without it read_tiff throws "built without TIFF support".
find_package(TIFF QUIET)
if(TIFF_FOUND)
  target_link_libraries(warpcubes PRIVATE TIFF::TIFF)
  target_compile_definitions(warpcubes PRIVATE WARPCUBES_HAVE_TIFF=1)
  set(WARPCUBES_HAVE_TIFF 1)
else()
  message(STATUS "libtiff not found: TIFF stacks are not supported")
  set(WARPCUBES_HAVE_TIFF 0)
endif()

# ---- DICOM reader (GDCM) ----
# Optional: without GDCM (Debian: libgdcm-dev) read_dicom throws "built without DICOM support".
find_package(GDCM QUIET)
if(GDCM_FOUND AND TARGET gdcmMSFF)
  target_include_directories(warpcubes SYSTEM PRIVATE ${GDCM_INCLUDE_DIRS})
  target_link_libraries(warpcubes PRIVATE gdcmMSFF)
  target_compile_definitions(warpcubes PRIVATE WARPCUBES_HAVE_GDCM=1)
  string(APPEND WARPCUBES_CONFIG_DEPENDENCIES "find_dependency(GDCM)\n")
  message(STATUS "DICOM reader: GDCM ${GDCM_VERSION}")
else()
  message(STATUS "GDCM not found: DICOM input is disabled")
endif()
# ---- end DICOM reader ----

# ---- OpenVDB reader ----
# Optional: without OpenVDB (Debian: libopenvdb-dev) read_openvdb throws "built without OpenVDB support".
find_path(WARPCUBES_OPENVDB_INCLUDE_DIR openvdb/openvdb.h)
find_library(WARPCUBES_OPENVDB_LIBRARY openvdb)
find_package(TBB CONFIG QUIET)
find_package(Imath CONFIG QUIET)
if(WARPCUBES_OPENVDB_INCLUDE_DIR AND WARPCUBES_OPENVDB_LIBRARY AND TARGET TBB::tbb AND TARGET Imath::Imath)
  add_library(warpcubes_openvdb INTERFACE)
  target_include_directories(warpcubes_openvdb SYSTEM INTERFACE ${WARPCUBES_OPENVDB_INCLUDE_DIR})
  target_link_libraries(warpcubes_openvdb INTERFACE ${WARPCUBES_OPENVDB_LIBRARY} TBB::tbb Imath::Imath)
  # The installed package links the same library file and finds TBB again.
  target_link_libraries(warpcubes PRIVATE $<BUILD_INTERFACE:warpcubes_openvdb>
                                          $<INSTALL_INTERFACE:${WARPCUBES_OPENVDB_LIBRARY}> $<INSTALL_INTERFACE:TBB::tbb>)
  string(APPEND WARPCUBES_CONFIG_DEPENDENCIES "find_dependency(TBB)\n")
  target_compile_definitions(warpcubes PRIVATE WARPCUBES_HAVE_OPENVDB=1)
  set(WARPCUBES_HAVE_OPENVDB ON)
  message(STATUS "OpenVDB reader: ${WARPCUBES_OPENVDB_LIBRARY}")
else()
  set(WARPCUBES_HAVE_OPENVDB OFF)
  message(STATUS "OpenVDB not found: .vdb input is disabled")
endif()
# ---- end OpenVDB reader ----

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

# ---- Python module ----------------------------------------------------------------------------
# The extension module `warpcubes` (python/), built for Debian's /usr/bin/python3 by default (another
# python3 may come first on PATH) when its headers (python3-dev) and pybind11 (pybind11-dev) are found.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python interpreter the module is built for")
endif()
find_package(Python3 QUIET COMPONENTS Interpreter Development.Module)
if(Python3_FOUND)
  find_package(pybind11 CONFIG QUIET)
endif()
option(WARPCUBES_BUILD_PYTHON "Build the Python module (needs python3-dev and pybind11-dev)" ON)
if(WARPCUBES_BUILD_PYTHON AND NOT (Python3_FOUND AND pybind11_FOUND))
  message(STATUS "Python 3 headers (python3-dev) or pybind11 (pybind11-dev) not found: the Python module is skipped")
  set(WARPCUBES_BUILD_PYTHON OFF)
endif()
if(WARPCUBES_BUILD_PYTHON)
  # pybind11 would add -flto on its own when this is undefined; the library it links is not LTO-built.
  if(NOT DEFINED CMAKE_INTERPROCEDURAL_OPTIMIZATION)
    set(CMAKE_INTERPROCEDURAL_OPTIMIZATION OFF)
  endif()
  pybind11_add_module(warpcubes_python MODULE python/warpcubes_module.cpp python/numpy_volume.cpp
                      python/surface.cpp)
  set_target_properties(warpcubes_python PROPERTIES OUTPUT_NAME warpcubes
                        LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
  target_compile_options(warpcubes_python PRIVATE -Wall -Wextra)
  target_compile_definitions(warpcubes_python PRIVATE WARPCUBES_VERSION="${PROJECT_VERSION}")
  target_link_libraries(warpcubes_python PRIVATE warpcubes)
  # PREFIX/lib/python3.X/dist-packages on Debian (the interpreter's platlib relative to its prefix; Debian's
  # "local/" is dropped), which /usr/bin/python3 searches when PREFIX is /usr/local.
  execute_process(COMMAND ${Python3_EXECUTABLE} -c
    "import sysconfig; p = sysconfig.get_path('platlib', vars={'base': '', 'platbase': ''}).lstrip('/'); print(p[6:] if p.startswith('local/') else p)"
    OUTPUT_VARIABLE WARPCUBES_PYTHON_PLATLIB OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(WARPCUBES_PYTHON_INSTALL_DIR "${WARPCUBES_PYTHON_PLATLIB}" CACHE STRING
      "Where the Python module is installed, relative to the install prefix")
  install(TARGETS warpcubes_python LIBRARY DESTINATION ${WARPCUBES_PYTHON_INSTALL_DIR})
  message(STATUS "Python module: built for ${Python3_EXECUTABLE}, installed to PREFIX/${WARPCUBES_PYTHON_INSTALL_DIR}")
endif()
# ---- end Python module ------------------------------------------------------------------------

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
