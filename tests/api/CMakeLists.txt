# The API over real loopback HTTP/WebSocket (api_server_test) and its transport-free parts
# (routes_test).
hri_add_tests(api_tests
  SOURCES api_server_test.cpp routes_test.cpp world_routes_test.cpp
  LIBS hri_api hri_test_support SQLite::SQLite3)
target_include_directories(api_tests PRIVATE ${PROJECT_SOURCE_DIR})
# The command stream, lifecycle reports, decisions, the reference navigation client and the
# command webhook, over real loopback HTTP/WebSocket.
hri_add_tests(command_api_tests
  SOURCES command_routes_test.cpp
  LIBS hri_api hri_server_lib hri_test_support SQLite::SQLite3)
target_include_directories(command_api_tests PRIVATE ${PROJECT_SOURCE_DIR})
# Access control: tokens, roles, the permission table (api/auth.h).
hri_add_tests(auth_api_tests
  SOURCES auth_test.cpp safety_test.cpp
  LIBS hri_api hri_test_support SQLite::SQLite3)
target_include_directories(auth_api_tests PRIVATE ${PROJECT_SOURCE_DIR})
