# hri_fusion: reducers and projections (alignment, fusion, dialogue: later issues).
add_library(hri_fusion event_counts.cpp hand_profiles.cpp)
target_include_directories(hri_fusion PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hri_fusion PUBLIC hri_events)
