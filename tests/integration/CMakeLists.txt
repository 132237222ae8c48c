# The real `hri` binary as a child process, over real loopback HTTP and WebSocket.
hri_add_tests(integration_tests
  SOURCES serve_test.cpp sensing_test.cpp hands_test.cpp speech_test.cpp
    speech_recognition_test.cpp dialogue_test.cpp replay_test.cpp world_test.cpp people_test.cpp
    emotion_test.cpp
  LIBS hri_storage hri_perception hri_test_support SQLite::SQLite3)
target_include_directories(integration_tests PRIVATE ${PROJECT_SOURCE_DIR})
add_dependencies(integration_tests hri)
if(HRI_WITH_FREENECT)
  target_link_libraries(integration_tests PRIVATE PkgConfig::FREENECT)
endif()

# TLS on a non-loopback bind (issue 11): its own executable, so it needs no perception build.
hri_add_tests(tls_tests
  SOURCES tls_test.cpp
  LIBS hri_api hri_storage hri_test_support)
target_include_directories(tls_tests PRIVATE ${PROJECT_SOURCE_DIR})
add_dependencies(tls_tests hri)
