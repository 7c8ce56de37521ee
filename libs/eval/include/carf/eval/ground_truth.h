// Ground-truth masks in any of the layouts users bring (docs/eval.md),
// detected by layout, mapped onto the field's queries. Structure is checked
// when opened; masks are decoded when asked for, in the image's original
// frame (the photos' frame, before undistortion).
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "carf/masks/mask_image.h"
#include "carf/masks/queries.h"
#include "carf/masks/workspace_images.h"

namespace carf::eval {

enum class TruthLayout { kInstanceMasks, kInstanceLabels, kRefLerf, kLerfOvs, kQueryFolders };

const char* TruthLayoutName(TruthLayout layout);

class GroundTruth {
 public:
  // InputError when `dir` is in no known layout (naming what was expected)
  // or a file of the layout is malformed. Ground truth for queries the
  // field does not know is skipped with a warning.
  static GroundTruth Open(const std::filesystem::path& dir, const masks::QuerySet& queries);

  TruthLayout layout() const { return layout_; }
  const std::filesystem::path& dir() const { return dir_; }
  const std::vector<std::string>& warnings() const { return warnings_; }
  // DIR/test_views.txt when present (image names, one a line).
  const std::vector<std::string>& test_views() const { return test_views_; }
  // Whether any view has ground truth for the query.
  bool HasQuery(const std::string& query_id) const;
  size_t num_masks() const { return entries_.size(); }

  // The query's mask at the image (by name or stem), or nullopt when there
  // is none. InputError naming the file when its size is not width x height.
  std::optional<masks::MaskImage> Mask(const std::string& query_id, const std::string& image, int width,
                                       int height) const;

 private:
  struct Entry {
    std::string source;  // the file, for messages
    std::function<masks::MaskImage(int width, int height)> load;
  };
  void Add(const std::string& query_id, const std::string& image, Entry entry);

  TruthLayout layout_ = TruthLayout::kQueryFolders;
  std::filesystem::path dir_;
  std::vector<std::string> warnings_, test_views_;
  std::map<std::pair<std::string, std::string>, Entry> entries_;  // (query id, image stem)

  friend struct TruthReaders;
};

// The query's ground truth at a workspace image, warped into the undistorted
// frame the field renders in (as the mask importer warps pseudo masks), or
// nullopt when there is none. InputError when `image` is not one of the
// workspace's images.
std::optional<masks::MaskImage> WarpedTruth(const GroundTruth& gt, const masks::WorkspaceImages& images,
                                            const std::string& query_id, const std::string& image);

}  // namespace carf::eval
