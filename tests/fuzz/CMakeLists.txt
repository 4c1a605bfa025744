# libFuzzer harnesses (configure with -DWARPCUBES_FUZZ=ON and clang; run tests/scripts/fuzz.sh).
# One reader harness per entry of read_harnesses in read_check.hpp (its name, extension and kind are
# listed there only): adding a format is one line of that table.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/read_check.hpp read_check_text)
string(REGEX MATCHALL "{\"[a-z0-9]+\", \"\\.[a-z.]+\", ReadKind::" harness_entries "${read_check_text}")
set(WARPCUBES_FUZZ_TARGETS)
foreach(entry ${harness_entries})
  string(REGEX REPLACE "^{\"([a-z0-9]+)\".*" "\\1" name "${entry}")
  add_executable(fuzz_read_${name} ${CMAKE_CURRENT_SOURCE_DIR}/read_fuzzer.cpp)
  target_compile_definitions(fuzz_read_${name} PRIVATE WARPCUBES_FUZZ_HARNESS="${name}")
  list(APPEND WARPCUBES_FUZZ_TARGETS fuzz_read_${name})
endforeach()
# Every entry of the table must have matched: a line the pattern misses would lose a harness.
string(REGEX MATCHALL "ReadKind::[a-z]+}" table_entries "${read_check_text}")
list(LENGTH WARPCUBES_FUZZ_TARGETS harness_count)
list(LENGTH table_entries table_count)
if(NOT harness_count EQUAL table_count OR harness_count EQUAL 0)
  message(FATAL_ERROR "tests/fuzz: ${harness_count} reader harnesses matched, ${table_count} entries in read_check.hpp")
endif()
add_executable(fuzz_extract ${CMAKE_CURRENT_SOURCE_DIR}/extract_fuzzer.cpp)
list(APPEND WARPCUBES_FUZZ_TARGETS fuzz_extract)

foreach(target ${WARPCUBES_FUZZ_TARGETS})
  target_compile_options(${target} PRIVATE -Wall -Wextra)
  target_link_libraries(${target} PRIVATE warpcubes)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined)
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
endforeach()
add_custom_target(fuzzers DEPENDS ${WARPCUBES_FUZZ_TARGETS})
