#include "modelcap/evaluation/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "modelcap/core/status.hpp"

namespace modelcap {

double maskIou(const cv::Mat& a, const cv::Mat& b) {
  MC_CHECK(a.size() == b.size(), "maskIou: masks of different sizes");
  cv::Mat i, u;
  cv::bitwise_and(a != 0, b != 0, i);
  cv::bitwise_or(a != 0, b != 0, u);
  const int nu = cv::countNonZero(u);
  return nu == 0 ? 1.0 : static_cast<double>(cv::countNonZero(i)) / nu;
}

cv::Mat maskBoundary(const cv::Mat& mask) {
  const cv::Mat m = mask != 0;
  cv::Mat er;
  cv::erode(m, er, cv::getStructuringElement(cv::MORPH_CROSS, {3, 3}), {-1, -1}, 1,
            cv::BORDER_CONSTANT, cv::Scalar(0));
  return m - er;
}

BoundaryError boundaryError(const cv::Mat& estimate, const cv::Mat& truth) {
  MC_CHECK(estimate.size() == truth.size(), "boundaryError: masks of different sizes");
  BoundaryError e;
  const cv::Mat be = maskBoundary(estimate), bt = maskBoundary(truth);
  const int ne = cv::countNonZero(be), nt = cv::countNonZero(bt);
  if (ne == 0 && nt == 0) return e;
  if (ne == 0 || nt == 0) {
    e.mean = e.max = std::hypot(estimate.cols, estimate.rows);
    return e;
  }
  double sum = 0;
  int n = 0;
  for (int pass = 0; pass < 2; ++pass) {
    const cv::Mat& from = pass == 0 ? be : bt;
    const cv::Mat& to = pass == 0 ? bt : be;
    cv::Mat dist;
    cv::distanceTransform(255 - to, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    for (int y = 0; y < from.rows; ++y) {
      const uint8_t* f = from.ptr<uint8_t>(y);
      const float* d = dist.ptr<float>(y);
      for (int x = 0; x < from.cols; ++x) {
        if (!f[x]) continue;
        sum += d[x];
        ++n;
        e.max = std::max(e.max, static_cast<double>(d[x]));
      }
    }
  }
  e.mean = sum / n;
  return e;
}

int LabelCounts::pixels() const {
  int n = 0;
  for (int t : truth) n += t;
  return n;
}

double LabelCounts::accuracy() const {
  int h = 0;
  for (int k : hit) h += k;
  const int n = pixels();
  return n ? static_cast<double>(h) / n : 1.0;
}

LabelCounts countLabels(const cv::Mat& estimate, const cv::Mat& truth, const cv::Mat& where) {
  MC_CHECK(estimate.size() == truth.size() && truth.size() == where.size() &&
               estimate.type() == CV_8U && truth.type() == CV_8U && where.type() == CV_8U,
           "countLabels: needs three CV_8U images of one size");
  LabelCounts c;
  for (int y = 0; y < where.rows; ++y) {
    const uint8_t* w = where.ptr<uint8_t>(y);
    const uint8_t* a = estimate.ptr<uint8_t>(y);
    const uint8_t* b = truth.ptr<uint8_t>(y);
    for (int x = 0; x < where.cols; ++x) {
      if (!w[x]) continue;
      ++c.truth[b[x]];
      c.hit[b[x]] += a[x] == b[x];
    }
  }
  return c;
}

double labelAgreement(const cv::Mat& estimate, const cv::Mat& truth, const cv::Mat& where,
                      int* pixels) {
  const LabelCounts c = countLabels(estimate, truth, where);
  if (pixels) *pixels = c.pixels();
  return c.accuracy();
}

}  // namespace modelcap
