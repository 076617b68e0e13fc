#pragma once
// The active stereo model on disk. Installing is two atomic steps (each a
// write to a temporary file in the same directory, fsync of the file, rename,
// fsync of the directory; config::write_file_atomic): the current model is
// copied to the backup, then the new one replaces it. A crash or kill -9 at
// any instant leaves `path` holding either the old or the new model,
// complete, and the backup holding the model before one of them. A kill
// between creating a temporary file and renaming it leaves that temporary
// behind; the next load() or install() removes it.
#include "tdh/config/model_file.hpp"
#include "tdh/vision/stereo_model.hpp"

#include <optional>
#include <string>

namespace tdh::service {

enum class ModelSource { none, active, backup };
const char* to_string(ModelSource s);

struct LoadedModel {
  ModelSource source = ModelSource::none;
  std::optional<vision::StereoModel> model;
  config::CameraSerials cameras;  // the camera pair the file records (empty: none)
  config::ModelNotes notes;       // the file's notes: the choice, the surveyed arm error (cameras as above)
  std::string error;  // why the active file (and the backup) could not be used; empty if none existed
};

class ModelStore {
 public:
  ModelStore(std::string path, std::string backup_path);

  // The active model; when it exists but is unreadable, the backup. No file
  // at all is not an error: the box is then simply not calibrated. Removes
  // the temporaries an interrupted install left (the service calls this once
  // at start, when no install can be running).
  LoadedModel load() const;
  // Backs up the current model (if any) and writes the new one. Returns an
  // error message, empty on success; the active file is intact on failure.
  // `cameras`: the camera pair to record with it; `keep_notes`: keep the
  // active file's other notes (CONFIRM_CAMERAS rewrites the same model),
  // else `notes` (the choice and its reason, the surveyed arm error).
  std::string install(const vision::StereoModel& model, const config::CameraSerials& cameras = {},
                      bool keep_notes = false, const config::ModelNotes& notes = {}) const;

  // Deletes the temporary files of interrupted writes of `path` and
  // `backup_path` (the names config::write_file_atomic gives them); returns
  // how many. Never touches any other file.
  int remove_stale_temporaries() const;

  const std::string& path() const { return path_; }
  const std::string& backup_path() const { return backup_path_; }

 private:
  std::string path_;
  std::string backup_path_;
};

}  // namespace tdh::service
