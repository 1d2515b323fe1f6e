#include "geosem/net/resample.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "geosem/core/depth_fill.h"

namespace geosem::net {

cv::Mat ResizeRgb(const ImageRgb& rgb, int width, int height) {
  cv::Mat src(rgb.height(), rgb.width(), CV_8UC3, const_cast<Rgb8*>(rgb.data()));
  cv::Mat out;
  if (rgb.width() == width && rgb.height() == height) return src.clone();
  cv::resize(src, out, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  return out;
}

cv::Mat ResizeLabels(const LabelImage& labels, int width, int height) {
  cv::Mat src(labels.height(), labels.width(), CV_8U, const_cast<uint8_t*>(labels.data()));
  cv::Mat out;
  cv::resize(src, out, cv::Size(width, height), 0, 0, cv::INTER_NEAREST);
  return out;
}

cv::Mat ResizeDepthNearest(const DepthImage& depth, int width, int height) {
  cv::Mat src(depth.height(), depth.width(), CV_32F);
  for (size_t i = 0; i < depth.size(); ++i) {
    const float z = depth.data()[i];
    src.ptr<float>()[i] = ValidDepth(z) ? z : 0.f;
  }
  cv::Mat out;
  cv::resize(src, out, cv::Size(width, height), 0, 0, cv::INTER_NEAREST);
  return out;
}

namespace {
void FinishLambda(const cv::Mat& ml, const cv::Mat& m, cv::Mat* lambda, cv::Mat* mask) {
  lambda->create(m.size(), CV_32F);
  mask->create(m.size(), CV_32F);
  for (int y = 0; y < m.rows; ++y) {
    const float* a = ml.ptr<float>(y);
    const float* b = m.ptr<float>(y);
    float* l = lambda->ptr<float>(y);
    float* k = mask->ptr<float>(y);
    for (int x = 0; x < m.cols; ++x) {
      const bool ok = b[x] >= 0.5f;
      k[x] = ok ? 1.f : 0.f;
      l[x] = ok ? a[x] / b[x] : 0.f;
    }
  }
}
}  // namespace

void RawDepthToLambda(const DepthImage& depth, int width, int height, cv::Mat* lambda, cv::Mat* mask) {
  cv::Mat ml(depth.height(), depth.width(), CV_32F), m(depth.height(), depth.width(), CV_32F);
  for (size_t i = 0; i < depth.size(); ++i) {
    const float z = depth.data()[i];
    const bool ok = ValidDepth(z);
    m.ptr<float>()[i] = ok ? 1.f : 0.f;
    ml.ptr<float>()[i] = ok ? -std::log(z) : 0.f;
  }
  if (depth.width() == width && depth.height() == height) {
    *lambda = ml;
    *mask = m;
    return;
  }
  cv::Mat ml2, m2;
  cv::resize(ml, ml2, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  cv::resize(m, m2, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  FinishLambda(ml2, m2, lambda, mask);
}

void ResizeLambda(const cv::Mat& lambda, const cv::Mat& mask, int width, int height, cv::Mat* lambda_out,
                  cv::Mat* mask_out) {
  cv::Mat ml = lambda.mul(mask), ml2, m2;
  const int interp = (width < lambda.cols) ? cv::INTER_AREA : cv::INTER_LINEAR;
  cv::resize(ml, ml2, cv::Size(width, height), 0, 0, interp);
  cv::resize(mask, m2, cv::Size(width, height), 0, 0, interp);
  FinishLambda(ml2, m2, lambda_out, mask_out);
}

cv::Mat FillLambda(const cv::Mat& lambda, const cv::Mat& mask, float center) {
  DepthImage z(lambda.cols, lambda.rows);
  for (int y = 0; y < lambda.rows; ++y)
    for (int x = 0; x < lambda.cols; ++x)
      z(x, y) = mask.at<float>(y, x) >= 0.5f ? std::exp(-lambda.at<float>(y, x)) : 0.f;
  const std::vector<float> f = FillLambdaFromDepth(z, center);
  cv::Mat out(lambda.rows, lambda.cols, CV_32F);
  std::copy(f.begin(), f.end(), out.ptr<float>());
  return out;
}

std::vector<float> FillLambdaFromDepth(const DepthImage& depth, float center) {
  const DepthImage filled = FillHolesBackground(depth);
  std::vector<float> out(filled.size());
  for (size_t i = 0; i < out.size(); ++i) {
    const float z = filled.data()[i];
    out[i] = ValidDepth(z) ? -std::log(z) : center;
  }
  return out;
}

BilinearPlane::BilinearPlane(const float* src, int src_w, int src_h, int dst_w, int dst_h) : src_(src), src_w_(src_w) {
  auto axis = [](int n_src, int n_dst, std::vector<int>* a, std::vector<int>* b, std::vector<float>* l) {
    const float scale = float(n_src) / float(n_dst);
    a->resize(n_dst), b->resize(n_dst), l->resize(n_dst);
    for (int i = 0; i < n_dst; ++i) {
      const float p = std::max(0.f, (float(i) + 0.5f) * scale - 0.5f);
      const int i0 = std::min(int(p), n_src - 1);
      (*a)[i] = i0;
      (*b)[i] = std::min(i0 + 1, n_src - 1);
      (*l)[i] = p - float(i0);
    }
  };
  axis(src_w, dst_w, &x0_, &x1_, &lx_);
  axis(src_h, dst_h, &y0_, &y1_, &ly_);
}

}  // namespace geosem::net
