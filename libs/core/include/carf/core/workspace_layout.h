// Where each stage's files live inside a workspace (docs/workspace.md), as
// named paths relative to its root: every stage and the pipeline use these,
// so a moved file is one edit here.
#pragma once

namespace carf::layout {

// The manifest: stage records, the split (workspace.h).
inline constexpr const char* kManifest = "workspace.json";
// carf_sfm (or an imported COLMAP workspace).
inline constexpr const char* kColmapDatabase = "colmap/database.db";
inline constexpr const char* kSparseModel = "colmap/sparse/0";
inline constexpr const char* kUndistortedImages = "colmap/undistorted/images";
inline constexpr const char* kUndistortedModel = "colmap/undistorted/sparse";
// carf_pretrain.
inline constexpr const char* kGaussiansDir = "gaussians";
inline constexpr const char* kGaussiansPly = "gaussians/point_cloud.ply";
inline constexpr const char* kPretrainCheckpoint = "gaussians/checkpoint/state.bin";
inline constexpr const char* kPretrainCheckpointLog = "gaussians/checkpoint/log.csv";
// carf_import_masks.
inline constexpr const char* kQueriesJson = "queries.json";
inline constexpr const char* kMasksDir = "masks";
inline constexpr const char* kMasksManifest = "masks/manifest.json";
// carf_mine_pairs.
inline constexpr const char* kPairsDir = "pairs";
inline constexpr const char* kPairsTsv = "pairs/pairs.tsv";
inline constexpr const char* kUnpairedTsv = "pairs/unpaired.tsv";
// carf_train.
inline constexpr const char* kFieldDir = "field";
inline constexpr const char* kFieldConfig = "field/config.json";
inline constexpr const char* kFieldTensors = "field/field.safetensors";
inline constexpr const char* kFieldLog = "field/log.csv";
inline constexpr const char* kFieldCheckpoint = "field/checkpoint/state.bin";
inline constexpr const char* kFieldCheckpointLog = "field/checkpoint/log.csv";
// carf_query --all-queries (the render stage) and carf_eval.
inline constexpr const char* kRendersDir = "renders";
inline constexpr const char* kRendersIndex = "renders/index.csv";
inline constexpr const char* kEvalDir = "eval";
inline constexpr const char* kEvalSummary = "eval/summary.json";

}  // namespace carf::layout
