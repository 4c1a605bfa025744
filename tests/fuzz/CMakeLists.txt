# libFuzzer harnesses (configure with -DWARPCUBES_FUZZ=ON and clang; run tests/scripts/fuzz.sh).
# One reader harness per format: adding a format is one entry "NAME EXTENSION IS_MESH" below.
set(WARPCUBES_FUZZ_READERS
    nrrd .nrrd 0
    nhdr .nhdr 0
    npy .npy 0
    ply .ply 1
    obj .obj 1
    stl .stl 1
    off .off 1
    nii .nii 0
    niigz .nii.gz 0
    mha .mha 0
    vtk .vtk 0
    glb .glb 1
    vtp .vtp 1
    tif .tif 0)
# DICOM (GDCM) and OpenVDB have no harness: GDCM takes about a second per input under the fuzzer's
# instrumentation, and OpenVDB can hang on crafted input. Their corpora (tests/fuzz/corpus/read_dcm,
# tests/bad_input/{dicom,openvdb}) are replayed by the regular suite.

set(WARPCUBES_FUZZ_TARGETS)
list(LENGTH WARPCUBES_FUZZ_READERS entries)
math(EXPR last "${entries} - 1")
foreach(i RANGE 0 ${last} 3)
  math(EXPR j "${i} + 1")
  math(EXPR k "${i} + 2")
  list(GET WARPCUBES_FUZZ_READERS ${i} name)
  list(GET WARPCUBES_FUZZ_READERS ${j} extension)
  list(GET WARPCUBES_FUZZ_READERS ${k} is_mesh)
  add_executable(fuzz_read_${name} ${CMAKE_CURRENT_SOURCE_DIR}/read_fuzzer.cpp)
  target_compile_definitions(fuzz_read_${name} PRIVATE WARPCUBES_FUZZ_EXTENSION="${extension}"
                                                       WARPCUBES_FUZZ_MESH=${is_mesh})
  list(APPEND WARPCUBES_FUZZ_TARGETS fuzz_read_${name})
endforeach()
add_executable(fuzz_extract ${CMAKE_CURRENT_SOURCE_DIR}/extract_fuzzer.cpp)
list(APPEND WARPCUBES_FUZZ_TARGETS fuzz_extract)

foreach(target ${WARPCUBES_FUZZ_TARGETS})
  target_compile_options(${target} PRIVATE -Wall -Wextra)
  target_link_libraries(${target} PRIVATE warpcubes)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined)
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
endforeach()
add_custom_target(fuzzers DEPENDS ${WARPCUBES_FUZZ_TARGETS})
