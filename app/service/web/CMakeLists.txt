# tdh_web: the operator view (page, JSON API, Prometheus metrics, live JPEG)
# on the web server driver (cpp-httplib) and libturbojpeg.
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)  # libturbojpeg0-dev
file(GLOB static_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/static/*)
set(embedded ${CMAKE_CURRENT_BINARY_DIR}/static_files.cpp)
add_custom_command(OUTPUT ${embedded}
  COMMAND ${CMAKE_COMMAND} -DSTATIC_DIR=${CMAKE_CURRENT_SOURCE_DIR}/static -DOUT=${embedded}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  DEPENDS ${static_files} ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  COMMENT "embedding the web page")
tdh_library(tdh_web DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES src/web_service.cpp src/jpeg.cpp src/image_log.cpp ${embedded}
  DEPS tdh_drivers_http tdh_plc_interface tdh_vision tdh_config tdh_calib_io nlohmann_json::nlohmann_json spdlog::spdlog
       ${OpenCV_LIBS} Threads::Threads)
target_link_libraries(tdh_web PRIVATE PkgConfig::TURBOJPEG)
