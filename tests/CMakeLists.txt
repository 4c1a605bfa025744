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
  # ---- volume format round trips ----
  # NIfTI (nibabel), VTK legacy and MetaImage (python3-vtk9) and TIFF (python3-tifffile) against NRRD.
  add_test(NAME FormatRoundTrip
           COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/format_roundtrip.py $<TARGET_FILE:warpcubes_cli>)
  set_tests_properties(FormatRoundTrip PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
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

# ---- Python module tests ------------------------------------------------------------------------
# Run by the interpreter the module was built for (Debian's /usr/bin/python3), importing the module
# from the build tree. They exit 77 (skipped) without numpy; the scikit-image comparisons are
# skipped one by one without python3-skimage.
if(TARGET warpcubes_python)
  foreach(WARPCUBES_PY_TEST marching_cubes module)
    add_test(NAME Python_${WARPCUBES_PY_TEST}
             COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_${WARPCUBES_PY_TEST}.py)
    set_tests_properties(Python_${WARPCUBES_PY_TEST} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300
                         ENVIRONMENT "PYTHONPATH=$<TARGET_FILE_DIR:warpcubes_python>")
  endforeach()
  add_test(NAME Python_install
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_install.py ${CMAKE_COMMAND}
                   ${PROJECT_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/python_install_work)
  set_tests_properties(Python_install PROPERTIES TIMEOUT 300)
endif()
# ---- end Python module tests --------------------------------------------------------------------

# ---- OpenVDB reader test --------------------------------------------------------------------------
# Its own executable (OpenVDB's headers are slow to compile), built when the library was built with
# OpenVDB (Debian: libopenvdb-dev). It writes its .vdb files with OpenVDB's own API.
if(WARPCUBES_HAVE_OPENVDB)
  add_executable(warpcubes_openvdb_tests ${CMAKE_CURRENT_SOURCE_DIR}/openvdb/openvdb_test.cpp)
  target_compile_options(warpcubes_openvdb_tests PRIVATE -Wall -Wextra)
  target_include_directories(warpcubes_openvdb_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(warpcubes_openvdb_tests PRIVATE warpcubes warpcubes_openvdb GTest::gtest GTest::gtest_main)
  target_compile_definitions(warpcubes_openvdb_tests PRIVATE WARPCUBES_CLI="$<TARGET_FILE:warpcubes_cli>")
  add_dependencies(warpcubes_openvdb_tests warpcubes_cli)
  gtest_discover_tests(warpcubes_openvdb_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endif()
# ---- end OpenVDB reader test ----------------------------------------------------------------------

# ---- DICOM round trip (pydicom) -------------------------------------------------------------------
# A series written with pydicom (Debian: python3-pydicom) against the same data as NRRD; skipped (77)
# without pydicom.
if(DEBIAN_PYTHON3)
  add_test(NAME DicomRoundTrip
           COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/dicom_roundtrip.py $<TARGET_FILE:warpcubes_cli>
                   ${CMAKE_CURRENT_BINARY_DIR}/dicom_roundtrip)
  set_tests_properties(DicomRoundTrip PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
# ---- end DICOM round trip -------------------------------------------------------------------------

# ---- mesh writers and the HTML report, checked from Python ----------------------------------------
# Independent readers for .ply/.vtp/.glb (VTK, and parsers written in the script), the report's HTML
# against the --stats JSON of the same run, and the report rendered by headless Chromium. Each exits
# 77 (skipped) when its optional package (python3-numpy + python3-vtk9, chromium) is absent.
if(DEBIAN_PYTHON3)
  add_test(NAME WriterCrossCheck
           COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/writer_crosscheck.py $<TARGET_FILE:warpcubes_cli>)
  add_test(NAME ReportMatchesStats
           COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/report_check.py $<TARGET_FILE:warpcubes_cli>)
  add_test(NAME ReportRendersInChromium
           COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/report_check.py $<TARGET_FILE:warpcubes_cli> --render)
  set_tests_properties(WriterCrossCheck ReportMatchesStats ReportRendersInChromium
                       PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
# ---- end mesh writers and the HTML report ---------------------------------------------------------
