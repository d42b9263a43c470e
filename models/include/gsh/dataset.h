#pragma once
// A labelled data directory: one sub-folder per class (names sorted; symlinks followed), every
// supported file in it (gsh::IsSupportedFile) one object instance. When a class folder holds
// train/ and test/ sub-folders (the ModelNet layout) its files are taken from those instead:
// train/ for training, test/ kept apart for an evaluator. Hidden entries (".name") are ignored;
// folders are not searched recursively.

#include <filesystem>
#include <string>
#include <vector>

#include "gsh/error.h"

namespace gsh {

struct DatasetItem {
  std::filesystem::path path;
  int label = 0;         // index into Dataset::classes
  int group = 0;         // object-instance id, unique within its list (train or test)
  bool is_mesh = false;  // faces (views can be rendered) rather than bare points
  // A point file of a whole object (ResolvePointFiles in gsh/training.h): its views are rendered
  // like a mesh's, from a random subset of kDenseViewSamples of its points. Not set by the scan.
  bool complete_points = false;
};

struct Dataset {
  std::filesystem::path root;
  std::vector<std::string> classes;  // sorted folder names
  std::vector<DatasetItem> train;    // every object, or train/ only in the ModelNet layout
  std::vector<DatasetItem> test;     // test/ files of ModelNet-layout classes; empty otherwise
  bool modelnet_layout = false;      // some class folder had train/ and test/
};

// Errors: kNotFound when dir does not exist; kInvalidArgument when it is not a directory, has no
// class folders, or a class has no training file (the message names the folder); errors of
// IsMeshFile on an unreadable file.
Result<Dataset> ScanDataset(const std::filesystem::path& dir);

}  // namespace gsh
