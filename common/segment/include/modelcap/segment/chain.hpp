// The 8-connected border chain of a silhouette (paper section 2.3) and its Freeman code.
//
// Freeman directions, image coordinates (x right, y down), counter-clockwise as seen on screen:
//   3 2 1
//   4 . 0
//   5 6 7
// code k steps by (dx, dy) = kChainDx[k], kChainDy[k].
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

namespace modelcap {

inline constexpr int kChainDx[8] = {1, 1, 0, -1, -1, -1, 0, 1};
inline constexpr int kChainDy[8] = {0, -1, -1, -1, 0, 1, 1, 1};

// Freeman code of the step a -> b, or -1 when b is not one of a's 8 neighbours.
int chainDirection(cv::Point a, cv::Point b);

// True when every consecutive pair of `chain` (including last -> first) are 8-neighbours
// (distinct points at Chebyshev distance 1). A single point counts as closed.
bool isClosed8Connected(const std::vector<cv::Point>& chain);

// Freeman code of a closed chain: code i is the step chain[i] -> chain[(i+1) % n], so there
// are n codes for n >= 2 points and none for a single point. nullopt when the chain is not
// closed and 8-connected.
std::optional<std::vector<uint8_t>> encodeChain(const std::vector<cv::Point>& chain);

// Inverse of encodeChain: the n points start, start + step(code[0]), ... (the last code leads
// back to start and adds no point). nullopt on a code > 7 or when the codes do not close.
std::optional<std::vector<cv::Point>> decodeChain(cv::Point start,
                                                  const std::vector<uint8_t>& code);

}  // namespace modelcap
