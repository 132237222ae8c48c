find_package(Catch2 2 REQUIRED)
include(Catch)

# One Catch2 main shared by every test executable (compiled once).
add_library(hri_catch_main STATIC catch_main.cpp)
target_link_libraries(hri_catch_main PUBLIC Catch2::Catch2)

# hri_add_tests(NAME SOURCES... LIBS ...): a test executable whose Catch2 cases become ctest tests.
function(hri_add_tests name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE hri_catch_main ${T_LIBS})
  target_compile_definitions(${name} PRIVATE
    HRI_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    HRI_BINARY="${PROJECT_BINARY_DIR}/server/hri")
  catch_discover_tests(${name} TEST_PREFIX "${name}:" PROPERTIES TIMEOUT 300)
endfunction()

add_subdirectory(support)
add_subdirectory(storage)
add_subdirectory(fusion)
add_subdirectory(server)
add_subdirectory(api)
add_subdirectory(integration)
if(HRI_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
