// The camera-realism effects of configs/rig_paper.yaml (the MYNT EYE D1000
// values of docs/dataset-format.md, "Camera realism") chosen by name, for
// the studies that turn them on and off one at a time
// (tests/sphere_image_realism_test.cc, tests/stereo_planes_lab_test.cc).
#pragma once

#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "datasets/camera_realism.h"
#include "datasets/rig_config.h"

namespace mmcal {

// The camera_realism block of configs/rig_paper.yaml.
inline CameraRealism D1000Realism() {
  return LoadRig((std::filesystem::path(MMCAL_SOURCE_DIR) / "configs" /
                  "rig_paper.yaml")
                     .string())
      .camera_realism;
}

// Sets (on) or clears (off) in *out the effect `name` ("lens_blur",
// "defocus", "photon", "vignetting", "gamma", "jpeg", or "all") as `all`
// has it. An unknown name fails the calling test.
inline void SetEffect(const std::string& name, bool on,
                      const CameraRealism& all, CameraRealism* out) {
  const CameraRealism& from = on ? all : CameraRealism{};
  CameraRealism& r = *out;
  if (name == "lens_blur") {
    r.blur_sigma_centre_px = from.blur_sigma_centre_px;
    r.blur_sigma_corner_px = from.blur_sigma_corner_px;
  } else if (name == "defocus") {
    r.defocus = from.defocus;
    r.focus_distance_m = from.focus_distance_m;
    r.f_number = from.f_number;
    r.pixel_pitch_um = from.pixel_pitch_um;
  } else if (name == "photon") {
    r.sensor_noise = from.sensor_noise;
    r.gain_dn_per_e = from.gain_dn_per_e;
    r.full_well_e = from.full_well_e;
    r.read_noise_e = from.read_noise_e;
  } else if (name == "vignetting") {
    r.vignetting = from.vignetting;
    r.vignetting_coefficients = from.vignetting_coefficients;
  } else if (name == "gamma") {
    r.gamma = from.gamma;
  } else if (name == "jpeg") {
    r.jpeg_quality = from.jpeg_quality;
  } else if (name == "all") {
    r = from;
  } else if (name != "none") {
    ADD_FAILURE() << "unknown effect '" << name << "'";
  }
}

// The effects of D1000Realism() named in `names`: "+"-separated names
// turned on in order, a name after "-" turned off ("none": every effect
// off, "all": every one; "all-jpeg": every one but JPEG).
inline CameraRealism Effects(const std::string& names) {
  const CameraRealism all = D1000Realism();
  CameraRealism r;
  std::string token;
  bool on = true;
  const auto apply = [&] {
    if (!token.empty()) SetEffect(token, on, all, &r);
    token.clear();
  };
  for (const char c : names) {
    if (c == '+' || c == '-') {
      apply();
      on = c == '+';
    } else {
      token += c;
    }
  }
  apply();
  return r;
}

// The effect sets a study runs: MMCAL_EFFECTS's comma-separated list
// ("none,all,all-jpeg"), else `defaults`.
inline std::vector<std::string> EffectSetsFromEnv(
    std::vector<std::string> defaults) {
  const char* list = std::getenv("MMCAL_EFFECTS");
  if (list == nullptr) return defaults;
  std::vector<std::string> sets;
  std::stringstream in(list);
  for (std::string set; std::getline(in, set, ',');) sets.push_back(set);
  return sets;
}

}  // namespace mmcal
