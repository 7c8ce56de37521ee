// carf_synth: writes a synthetic table-top scene with exact ground truth
// (images, queries, pseudo masks, true cameras, instance masks).
#include <CLI/CLI.hpp>

#include "carf/core/app.h"
#include "carf/core/log.h"
#include "carf/synthscene/synth_scene_writer.h"

namespace {

int RunSynth(int argc, char** argv) {
  carf::synth::SynthOptions o;
  CLI::App app{"Render a synthetic table-top scene with ground truth for referring segmentation."};
  carf::CommonFlags common;
  common.Add(app);
  app.add_option("--seed", o.seed, "random seed: the whole scene is a function of it and the size flags");
  app.add_option("--out", o.out_dir, "output folder (created; must be empty unless --overwrite)")->required();
  app.add_flag("--overwrite", o.overwrite, "replace an existing carf_synth folder");
  app.add_option("--views", o.cameras.num_views, "number of views")->capture_default_str();
  app.add_option("--rings", o.cameras.num_rings, "camera rings around the table")->capture_default_str();
  app.add_option("--width", o.cameras.width, "image width (px)")->capture_default_str();
  app.add_option("--height", o.cameras.height, "image height (px)")->capture_default_str();
  app.add_option("--fov", o.cameras.fov_x_degrees, "horizontal field of view (degrees)")->capture_default_str();
  app.add_option("--format", o.cameras.image_extension, "image format: jpg or png")->capture_default_str();
  app.add_option("--jpeg-quality", o.jpeg_quality, "JPEG quality")->capture_default_str();
  app.add_option("--objects", o.scene.num_objects, "objects on the table (2..12)")->capture_default_str();
  app.add_option("--shadow-samples", o.render.shadow_samples, "shadow rays per sub-sample")->capture_default_str();
  app.add_option("--test-every", o.test_every, "every Nth view is a test view without pseudo masks (0: none)")
      ->capture_default_str();
  app.add_option("--candidates", o.candidates, "also write K candidate masks per (query, view)")->capture_default_str();
  app.add_option("--mask-noise", o.masks.boundary_noise_px, "pseudo-mask boundary noise (px)")->capture_default_str();
  app.add_option("--p-empty", o.masks.empty_probability, "probability of no pseudo mask")->capture_default_str();
  app.add_option("--p-distractor", o.masks.distractor_probability, "probability of a mask on a similar object")
      ->capture_default_str();
  app.add_option("--p-holes", o.masks.hole_probability, "probability of holes in a pseudo mask")->capture_default_str();
  app.add_option("--p-missed", o.masks.missed_part_probability, "probability of a missed part")->capture_default_str();
  int exit_code = 0;
  if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
  common.Apply();

  o.command = "carf_synth";
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--overwrite" || arg == "--quiet" || arg == "--verbose") continue;
    o.command += " " + arg;
  }
  const carf::synth::SynthSummary s = carf::synth::WriteSynthScene(o);
  carf::log::Info("wrote {}: {} views ({} test), {} objects, {} queries; pseudo masks {} target / {} distractor / "
                  "{} empty; render {:.1f} s, total {:.1f} s",
                  o.out_dir.string(), s.num_views, s.num_test_views, s.num_objects, s.num_queries, s.masks_target,
                  s.masks_distractor, s.masks_empty, s.render_seconds, s.total_seconds);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return carf::RunApp("carf_synth", [&] { return RunSynth(argc, argv); });
}
