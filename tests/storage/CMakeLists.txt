hri_add_tests(storage_tests
  SOURCES events/event_test.cpp events/catalogue_test.cpp migrations_test.cpp event_log_test.cpp
          chain_test.cpp reducer_host_test.cpp
  LIBS hri_storage hri_fusion SQLite::SQLite3 OpenSSL::Crypto)
target_include_directories(storage_tests PRIVATE ${PROJECT_SOURCE_DIR})
