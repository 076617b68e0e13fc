# The monotonic clock every component stamps times with (header only, so the
# register image in plc_interface can use it without depending on a device driver).
add_library(tdh_drivers_clock INTERFACE)
target_include_directories(tdh_drivers_clock INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
