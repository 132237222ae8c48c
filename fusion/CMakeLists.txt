# hri_fusion: reducers and projections (the world model and object selection, alignment, PRS and
# fusion, the dialogue manager, the command book, word maps, profiles).
add_library(hri_fusion alignment.cpp command_table.cpp commands.cpp dialogue.cpp event_counts.cpp
  emotion.cpp hand_profiles.cpp people.cpp prs.cpp selection.cpp word_map.cpp world.cpp)
target_include_directories(hri_fusion PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hri_fusion PUBLIC hri_events)
# Bundled tables (the generic word map, the command table), compiled in so an installation without
# the source tree works. Its own symbol: hri_perception's kEmbeddedModels is linked into the same
# executable.
hri_embed(hri_fusion kEmbeddedFusionModels ${CMAKE_CURRENT_SOURCE_DIR}/models/*.json)
