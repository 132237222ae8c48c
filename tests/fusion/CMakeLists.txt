hri_add_tests(fusion_tests
  SOURCES commands_test.cpp dialogue_test.cpp emotion_test.cpp event_counts_test.cpp
    hand_profiles_test.cpp people_test.cpp prs_test.cpp selection_test.cpp word_map_test.cpp
    world_test.cpp
  LIBS hri_fusion)
target_include_directories(fusion_tests PRIVATE ${PROJECT_SOURCE_DIR})
