# hri_fusion: reducers and projections (alignment, fusion, dialogue: later issues).
add_library(hri_fusion commands.cpp event_counts.cpp hand_profiles.cpp word_map.cpp)
target_include_directories(hri_fusion PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hri_fusion PUBLIC hri_events)
# Bundled tables (the generic word map), compiled in so an installation without the source tree
# works. Its own symbol: hri_perception's kEmbeddedModels is linked into the same executable.
hri_embed(hri_fusion kEmbeddedFusionModels ${CMAKE_CURRENT_SOURCE_DIR}/models/*.json)
