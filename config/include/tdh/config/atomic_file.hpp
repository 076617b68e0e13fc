#pragma once
// Writing files so that a reader never sees half of one: the content goes to
// a temporary file in the same directory, is fsync'ed, then renamed over the
// target and the directory is fsync'ed. A crash at any point leaves either
// the old file or the new one, never a mixture.
#include <string>

namespace tdh::config {

// Throws std::runtime_error naming the path on any failure; the target is
// then untouched and the temporary file removed.
void write_file_atomic(const std::string& path, const std::string& content);

// Copies `path` to `backup_path` atomically (used to keep the previous model).
void copy_file_atomic(const std::string& path, const std::string& backup_path);

std::string read_file(const std::string& path);  // throws naming the path

}  // namespace tdh::config
