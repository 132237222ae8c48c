# libFuzzer targets (clang only): cmake -DCMAKE_CXX_COMPILER=clang++ -DHRI_BUILD_FUZZERS=ON.
# scripts/fuzz.sh builds and runs them. Shaped like Beast's test/fuzz/.
foreach(name fuzz_event_json fuzz_http_request)
  add_executable(${name} ${name}.cpp)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(${name} PRIVATE HRI_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
target_link_libraries(fuzz_event_json PRIVATE hri_events)
target_link_libraries(fuzz_http_request PRIVATE hri_api hri_storage)
