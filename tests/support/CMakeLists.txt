# hri_test_support: loopback HTTP/WebSocket clients for the API tests and benchmarks. Beast is
# private to api_client.cpp; the header uses std types only.
add_library(hri_test_support STATIC api_client.cpp)
target_include_directories(hri_test_support PUBLIC ${PROJECT_SOURCE_DIR})
find_package(OpenSSL REQUIRED COMPONENTS SSL)  # the wss client (WsOptions::tls_ca)
target_link_libraries(hri_test_support PRIVATE Boost::system Threads::Threads OpenSSL::SSL)
