# Configuration and data files: YAML access with errors that name the file and
# key, and atomic file writing. The YAML files themselves live beside this.
tdh_library(tdh_config DIR ${CMAKE_CURRENT_SOURCE_DIR}
  SOURCES src/yaml_reader.cpp src/atomic_file.cpp
  DEPS yaml-cpp)
