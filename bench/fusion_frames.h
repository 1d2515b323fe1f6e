// Frames shared by bench/fusion.cc and bench/fusion_open3d.cc: analytic garden frames
// (640x480, ground truth depth and labels, 9-class soft scores) and the 50 real 7-Scenes RGB-D
// frames in GEOSEM_SHARED_DATA/rgbd/7scenes-frames-150-199.
#pragma once

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/io/png.h"
#include "geosem/testing/analytic_scene.h"

namespace geosem::bench {

struct BenchFrame {
  PinholeCamera camera;
  Rigid3d cam_from_world;
  DepthImage depth;
  LabelImage labels;
  ClassScores scores;  // 9 channels (ClassTable::FusedIds)
};

// Frame i of n: a robot-height (0.6 m) camera driving along the analytic garden's pavement,
// 70 deg hfov.
inline BenchFrame GardenFrame(const AnalyticScene& scene, int i, int n, double max_depth = 20.0) {
  {
    BenchFrame f;
    f.camera = PinholeCamera::FromHorizontalFov(70.0 * M_PI / 180, 640, 480);
    // Along the pavement strip (y = 0, free of objects), panning left and right.
    const double t = n > 1 ? static_cast<double>(i) / (n - 1) : 0.0;
    const Eigen::Vector3d eye(-6.0 + 12.0 * t, 0.0, 0.6);
    const double yaw = 1.2 * std::sin(0.9 * i);
    const Eigen::Vector3d dir(std::cos(yaw), std::sin(yaw), -0.12);
    f.cam_from_world = LookAt(eye, eye + dir);
    scene.Render(f.camera, f.cam_from_world, max_depth, &f.depth, &f.labels);
    f.scores = SoftScoresFromLabels(f.labels, ClassTable::FusedIds(), 0.8f);
    return f;
  }
}

inline std::vector<BenchFrame> GardenFrames(int n, double max_depth = 20.0) {
  const AnalyticScene scene = AnalyticScene::Garden(7);
  std::vector<BenchFrame> frames;
  for (int i = 0; i < n; ++i) frames.push_back(GardenFrame(scene, i, n, max_depth));
  return frames;
}

inline std::string SevenScenesDir() { return std::string(GEOSEM_SHARED_DATA) + "/rgbd/7scenes-frames-150-199"; }

// The 50 real frames (depth in metres, 0 = invalid), or none if the data is missing.
inline std::vector<BenchFrame> SevenScenesFrames() {
  std::vector<BenchFrame> frames;
  const std::string dir = SevenScenesDir();
  for (int i = 150; i < 200; ++i) {
    char stem[1024];
    std::snprintf(stem, sizeof(stem), "%s/frame-%06d", dir.c_str(), i);
    std::ifstream pose_in(std::string(stem) + ".pose.txt");
    if (!pose_in) return {};
    Eigen::Matrix4d T;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) pose_in >> T(r, c);
    BenchFrame f;
    f.camera = PinholeCamera(585, 585, 320, 240, 640, 480);
    f.cam_from_world = Rigid3d::FromMatrix4(T, std::string(stem) + ".pose.txt", 1e-3).Inverse();
    const Image<uint16_t> raw = io::ReadPngGray16(std::string(stem) + ".depth.png");
    f.depth = DepthImage(raw.width(), raw.height(), 0.0f);
    for (size_t p = 0; p < raw.size(); ++p) {
      const uint16_t v = raw.data()[p];
      f.depth.data()[p] = (v == 0 || v == 65535) ? 0.0f : v * 1e-3f;
    }
    frames.push_back(std::move(f));
  }
  return frames;
}

}  // namespace geosem::bench
