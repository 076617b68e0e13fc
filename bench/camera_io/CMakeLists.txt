# Shared-memory camera ring cost: publishing and reading one 640x480 stereo
# pair (drivers/camera ShmRingWriter / ShmSource). Prints figures only.
if(TARGET tdh_drivers_camera)
  add_executable(bench_camera_io camera_io_bench.cpp)
  target_link_libraries(bench_camera_io PRIVATE tdh_drivers_camera benchmark::benchmark tdh_warnings)
endif()
