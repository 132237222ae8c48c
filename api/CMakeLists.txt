# hri_api: REST + WebSocket on one port. Beast/Asio stay inside api/*.cpp (only api_server.cpp
# includes Beast; routes.cpp is plain nlohmann-json), so dependants never compile Beast.
add_library(hri_api
  api_server.cpp
  routes.cpp
  auth.cpp
  teaching_routes.cpp
  speech_routes.cpp
  replay_routes.cpp
  command_routes.cpp
  nav_client.cpp
  world_routes.cpp
  user_routes.cpp
  emotion_routes.cpp
  erasure.cpp)
target_include_directories(hri_api PUBLIC ${PROJECT_SOURCE_DIR})
# TLS (ApiOptions::tls_cert, the nav client's https/wss): OpenSSL's SSL library, private too.
find_package(OpenSSL REQUIRED COMPONENTS SSL)
target_link_libraries(hri_api
  PUBLIC hri_storage hri_fusion
  PRIVATE Boost::system Threads::Threads OpenSSL::SSL)
