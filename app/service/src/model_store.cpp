#include "tdh/service/model_store.hpp"

#include "tdh/config/atomic_file.hpp"
#include "tdh/config/model_file.hpp"

#include <exception>
#include <filesystem>

namespace tdh::service {

const char* to_string(ModelSource s) {
  switch (s) {
    case ModelSource::none: return "none";
    case ModelSource::active: return "active";
    case ModelSource::backup: return "backup";
  }
  return "unknown";
}

ModelStore::ModelStore(std::string path, std::string backup_path)
    : path_(std::move(path)), backup_path_(std::move(backup_path)) {}

int ModelStore::remove_stale_temporaries() const {
  int removed = 0;
  for (const std::string& target : {path_, backup_path_}) {
    const std::filesystem::path t(target);
    const std::filesystem::path dir = t.parent_path().empty() ? std::filesystem::path(".") : t.parent_path();
    // config::write_file_atomic's mkstemp template: ".<name>.tmpXXXXXX".
    const std::string prefix = "." + t.filename().string() + ".tmp";
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
      const std::string name = e.path().filename().string();
      if (name.size() != prefix.size() + 6 || name.compare(0, prefix.size(), prefix) != 0) continue;
      std::error_code type_ec;
      if (!e.is_regular_file(type_ec)) continue;
      std::error_code rm_ec;
      if (std::filesystem::remove(e.path(), rm_ec)) ++removed;
    }
  }
  return removed;
}

namespace {

// The weak-perspective model is the accuracy report's comparison (thesis
// 6.1.6); the pipe locator needs camera centres, which an affine camera does
// not have. A file of it at the model path is refused, as a broken one is.
vision::StereoModel load_serving_model(const std::string& path) {
  vision::StereoModel m = config::load_model(path);
  if (m.method == vision::ModelMethod::affine) {
    throw config::ConfigError(path, "method",
                              "an affine (weak-perspective) model is for comparison in tdh-calib only; the box "
                              "needs a pinhole model (dlt, sdlt or refined)");
  }
  return m;
}

}  // namespace

LoadedModel ModelStore::load() const {
  (void)remove_stale_temporaries();
  LoadedModel r;
  std::error_code ec;
  if (std::filesystem::exists(path_, ec)) {
    try {
      r.model = load_serving_model(path_);
      r.notes = config::load_model_notes(path_);
      r.cameras = r.notes.cameras;
      r.source = ModelSource::active;
      return r;
    } catch (const std::exception& e) {
      r.error = e.what();
    }
  }
  if (!r.error.empty() && std::filesystem::exists(backup_path_, ec)) {
    try {
      r.model = load_serving_model(backup_path_);
      r.notes = config::load_model_notes(backup_path_);
      r.cameras = r.notes.cameras;
      r.source = ModelSource::backup;
    } catch (const std::exception& e) {
      r.error += "; backup: " + std::string(e.what());
    }
  }
  return r;
}

std::string ModelStore::install(const vision::StereoModel& model, const config::CameraSerials& cameras,
                                bool keep_notes, const config::ModelNotes& new_notes) const {
  try {
    config::ModelNotes notes = keep_notes ? config::ModelNotes{} : new_notes;
    std::error_code nec;
    if (keep_notes && std::filesystem::exists(path_, nec)) {
      try {
        notes = config::load_model_notes(path_);
      } catch (const std::exception&) {
        notes = {};  // an unreadable file has no notes worth keeping
      }
    }
    notes.cameras = cameras;
    const std::filesystem::path dir = std::filesystem::path(path_).parent_path();
    if (!dir.empty()) std::filesystem::create_directories(dir);
    (void)remove_stale_temporaries();
    std::error_code ec;
    if (std::filesystem::exists(path_, ec)) {
      // Only a readable model is worth keeping as the backup.
      bool readable = true;
      try {
        (void)load_serving_model(path_);
      } catch (const std::exception&) {
        readable = false;
      }
      if (readable) config::copy_file_atomic(path_, backup_path_);
    }
    config::save_model(path_, model, notes);
    (void)config::load_model(path_);  // what was written reads back
    return {};
  } catch (const std::exception& e) {
    return e.what();
  }
}

}  // namespace tdh::service
