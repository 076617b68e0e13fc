# The box's own web server on cpp-httplib (Debian's libcpp-httplib-dev): the
# connection handling around it (header size and time limits, slow readers,
# connection floods, read-only methods) and its counters. The routes are the
# application's (app/service/web).
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)  # libcpp-httplib-dev
tdh_library(tdh_drivers_http DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES src/server.cpp
  DEPS tdh_config spdlog::spdlog Threads::Threads)
target_link_libraries(tdh_drivers_http PRIVATE PkgConfig::HTTPLIB)
