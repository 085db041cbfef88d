// encodeMapPng: any PNG reader (here OpenCV's libpng) gets back exactly the pixels.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "modelcap/camera/png.hpp"

namespace modelcap {
namespace {

cv::Mat decode(const std::string& png) {
  cv::Mat buf(1, static_cast<int>(png.size()), CV_8U, const_cast<char*>(png.data()));
  return cv::imdecode(buf, cv::IMREAD_GRAYSCALE);
}

bool same(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::countNonZero(a != b) == 0;
}

TEST(MapPng, MasksAndLabelsDecodeToTheSamePixels) {
  cv::Mat mask(480, 640, CV_8U, cv::Scalar(0));
  cv::ellipse(mask, {320, 240}, {80, 200}, 10, 0, 360, cv::Scalar(255), cv::FILLED);
  cv::Mat labels(480, 640, CV_8U, cv::Scalar(0));
  for (int part = 1; part <= 7; ++part)
    cv::rectangle(labels, cv::Rect(40 * part, 30 * part, 60, 90), cv::Scalar(part), cv::FILLED);
  cv::Mat noise(37, 53, CV_8U);  // odd sizes, every value, nothing to compress
  cv::randu(noise, 0, 256);
  cv::Mat smallNoise(31, 45, CV_8U);  // odd sizes, every label value
  cv::randu(smallNoise, 0, 16);
  cv::Mat binaryNoise(29, 3, CV_8U);
  cv::randu(binaryNoise, 0, 2);
  binaryNoise *= 255;
  for (const cv::Mat& m : {mask, labels, noise, smallNoise, binaryNoise}) {
    for (int level : {0, 1, 6, 9}) {
      auto png = encodeMapPng(m, level);
      ASSERT_TRUE(png.isOk()) << png.status().message();
      EXPECT_TRUE(same(decode(*png), m)) << m.cols << "x" << m.rows << " level " << level;
    }
  }
  // A region of interest (rows not contiguous) is written as the region.
  cv::Mat roi = labels(cv::Rect(30, 20, 301, 211));
  EXPECT_TRUE(same(decode(*encodeMapPng(roi)), roi.clone()));
  // Smaller than OpenCV's own 8-bit PNG at the same level.
  for (const cv::Mat& m : {mask, labels}) {
    std::vector<uchar> cvPng;
    cv::imencode(".png", m, cvPng, {cv::IMWRITE_PNG_COMPRESSION, 1});
    EXPECT_LT(encodeMapPng(m)->size(), cvPng.size());
  }
}

TEST(MapPng, WrongInputIsRefusedWithTheReason) {
  EXPECT_NE(encodeMapPng(cv::Mat()).status().message().find("8-bit single-channel"),
            std::string::npos);
  EXPECT_FALSE(encodeMapPng(cv::Mat(4, 4, CV_8UC3, cv::Scalar(1, 2, 3))).isOk());
  EXPECT_FALSE(encodeMapPng(cv::Mat(4, 4, CV_16U, cv::Scalar(1))).isOk());
  EXPECT_NE(encodeMapPng(cv::Mat(4, 4, CV_8U, cv::Scalar(1)), 10).status().message().find("0..9"),
            std::string::npos);
}

}  // namespace
}  // namespace modelcap
