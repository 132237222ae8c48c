# hri_events: the envelope and vocabulary (nlohmann-json only).
add_library(hri_events
  events/status.cpp
  events/event.cpp
  events/catalogue.cpp)
target_include_directories(hri_events PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hri_events PUBLIC nlohmann_json::nlohmann_json)
hri_embed(hri_events kEmbeddedSchemas ${CMAKE_CURRENT_SOURCE_DIR}/events/schema/*.json)

# hri_storage: the SQLite log, migrations, subscriptions, reducer host, chain, crypto.
add_library(hri_storage
  crypto.cpp
  sqlite_util.cpp
  migrations.cpp
  event_log.cpp
  reducer_host.cpp
  chain.cpp)
target_include_directories(hri_storage PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hri_storage
  PUBLIC hri_events Threads::Threads
  PRIVATE SQLite::SQLite3 OpenSSL::Crypto)
hri_embed(hri_storage kEmbeddedMigrations ${PROJECT_SOURCE_DIR}/migrations/*.sql)
