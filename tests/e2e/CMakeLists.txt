# The demo scenarios end to end (issue 12): the real `hri` binary playing bundled scenarios in
# real time, the reference navigation client in this process, replay and verify of each log.
# SERIAL: the scenes run in real time; the navigation client's steps are wall-clock, the scene's
# script is frame time, and demo 5's stop must come while the command still runs.
hri_add_tests(e2e_tests SERIAL
  SOURCES e2e_test.cpp demo7_test.cpp
  LIBS hri_api hri_storage hri_perception hri_test_support)
target_include_directories(e2e_tests PRIVATE ${PROJECT_SOURCE_DIR})
add_dependencies(e2e_tests hri)
