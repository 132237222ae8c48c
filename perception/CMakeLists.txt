# hri_perception: frame sources, imaging, and the recognisers that turn frames into events.
# OpenCV, Eigen, libfreenect and espeak-ng stay PRIVATE (STYLE "What each folder owns"): the
# headers show plain frames, the Source interface and event types. Each subfolder is one part:
#   (top)     frames, sources, the perception pipeline and its events
#   vision/   skin colour model, face detection and tracking
#   sources/  kinect, fakenect, recorded folders
#   sim/      the simulated scene: scenarios, renderer, scripted people
#   pointing/ pointing vectors (eye-hand line, forearm by PCA + RANSAC), hri eval pointing
#   emotion/  body joints (BVH + FK), Table 7-1 features, LDA + RBF-SVM + Nelder-Mead, hri eval emotion
#   speech/   WAV I/O, speech recognition (pocketsphinx), the robot's voice (espeak-ng)
#   identity/ face identification (eye alignment, Tan-Triggs, LBP), hri eval identity
file(GLOB hri_perception_sources CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/vision/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/hands/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/pointing/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/emotion/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/speech/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/sources/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/identity/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/sim/*.cpp)
add_library(hri_perception STATIC ${hri_perception_sources})
target_include_directories(hri_perception PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hri_perception
  PUBLIC hri_events Threads::Threads
  PRIVATE ${HRI_OPENCV_LIBS} Eigen3::Eigen PkgConfig::ESPEAK_NG PkgConfig::ALSA hri_pocketsphinx)
# Image files through libpng and libjpeg (vision/image_io.h), not OpenCV's imgcodecs: that
# module alone loads ~110 shared libraries (~30 MB resident) into `hri serve`.
find_package(PNG REQUIRED)
find_package(JPEG REQUIRED)
target_link_libraries(hri_perception PRIVATE PNG::PNG JPEG::JPEG)
# zlib reads the gzip-compressed depth text of the NTU dataset (vision/ntu_dataset.cpp).
find_package(ZLIB REQUIRED)
target_link_libraries(hri_perception PRIVATE ZLIB::ZLIB)
target_compile_definitions(hri_perception PRIVATE
  HRI_OPENCV_DATA_DIR="/usr/share/opencv4")
if(HRI_WITH_FREENECT)
  # Debian's libfreenect-dev puts the fakenect replay library (same soname) in a folder of its
  # own; the fakenect source starts its capture child with that folder on LD_LIBRARY_PATH.
  target_link_libraries(hri_perception PRIVATE PkgConfig::FREENECT)
  target_compile_definitions(hri_perception PUBLIC HRI_WITH_FREENECT=1)
  target_compile_definitions(hri_perception PRIVATE HRI_FAKENECT_DIR="${FREENECT_LIBDIR}/fakenect")
endif()
# Bundled scenarios and models, compiled in so an installation without the source tree works.
hri_embed(hri_perception kEmbeddedScenarios ${CMAKE_CURRENT_SOURCE_DIR}/sim/scenarios/*.json)
hri_embed(hri_perception kEmbeddedModels ${CMAKE_CURRENT_SOURCE_DIR}/models/*.json)
