// Small valid inputs for the fuzz targets: the seeds of their corpora
// (written by fuzz_make_seeds) and the valid companions a target writes
// beside the file it fuzzes (e.g. cameras.bin and points3D.bin beside a
// fuzzed images.bin). Every one comes from the toolkit's own writers, so the
// targets start from files the real stages produce.
#pragma once

#include <map>
#include <string>

namespace carf::fuzz {

// File name -> content. Each call returns the same bytes (built once).
using FileSet = std::map<std::string, std::string>;

// cameras/images/points3D in binary (.bin) and text (.txt).
const FileSet& TinyColmapModel();
// A COLMAP database.db with two cameras, three images and two verified pairs.
const std::string& TinyDatabase();
// An Inria PLY of three Gaussians (SH degree 1).
const std::string& TinyPly();
// A text model folder: config.json, vocab.txt, model.safetensors.
const FileSet& TinyTextModel();
// queries.txt and queries.json for the queries "q000" and "q001".
const FileSet& TinyQueries();
// Mask inputs: "mask.png" (8 x 6), "candidates.json" (naming q000/view_000_0.png),
// "coco.json" (RLE, compressed RLE and polygons), "reflerf.json" (naming mask.png).
const FileSet& TinyMasks();
// pairs.tsv of two pairs.
const std::string& TinyPairs();
// workspace.json of a workspace with a done and a failed stage and a split.
const std::string& TinyWorkspaceManifest();
// gaussians/checkpoint/state.bin of a three-Gaussian pretraining.
const std::string& TinyPretrainCheckpoint();
// field/: config.json, field.safetensors, and checkpoint/state.bin.
const FileSet& TinyField();
// The JSON the field checkpoint's "match" must equal, and its parameter count.
const std::string& TinyFieldCheckpointMatch();
size_t TinyFieldNumParams();
// A PINHOLE cameras.txt and its images.txt (what carf_query --camera reads).
const FileSet& TinyPinholeCameras();
// test_views.txt.
const std::string& TinyViewList();

}  // namespace carf::fuzz
