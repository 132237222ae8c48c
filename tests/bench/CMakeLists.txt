# Storage benchmarks: plain executables with their own timing loops, run by hand (README.md),
# never by ctest.
function(hri_add_bench name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE hri_storage hri_fusion SQLite::SQLite3)
  target_compile_definitions(${name} PRIVATE HRI_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endfunction()

hri_add_bench(bench_append)
hri_add_bench(bench_latency)
hri_add_bench(bench_reduce)

# API benchmarks: real HTTP/WebSocket over loopback, in-process log and server (bench_http,
# bench_stream) or the real `hri serve` process (bench_rss).
function(hri_add_api_bench name)
  hri_add_bench(${name})
  target_link_libraries(${name} PRIVATE hri_api hri_test_support)
  target_compile_definitions(${name} PRIVATE HRI_BINARY="${PROJECT_BINARY_DIR}/server/hri")
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
endfunction()

hri_add_api_bench(bench_http)
hri_add_api_bench(bench_stream)
hri_add_api_bench(bench_rss)
add_dependencies(bench_rss hri)
# The stop path through every reducer serve runs (server/reducers.h) to the command stream.
hri_add_api_bench(bench_stop)
target_link_libraries(bench_stop PRIVATE hri_server_lib)

# Imaging and the fakenect path (perception/imaging.h, perception/sources): per-frame costs and a
# 30 fps replay through the real fakenect library.
if(HRI_WITH_FREENECT)
  hri_add_bench(bench_imaging)
  target_link_libraries(bench_imaging PRIVATE hri_perception)
  target_compile_definitions(bench_imaging PRIVATE HRI_BINARY="${PROJECT_BINARY_DIR}/server/hri")
  add_dependencies(bench_imaging hri)
endif()
# Perception benchmark: face detection and tracking on real NTU frames (skips without the data).
hri_add_bench(bench_faces)
target_link_libraries(bench_faces PRIVATE hri_perception ${OpenCV_LIBS})
target_include_directories(bench_faces PRIVATE ${PROJECT_SOURCE_DIR})
# Simulator benchmark: render speed of the simulated scene (no storage involved).
hri_add_bench(bench_sim)
target_link_libraries(bench_sim PRIVATE hri_perception)
target_include_directories(bench_sim PRIVATE ${PROJECT_SOURCE_DIR})
# Hand tracker benchmark: the two-hand particle filter on simulated VGA frames.
hri_add_bench(bench_hands)
target_link_libraries(bench_hands PRIVATE hri_perception ${OpenCV_LIBS})
target_include_directories(bench_hands PRIVATE ${PROJECT_SOURCE_DIR})
# Motion gesture benchmark: microseconds per push into the FSM recogniser (no data needed).
hri_add_bench(bench_motion)
target_link_libraries(bench_motion PRIVATE hri_perception)
target_include_directories(bench_motion PRIVATE ${PROJECT_SOURCE_DIR})
# Emotion benchmark: one frame classified and one training with the Nelder-Mead search (shared data).
hri_add_bench(bench_emotion)
target_link_libraries(bench_emotion PRIVATE hri_perception)
target_include_directories(bench_emotion PRIVATE ${PROJECT_SOURCE_DIR})
# Posture benchmark: one hand posture (segment, rectify, match 20 templates) on real NTU frames.
hri_add_bench(bench_postures)
target_link_libraries(bench_postures PRIVATE hri_perception ${OpenCV_LIBS})
target_include_directories(bench_postures PRIVATE ${PROJECT_SOURCE_DIR})
# Speech benchmark: real-time factor of the pocketsphinx recogniser (domain and general modes) on
# real Speech Commands clips and pocketsphinx's test recordings; the decoder is loaded once.
hri_add_bench(bench_speech)
target_link_libraries(bench_speech PRIVATE hri_perception)
target_include_directories(bench_speech PRIVATE ${PROJECT_SOURCE_DIR})
# Pointing benchmark: the pointing stage per frame on the simulator's `pointing` scenario.
hri_add_bench(bench_pointing)
target_link_libraries(bench_pointing PRIVATE hri_perception)
target_include_directories(bench_pointing PRIVATE ${PROJECT_SOURCE_DIR})
# Identity benchmark: encode + identify one ORL face crop against 50 people x 5 templates, with
# OpenCV's LBPH recogniser as the same-run baseline.
hri_add_bench(bench_identity)
target_link_libraries(bench_identity PRIVATE hri_perception ${OpenCV_LIBS} opencv_face)
target_include_directories(bench_identity PRIVATE ${PROJECT_SOURCE_DIR})
# The whole loop (issue 12): per-frame perception cost in real time, pointing -> decision and
# stop latencies through the real server and navigation client, and a soak (--soak S).
hri_add_api_bench(bench_loop)
target_link_libraries(bench_loop PRIVATE hri_perception)
add_dependencies(bench_loop hri)
