// Key colour estimation, the chroma distance and despill.
#include <algorithm>
#include <array>
#include <cmath>

#include "modelcap/core/strings.hpp"
#include "modelcap/segment/segmenter.hpp"

namespace modelcap {
namespace {

constexpr int kBins = 64;  // chromaticity histogram bins per axis (b and g chromaticity)

// Visits every `s`-th pixel (in x and y) of a border strip `b` wide (each pixel once), or of
// the whole image when b <= 0.
template <typename F>
void forBorder(const cv::Mat& img, int b, int s, F&& f) {
  const int w = img.cols, h = img.rows;
  if (b <= 0 || 2 * b >= w || 2 * b >= h) {
    for (int y = 0; y < h; y += s) {
      const cv::Vec3b* row = img.ptr<cv::Vec3b>(y);
      for (int x = 0; x < w; x += s) f(row[x]);
    }
    return;
  }
  for (int y = 0; y < h; y += s) {
    const cv::Vec3b* row = img.ptr<cv::Vec3b>(y);
    if (y < b || y >= h - b) {
      for (int x = 0; x < w; x += s) f(row[x]);
    } else {
      for (int x = 0; x < b; x += s) f(row[x]);
      for (int x = w - b + (w - b) % s; x < w; x += s) f(row[x]);
    }
  }
}

// Every other pixel of the strip is plenty for a mode (and for the backdrop's spread).
int stripStep(const cv::Mat& img) { return img.total() >= 4096 ? 2 : 1; }

}  // namespace

void borderStrip(const cv::Mat& bgr, int borderPx, std::vector<cv::Vec3b>* strip) {
  strip->clear();
  if (bgr.empty() || bgr.type() != CV_8UC3) return;
  forBorder(bgr, borderPx, stripStep(bgr), [&](const cv::Vec3b& p) { strip->push_back(p); });
}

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

Result<cv::Vec3b> estimateKeyColour(const cv::Mat& bgr, int borderPx, double minSaturation,
                                    std::vector<cv::Vec3b>* strip) {
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    return invalidArgument("estimateKeyColour: need a non-empty CV_8UC3 image");
  }
  std::vector<int> hist(kBins * kBins, 0);
  int64_t total = 0;
  const double minSat2 = minSaturation * minSaturation;
  auto binOf = [&](const cv::Vec3b& p, int* bi, int* gi) {
    const int s = p[0] + p[1] + p[2];
    if (s < 45) return false;  // too dark for a trustworthy chromaticity
    const double inv = 1.0 / s;
    const double cb = p[0] * inv, cg = p[1] * inv, cr = p[2] * inv;
    const double t = 1.0 / 3.0;
    if ((cb - t) * (cb - t) + (cg - t) * (cg - t) + (cr - t) * (cr - t) < minSat2) return false;
    *bi = std::min(kBins - 1, static_cast<int>(cb * kBins));
    *gi = std::min(kBins - 1, static_cast<int>(cg * kBins));
    return true;
  };
  // Keep the strip's pixels for the second step.
  const int step = stripStep(bgr);
  struct Sample {
    int16_t bi, gi;
    cv::Vec3b c;
  };
  std::vector<Sample> samples;
  samples.reserve(4096);
  if (strip) strip->clear();
  forBorder(bgr, borderPx, step, [&](const cv::Vec3b& p) {
    ++total;
    if (strip) strip->push_back(p);
    int bi, gi;
    if (!binOf(p, &bi, &gi)) return;
    ++hist[bi * kBins + gi];
    samples.push_back({static_cast<int16_t>(bi), static_cast<int16_t>(gi), p});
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
  for (const Sample& s : samples) {
    if (std::abs(s.bi - mb) > 1 || std::abs(s.gi - mg) > 1) continue;
    for (int c = 0; c < 3; ++c) sum[c] += s.c[c];
    ++n;
  }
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
