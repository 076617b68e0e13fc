# Configuration and data files: YAML access with errors that name the file and
# key, and atomic file writing. The YAML files themselves live beside this.
tdh_library(tdh_config DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES src/yaml_reader.cpp src/atomic_file.cpp
  DEPS yaml-cpp)

# Calibration data files: the sample CSV schema and the stereo model / lens
# distortion YAML files. Separate from tdh_config because it needs the vision
# model types.
tdh_library(tdh_calib_io DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES src/samples_csv.cpp src/model_file.cpp
  DEPS tdh_config tdh_vision)
