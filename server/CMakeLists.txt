# The `hri` executable: main, configuration, wiring, and the command line.
add_library(hri_server_lib STATIC command_webhook.cpp config.cpp emotion_command.cpp eval.cpp
  eval_report.cpp
  hands_wiring.cpp
  multimodal_eval.cpp reducers.cpp replay.cpp sensing.cpp speech_input.cpp speech_training.cpp
  speech_wiring.cpp people_wiring.cpp emotion_wiring.cpp sim_scene.cpp memory_status.cpp)
target_include_directories(hri_server_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hri_server_lib PUBLIC hri_events hri_perception hri_storage hri_fusion hri_api
  PRIVATE OpenSSL::Crypto SQLite::SQLite3)  # SQLite: replay's VACUUM INTO snapshot copy

add_executable(hri main.cpp)
target_compile_definitions(hri PRIVATE HRI_VERSION="${PROJECT_VERSION}" HRI_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(hri PRIVATE hri_server_lib hri_api hri_storage hri_fusion hri_perception)
