// Reading and writing COLMAP sparse models in COLMAP's binary (.bin) and text
// (.txt) formats, byte-compatible with COLMAP 3.8.
//
// Stream functions read/write one file's content (so tests use string
// streams); folder functions handle cameras/images/points3D together. Readers
// throw InputError naming the file and the cause (truncated, bad model id,
// malformed line). Folder writers write every file atomically.
#pragma once

#include <filesystem>
#include <iosfwd>
#include <map>
#include <string>

#include "carf/colmap/reconstruction.h"

namespace carf::colmap {

namespace fs = std::filesystem;

enum class ModelFormat { kBinary, kText };

// Binary streams (little-endian, as COLMAP writes on x86).
std::map<camera_t, Camera> ReadCamerasBinary(std::istream& in);
std::map<image_t, Image> ReadImagesBinary(std::istream& in);
std::map<point3D_t, Point3D> ReadPoints3DBinary(std::istream& in);
void WriteCamerasBinary(const std::map<camera_t, Camera>& cameras, std::ostream& out);
void WriteImagesBinary(const std::map<image_t, Image>& images, std::ostream& out);
void WritePoints3DBinary(const std::map<point3D_t, Point3D>& points, std::ostream& out);

// Text streams (COLMAP's comment headers, 17 significant digits).
std::map<camera_t, Camera> ReadCamerasText(std::istream& in);
std::map<image_t, Image> ReadImagesText(std::istream& in);
std::map<point3D_t, Point3D> ReadPoints3DText(std::istream& in);
void WriteCamerasText(const std::map<camera_t, Camera>& cameras, std::ostream& out);
void WriteImagesText(const std::map<image_t, Image>& images, std::ostream& out);
void WritePoints3DText(const std::map<point3D_t, Point3D>& points, std::ostream& out);

// One file by path, binary or text by its extension (.bin / .txt); InputError
// naming the file.
std::map<camera_t, Camera> ReadCamerasFile(const fs::path& path);
std::map<image_t, Image> ReadImagesFile(const fs::path& path);

// Which format a folder holds: binary when cameras.bin, images.bin and
// points3D.bin exist, text when the three .txt files do; throws InputError
// otherwise (naming what is missing).
ModelFormat DetectModelFormat(const fs::path& dir);
bool IsModelDirectory(const fs::path& dir);

// Reads a folder in whichever format it holds and runs Reconstruction::Check().
Reconstruction ReadReconstruction(const fs::path& dir);
Reconstruction ReadReconstruction(const fs::path& dir, ModelFormat format);

// Writes the three files (creating `dir`), each atomically.
void WriteReconstruction(const Reconstruction& rec, const fs::path& dir, ModelFormat format);

}  // namespace carf::colmap
