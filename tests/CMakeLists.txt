find_package(Catch2 2 REQUIRED)
include(Catch)

# One Catch2 main shared by every test executable (compiled once).
add_library(hri_catch_main STATIC catch_main.cpp)
target_link_libraries(hri_catch_main PUBLIC Catch2::Catch2)

# hri_add_tests(NAME SOURCES... LIBS ...): a test executable whose Catch2 cases become ctest tests.
# SERIAL: each case runs alone (real-time scenes whose timing other tests' load would stretch).
function(hri_add_tests name)
  cmake_parse_arguments(T "SERIAL" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE hri_catch_main ${T_LIBS})
  target_compile_definitions(${name} PRIVATE
    HRI_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    HRI_BINARY="${PROJECT_BINARY_DIR}/server/hri")
  if(T_SERIAL)
    catch_discover_tests(${name} TEST_PREFIX "${name}:" PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
  else()
    catch_discover_tests(${name} TEST_PREFIX "${name}:" PROPERTIES TIMEOUT 300)
  endif()
endfunction()

add_subdirectory(support)
add_subdirectory(storage)
add_subdirectory(perception)
add_subdirectory(fusion)
add_subdirectory(server)
add_subdirectory(api)
add_subdirectory(integration)
add_subdirectory(e2e)
if(HRI_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

# The dashboard (web/) end to end in headless chromium (tests/web/README.md): `npm ci` from the
# lock file on first use, then `hri serve` on a free port and a scripted scenario. Exit 77 (no
# chromium, or npm could not install playwright-core) is a skip, printed as such.
find_program(HRI_NODE node)
if(HRI_NODE)
  add_test(NAME web_dashboard
    COMMAND ${HRI_NODE} ${PROJECT_SOURCE_DIR}/tests/web/run.mjs
      --hri ${PROJECT_BINARY_DIR}/server/hri --out ${PROJECT_BINARY_DIR}/web-artifacts)
  set_tests_properties(web_dashboard PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 RUN_SERIAL TRUE)
else()
  message(WARNING "node not found: the dashboard's browser tests are skipped (scripts/install-deps.sh)")
endif()

# Formatting is checked like MRPT's check-clang-format.yml: every C++ file in the tree must be
# unchanged by clang-format with the repository's .clang-format.
find_program(CLANG_FORMAT clang-format)
if(CLANG_FORMAT)
  file(GLOB_RECURSE hri_format_files CONFIGURE_DEPENDS
    ${PROJECT_SOURCE_DIR}/storage/*.cpp ${PROJECT_SOURCE_DIR}/storage/*.h
    ${PROJECT_SOURCE_DIR}/perception/*.cpp ${PROJECT_SOURCE_DIR}/perception/*.h
    ${PROJECT_SOURCE_DIR}/fusion/*.cpp ${PROJECT_SOURCE_DIR}/fusion/*.h
    ${PROJECT_SOURCE_DIR}/api/*.cpp ${PROJECT_SOURCE_DIR}/api/*.h
    ${PROJECT_SOURCE_DIR}/server/*.cpp ${PROJECT_SOURCE_DIR}/server/*.h
    ${PROJECT_SOURCE_DIR}/tests/*.cpp ${PROJECT_SOURCE_DIR}/tests/*.h)
  add_test(NAME clang_format COMMAND ${CLANG_FORMAT} --dry-run -Werror ${hri_format_files})
else()
  message(WARNING "clang-format not found: the formatting check is skipped")
endif()
