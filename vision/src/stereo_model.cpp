#include "tdh/vision/stereo_model.hpp"

namespace tdh::vision {

const char* to_string(ModelMethod m) {
  switch (m) {
    case ModelMethod::dlt: return "dlt";
    case ModelMethod::sdlt: return "sdlt";
    case ModelMethod::refined: return "refined";
    case ModelMethod::affine: return "affine";
  }
  return "unknown";
}

std::optional<ModelMethod> model_method_from_string(const std::string& s) {
  if (s == "dlt") return ModelMethod::dlt;
  if (s == "sdlt") return ModelMethod::sdlt;
  if (s == "refined") return ModelMethod::refined;
  if (s == "affine") return ModelMethod::affine;
  return std::nullopt;
}

}  // namespace tdh::vision
