#pragma once
// The page's files, compiled into the binary from app/service/web/static/
// (the box serves them itself: a rig has no internet, so no CDN).
#include <string_view>
#include <vector>

namespace tdh::web {

struct StaticFile {
  const char* path;          // "/index.html"
  const char* content_type;
  std::string_view body;
};
const std::vector<StaticFile>& static_files();

}  // namespace tdh::web
