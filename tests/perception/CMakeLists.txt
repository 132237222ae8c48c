# One test executable per part of perception/, each globbing its own folder.
foreach(part IN ITEMS top vision sources sim hands speech pointing identity emotion)
  if(part STREQUAL "top")
    file(GLOB part_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
    set(test_name perception_test)
  else()
    file(GLOB part_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/*_test.cpp)
    set(test_name perception_${part}_test)
  endif()
  if(part_sources)
    hri_add_tests(${test_name} SOURCES ${part_sources}
      LIBS hri_perception hri_storage ${OpenCV_LIBS})
  endif()
endforeach()
