// Key colour estimation, the chroma distance and despill.
#include <algorithm>
#include <array>
#include <cmath>

#include "modelcap/core/strings.hpp"
#include "modelcap/segment/segmenter.hpp"

namespace modelcap {
namespace {

constexpr int kBins = 64;  // chromaticity histogram bins per axis (b and g chromaticity)

// Visits the pixels of a border strip `b` wide (each pixel once), or every pixel when b <= 0.
template <typename F>
void forBorder(const cv::Mat& img, int b, F&& f) {
  const int w = img.cols, h = img.rows;
  if (b <= 0 || 2 * b >= w || 2 * b >= h) {
    for (int y = 0; y < h; ++y) {
      const cv::Vec3b* row = img.ptr<cv::Vec3b>(y);
      for (int x = 0; x < w; ++x) f(row[x]);
    }
    return;
  }
  for (int y = 0; y < h; ++y) {
    const cv::Vec3b* row = img.ptr<cv::Vec3b>(y);
    if (y < b || y >= h - b) {
      for (int x = 0; x < w; ++x) f(row[x]);
    } else {
      for (int x = 0; x < b; ++x) f(row[x]);
      for (int x = w - b; x < w; ++x) f(row[x]);
    }
  }
}

}  // namespace

double chromaDistance(cv::Vec3b bgr, cv::Vec3b key, double darkBias) {
  const double e = darkBias;
  const double ks = key[0] + key[1] + key[2] + 3 * e;
  const double ps = bgr[0] + bgr[1] + bgr[2] + 3 * e;
  double d2 = 0, g2 = 0;
  for (int c = 0; c < 3; ++c) {
    const double k = (key[c] + e) / ks;
    const double p = (bgr[c] + e) / ps;
    d2 += (p - k) * (p - k);
    g2 += (1.0 / 3.0 - k) * (1.0 / 3.0 - k);
  }
  if (g2 <= 0) return 1.0;
  return std::sqrt(d2 / g2);
}

Result<cv::Vec3b> estimateKeyColour(const cv::Mat& bgr, int borderPx, double minSaturation) {
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    return invalidArgument("estimateKeyColour: need a non-empty CV_8UC3 image");
  }
  std::vector<int> hist(kBins * kBins, 0);
  int64_t total = 0;
  const double minSat2 = minSaturation * minSaturation;
  auto binOf = [&](const cv::Vec3b& p, int* bi, int* gi) {
    const int s = p[0] + p[1] + p[2];
    if (s < 45) return false;  // too dark for a trustworthy chromaticity
    const double cb = double(p[0]) / s, cg = double(p[1]) / s, cr = double(p[2]) / s;
    const double t = 1.0 / 3.0;
    if ((cb - t) * (cb - t) + (cg - t) * (cg - t) + (cr - t) * (cr - t) < minSat2) return false;
    *bi = std::min(kBins - 1, static_cast<int>(cb * kBins));
    *gi = std::min(kBins - 1, static_cast<int>(cg * kBins));
    return true;
  };
  forBorder(bgr, borderPx, [&](const cv::Vec3b& p) {
    ++total;
    int bi, gi;
    if (binOf(p, &bi, &gi)) ++hist[bi * kBins + gi];
  });
  // Mode of the 3x3-smoothed histogram.
  int best = -1, bestCount = 0;
  for (int bi = 0; bi < kBins; ++bi) {
    for (int gi = 0; gi < kBins; ++gi) {
      int s = 0;
      for (int db = -1; db <= 1; ++db) {
        for (int dg = -1; dg <= 1; ++dg) {
          const int b2 = bi + db, g2 = gi + dg;
          if (b2 >= 0 && b2 < kBins && g2 >= 0 && g2 < kBins) s += hist[b2 * kBins + g2];
        }
      }
      if (s > bestCount) {
        bestCount = s;
        best = bi * kBins + gi;
      }
    }
  }
  if (best < 0 || bestCount < std::max<int64_t>(20, total / 10)) {
    return failedPrecondition(
        str("no key colour: only ", bestCount, " of ", total,
            " border pixels share a saturated chromaticity (no blue screen in view?)"));
  }
  const int mb = best / kBins, mg = best % kBins;
  std::array<double, 3> sum{0, 0, 0};
  int64_t n = 0;
  forBorder(bgr, borderPx, [&](const cv::Vec3b& p) {
    int bi, gi;
    if (!binOf(p, &bi, &gi) || std::abs(bi - mb) > 1 || std::abs(gi - mg) > 1) return;
    for (int c = 0; c < 3; ++c) sum[c] += p[c];
    ++n;
  });
  cv::Vec3b key;
  for (int c = 0; c < 3; ++c) key[c] = cv::saturate_cast<uint8_t>(sum[c] / double(n));
  return key;
}

void despillInPlace(cv::Mat& bgr, const cv::Mat& region, cv::Vec3b key) {
  if (bgr.type() != CV_8UC3 || region.type() != CV_8U || region.size() != bgr.size()) return;
  const int k = key[0] >= key[1] && key[0] >= key[2] ? 0 : (key[1] >= key[2] ? 1 : 2);
  const int o1 = (k + 1) % 3, o2 = (k + 2) % 3;
  for (int y = 0; y < bgr.rows; ++y) {
    cv::Vec3b* row = bgr.ptr<cv::Vec3b>(y);
    const uint8_t* m = region.ptr<uint8_t>(y);
    for (int x = 0; x < bgr.cols; ++x) {
      if (!m[x]) continue;
      const uint8_t lim = std::max(row[x][o1], row[x][o2]);
      if (row[x][k] > lim) row[x][k] = lim;
    }
  }
}

}  // namespace modelcap
