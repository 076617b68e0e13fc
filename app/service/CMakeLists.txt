# tdh_service: the headless service behind `tdh-vision run` (app/tdh-vision/cmd_run.cpp):
# its config sections, the systemd notify protocol, the model store, the
# in-situ calibration solver, logging, and the loop itself. The loop needs the
# drivers and the PLC contract; it is built once they exist.
set(service_sources
  src/service_config.cpp src/sd_notify.cpp src/model_store.cpp src/calibration_solver.cpp src/state_log.cpp)
set(service_deps tdh_config tdh_calib_io tdh_vision spdlog::spdlog Threads::Threads)
set(loop_deps tdh_plc_interface tdh_drivers_modbus)
set(have_loop ON)
foreach(dep IN LISTS loop_deps)
  if(NOT TARGET ${dep})
    set(have_loop OFF)
  endif()
endforeach()
if(have_loop)
  file(GLOB loop_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/loop/*.cpp)
  list(APPEND service_sources ${loop_sources})
  list(APPEND service_deps ${loop_deps})
  if(TARGET tdh_drivers_can)
    list(APPEND service_deps tdh_drivers_can)
  endif()
  # The frame source adapter on the camera drivers; without them the service
  # still serves the fieldbuses (not calibrated, camera not ok).
  if(TARGET tdh_drivers_camera)
    file(GLOB camera_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/camera/*.cpp)
    list(APPEND service_deps tdh_drivers_camera)
  else()
    file(GLOB camera_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/no_camera/*.cpp)
  endif()
  list(APPEND service_sources ${camera_sources})
endif()
# The operator's web page, when its libraries are there.
tdh_add_existing_subdirs(web)
if(have_loop AND TARGET tdh_web)
  list(APPEND service_deps tdh_web)
endif()
tdh_library(tdh_service DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES ${service_sources}
  DEPS ${service_deps})
if(have_loop)
  target_compile_definitions(tdh_service PUBLIC TDH_SERVICE_LOOP=1)
endif()
# The loop keeps the web snapshot's plain data whether or not the page is built.
target_include_directories(tdh_service PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/web/include)
if(have_loop AND TARGET tdh_web)
  target_compile_definitions(tdh_service PRIVATE TDH_SERVICE_WEB=1)
endif()
