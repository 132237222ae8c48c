hri_add_tests(server_tests
  SOURCES config_test.cpp multimodal_eval_test.cpp replay_test.cpp sensing_attention_test.cpp
    speech_input_test.cpp speech_wiring_test.cpp people_wiring_test.cpp eval_report_test.cpp
  LIBS hri_server_lib hri_test_support)
target_include_directories(server_tests PRIVATE ${PROJECT_SOURCE_DIR})
add_dependencies(server_tests hri)  # multimodal_eval_test runs the built CLI
