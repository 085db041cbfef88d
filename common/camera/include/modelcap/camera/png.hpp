// A fast PNG writer for 8-bit single-channel maps: silhouette masks and part labels.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "modelcap/core/status.hpp"

namespace modelcap {

// Encodes an 8-bit, single-channel map as a PNG in its smallest exact form: a mask (only 0
// and 255) as 1-bit greyscale; labels (values up to 15) as 4-bit indices into a palette of
// greys (i, i, i); anything else as 8-bit greyscale. Rows are unfiltered and deflated with
// zlib's run-length strategy at `level` (0..9). A PNG reader asked for greyscale
// (cv::IMREAD_GRAYSCALE) gets exactly the map back; one that reads palette indices (PIL's
// "P" mode) gets the labels. On 640x480 masks and labels it is several times faster than
// cv::imencode and its files are smaller.
Result<std::string> encodeMapPng(const cv::Mat& map, int level = 1);

}  // namespace modelcap
