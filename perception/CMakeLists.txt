# hri_perception: frame and audio sources and recognisers (later issues). For now only the sink
# interface through which perception emits events, so it is header-only.
add_library(hri_perception INTERFACE)
target_include_directories(hri_perception INTERFACE ${PROJECT_SOURCE_DIR})
target_link_libraries(hri_perception INTERFACE hri_events)
