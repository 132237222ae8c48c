# Storage benchmarks: plain executables with their own timing loops, run by hand (README.md),
# never by ctest.
function(hri_add_bench name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE hri_storage hri_fusion SQLite::SQLite3)
  target_compile_definitions(${name} PRIVATE HRI_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endfunction()

hri_add_bench(bench_append)
hri_add_bench(bench_latency)
hri_add_bench(bench_reduce)
