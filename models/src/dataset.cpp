#include "gsh/dataset.h"

#include <algorithm>
#include <system_error>

#include "gsh/io.h"

namespace gsh {
namespace {

namespace fs = std::filesystem;

bool IsHidden(const fs::path& path) {
  const std::string name = path.filename().string();
  return name.empty() || name.front() == '.';
}

// Entries of dir (not recursive), sorted by name; is_directory/is_regular_file follow symlinks.
Result<std::vector<fs::path>> ListSorted(const fs::path& dir, bool directories) {
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  if (ec) return MakeError(ErrorCode::kInvalidArgument, "cannot list " + dir.string() + ": " + ec.message());
  std::vector<fs::path> out;
  for (const fs::directory_entry& entry : it) {
    if (IsHidden(entry.path())) continue;
    const bool match = directories ? entry.is_directory(ec) : entry.is_regular_file(ec);
    if (!ec && match) out.push_back(entry.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

// required: an empty folder is an error (a class must have training files).
Status AddFiles(const fs::path& folder, int label, bool required, std::vector<DatasetItem>& items) {
  Result<std::vector<fs::path>> files = ListSorted(folder, false);
  if (!files) return std::unexpected(files.error());
  std::size_t added = 0;
  for (const fs::path& file : *files) {
    if (!IsSupportedFile(file)) continue;
    Result<bool> mesh = IsMeshFile(file);
    if (!mesh) return std::unexpected(mesh.error());
    items.push_back({file, label, static_cast<int>(items.size()), *mesh});
    ++added;
  }
  if (added == 0 && required) {
    return MakeError(ErrorCode::kInvalidArgument, "class folder " + folder.string() + " holds no supported file");
  }
  return {};
}

}  // namespace

Result<Dataset> ScanDataset(const fs::path& dir) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) return MakeError(ErrorCode::kNotFound, "data directory " + dir.string() + " does not exist");
  if (!fs::is_directory(dir, ec)) {
    return MakeError(ErrorCode::kInvalidArgument, "data path " + dir.string() + " is not a directory");
  }
  Result<std::vector<fs::path>> class_dirs = ListSorted(dir, true);
  if (!class_dirs) return std::unexpected(class_dirs.error());
  if (class_dirs->empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "data directory " + dir.string() + " has no class folders");
  }
  Dataset dataset;
  dataset.root = dir;
  for (const fs::path& class_dir : *class_dirs) {
    const int label = static_cast<int>(dataset.classes.size());
    dataset.classes.push_back(class_dir.filename().string());
    const bool modelnet = fs::is_directory(class_dir / "train", ec) && fs::is_directory(class_dir / "test", ec);
    if (!modelnet) {
      if (Status s = AddFiles(class_dir, label, true, dataset.train); !s) return std::unexpected(s.error());
      continue;
    }
    dataset.modelnet_layout = true;
    if (Status s = AddFiles(class_dir / "train", label, true, dataset.train); !s) return std::unexpected(s.error());
    if (Status s = AddFiles(class_dir / "test", label, false, dataset.test); !s) return std::unexpected(s.error());
  }
  return dataset;
}

}  // namespace gsh
