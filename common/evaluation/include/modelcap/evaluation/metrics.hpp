// Measures of an estimate against the synthetic studio's ground truth (DESIGN.md "How good is
// good"): mask overlap, boundary distance, part-label agreement.
#pragma once

#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "modelcap/body/mesh.hpp"

namespace modelcap {

// Intersection over union of two masks (non-zero = set); 1 when both are empty.
double maskIou(const cv::Mat& a, const cv::Mat& b);

// Boundary pixels of a mask: set pixels with a 4-neighbour outside it (or on the image edge).
cv::Mat maskBoundary(const cv::Mat& mask);

// Symmetric boundary distance, pixels: every boundary pixel of each mask to the nearest
// boundary pixel of the other; mean and maximum over both sets. Both 0 when both are empty;
// when only one is empty, the image diagonal.
struct BoundaryError {
  double mean = 0, max = 0;
};
BoundaryError boundaryError(const cv::Mat& estimate, const cv::Mat& truth);

// Per true label, over the pixels set in `where` (CV_8U): how many there are and how many
// of them the estimate labels the same (labels CV_8U, all three images one size).
struct LabelCounts {
  std::array<int, 256> truth{}, hit{};
  int pixels() const;
  double accuracy() const;  // hits over pixels; 1 when there are none
};
LabelCounts countLabels(const cv::Mat& estimate, const cv::Mat& truth, const cv::Mat& where);

// Fraction of the pixels set in `where` whose labels agree (countLabels(...).accuracy());
// `pixels` gets their count.
double labelAgreement(const cv::Mat& estimate, const cv::Mat& truth, const cv::Mat& where,
                      int* pixels = nullptr);

// Peak signal-to-noise ratio (dB, peak 255) of two BGR images over the pixels set in `where`
// (all three images one size); +inf when they are equal there, 0 when `where` is empty.
double psnr(const cv::Mat& a, const cv::Mat& b, const cv::Mat& where);

// Distances (metres) from `samples` points spread evenly over the area of `from` (a fixed
// pseudo-random sequence, so the same meshes give the same figures) to the nearest point on
// the surface of `to`.
std::vector<double> surfaceDistances(const TriMesh& from, const TriMesh& to, int samples = 20000);

// The p-quantile (0..1) of the values (linear between order statistics); 0 when empty.
double quantile(std::vector<double> values, double p);

}  // namespace modelcap
