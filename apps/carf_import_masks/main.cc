// carf_import_masks: brings queries and 2D pseudo masks into a workspace
// (docs/masks.md). Writes WS/queries.json, WS/masks/<query_id>/<image>.png
// and WS/masks/manifest.json.
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "carf/core/app.h"
#include "carf/masks/import_masks_stage.h"

namespace {

int RunImportMasks(int argc, char** argv) {
  CLI::App app{"Import referring queries and 2D pseudo masks (PNG folders, candidate sets, COCO RLE/polygon JSON, "
               "Ref-LERF scenes) into a workspace, in the undistorted frame training uses."};
  carf::CommonFlags common;
  carf::masks::ImportMasksOptions options;
  std::string workspace, queries, masks, format = "auto";
  app.add_option("-w,--workspace", workspace, "Workspace folder (after carf_sfm)")->required();
  app.add_option("--queries", queries, "queries.txt: id<TAB>text[<TAB>object] or text per line (not for reflerf)");
  app.add_option("--masks", masks, "Mask folder, or a COCO .json file")->required();
  app.add_option("--format", format, "auto, png, candidates, coco or reflerf")->capture_default_str();
  app.add_option("--max-area-fraction", options.voting.max_area_fraction,
                 "Candidate voting drops candidates covering more than this fraction of the image")
      ->capture_default_str();
  app.add_flag("--resize", options.resize,
               "Resample masks whose size matches neither the original nor the undistorted image (nearest neighbour)");
  app.add_flag("--keep-empty", options.keep_empty, "Store empty masks as \"no object in this view\" instead of skipping");
  app.add_flag("--force", options.force, "Import even when the masks are up to date");
  app.add_flag("--check", options.check, "Print whether the stage is up to date (exit 0) or would run and why (exit 3); change nothing");
  common.Add(app);
  int exit_code = 0;
  if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
  common.Apply();

  options.workspace = workspace;
  options.queries_file = queries;
  options.masks = masks;
  options.format = carf::masks::ParseMaskFormat(format);
  const carf::masks::ImportMasksResult result = carf::masks::RunImportMasksStage(options);
  std::cout << carf::masks::FormatImportMasksSummary(result) << std::flush;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return carf::RunApp("carf_import_masks", [&] { return RunImportMasks(argc, argv); });
}
