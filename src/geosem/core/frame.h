// The frame types every stage passes around: one camera view and one stereo pair. They hold
// images, the camera and its pose, and nothing about where they came from, so stereo/, the
// network and the pipeline take frames without depending on a file format (io/ reads them).
#pragma once

#include "geosem/core/camera.h"
#include "geosem/core/image.h"
#include "geosem/core/pose.h"

namespace geosem {

// One camera image with everything known about it. Optional parts are empty when absent or not
// requested.
struct View {
  int cam = -1;
  int frame = -1;
  ImageRgb rgb;
  PinholeCamera camera;
  Rigid3d cam_from_world;
  LabelImage labels;  // GT labels (_gtr.png) when present
  DepthImage depth;   // GT depth (_dmap.bin) when present
};

struct StereoFrame {
  View left, right;  // left = vcam_2i, right = vcam_2i+1
};

}  // namespace geosem
