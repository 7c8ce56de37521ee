carf_add_library(NAME masks
  SOURCES src/queries.cc src/mask_image.cc src/mask_io.cc src/coco_rle.cc src/candidate_voting.cc
          src/frame_warp.cc src/workspace_images.cc src/mask_sources.cc src/import_masks_stage.cc
  DEPS carf::core carf::colmap ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
