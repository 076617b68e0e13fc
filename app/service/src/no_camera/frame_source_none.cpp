// Built when the camera drivers are not: the service runs its fieldbuses
// and reports the cameras as not ok.
#include "tdh/config/yaml_reader.hpp"
#include "tdh/service/frame_source.hpp"

namespace tdh::service {

std::unique_ptr<FrameSource> open_frame_source(const config::YamlReader&) { return nullptr; }

}  // namespace tdh::service
