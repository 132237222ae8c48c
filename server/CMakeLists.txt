# The `hri` executable: main, configuration, wiring, and the command line.
add_library(hri_server_lib STATIC config.cpp eval.cpp)
target_include_directories(hri_server_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hri_server_lib PUBLIC hri_events PRIVATE OpenSSL::Crypto hri_perception)

add_executable(hri main.cpp)
target_compile_definitions(hri PRIVATE HRI_VERSION="${PROJECT_VERSION}" HRI_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(hri PRIVATE hri_server_lib hri_api hri_storage hri_fusion hri_perception)
