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

find_program(DEBIAN_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(DEBIAN_PYTHON3)
  add_test(NAME VtkFlyingEdgesCrossCheck
           COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/vtk_crosscheck.py $<TARGET_FILE:warpcubes_cli>)
  set_tests_properties(VtkFlyingEdgesCrossCheck PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()

# ---- CLI progress bar ----
# Runs the CLI with stderr on a pseudo terminal (Python's pty module), then on a file.
if(DEBIAN_PYTHON3)
  add_test(NAME CliProgressBar
           COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/progress_bar.py $<TARGET_FILE:warpcubes_cli>)
  set_tests_properties(CliProgressBar PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
# ---- end CLI progress bar ----

add_test(NAME InstalledPackageConsumer
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_work -P ${CMAKE_CURRENT_SOURCE_DIR}/scripts/install_consumer.cmake)
set_tests_properties(InstalledPackageConsumer PROPERTIES TIMEOUT 300)

# ---- CGAL self-intersection test --------------------------------------------------------------
# Its own executable, built only when CGAL is installed (Debian: libcgal-dev): CGAL's headers
# compile slowly, and keeping them out of warpcubes_tests keeps that binary fast to build.
find_package(CGAL QUIET)
if(CGAL_FOUND)
  add_executable(warpcubes_cgal_tests ${CMAKE_CURRENT_SOURCE_DIR}/cgal/self_intersection_test.cpp)
  target_compile_options(warpcubes_cgal_tests PRIVATE -Wall -Wextra)
  target_include_directories(warpcubes_cgal_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(warpcubes_cgal_tests PRIVATE warpcubes CGAL::CGAL GTest::gtest GTest::gtest_main)
  gtest_discover_tests(warpcubes_cgal_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
else()
  message(STATUS "CGAL not found: the self-intersection test (warpcubes_cgal_tests) is skipped")
endif()
# ---- end CGAL self-intersection test ------------------------------------------------------------

# Real CT and MRI scans shipped in Debian packages (installed by the README's test command).
add_test(NAME RealScans COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scripts/real_scans.sh $<TARGET_FILE:warpcubes_cli>
                                ${CMAKE_CURRENT_BINARY_DIR}/real_scans)
set_tests_properties(RealScans PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)

add_test(NAME CiRunsTheReadmeTestCommand COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scripts/ci_matches_readme.sh ${PROJECT_SOURCE_DIR})
