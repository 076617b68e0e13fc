# Pure computation: camera models, least squares, triangulation, detection,
# geometry, kinematics, filters. No files, sockets, clocks or logging here.
# Sources are picked up by glob so that each area adds files without editing
# this list.
file(GLOB vision_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
tdh_library(tdh_vision DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES ${vision_sources}
  DEPS Eigen3::Eigen ${OpenCV_LIBS})
target_include_directories(tdh_vision SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
