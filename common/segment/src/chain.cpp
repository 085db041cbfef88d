#include "modelcap/segment/chain.hpp"

#include <cstdlib>

namespace modelcap {

int chainDirection(cv::Point a, cv::Point b) {
  const int dx = b.x - a.x, dy = b.y - a.y;
  if (dx == 0 && dy == 0) return -1;
  if (std::abs(dx) > 1 || std::abs(dy) > 1) return -1;
  // (dx + 1) + 3 * (dy + 1) -> code; 4 is the centre.
  static constexpr int kTable[9] = {3, 2, 1, 4, -1, 0, 5, 6, 7};
  return kTable[(dx + 1) + 3 * (dy + 1)];
}

bool isClosed8Connected(const std::vector<cv::Point>& chain) {
  if (chain.empty()) return false;
  if (chain.size() == 1) return true;
  for (size_t i = 0; i < chain.size(); ++i) {
    if (chainDirection(chain[i], chain[(i + 1) % chain.size()]) < 0) return false;
  }
  return true;
}

std::optional<std::vector<uint8_t>> encodeChain(const std::vector<cv::Point>& chain) {
  if (!isClosed8Connected(chain)) return std::nullopt;
  std::vector<uint8_t> code;
  if (chain.size() < 2) return code;
  code.reserve(chain.size());
  for (size_t i = 0; i < chain.size(); ++i) {
    code.push_back(static_cast<uint8_t>(chainDirection(chain[i], chain[(i + 1) % chain.size()])));
  }
  return code;
}

std::optional<std::vector<cv::Point>> decodeChain(cv::Point start,
                                                  const std::vector<uint8_t>& code) {
  std::vector<cv::Point> pts;
  pts.reserve(code.size() + 1);
  cv::Point p = start;
  pts.push_back(p);
  for (uint8_t c : code) {
    if (c > 7) return std::nullopt;
    p += cv::Point(kChainDx[c], kChainDy[c]);
    pts.push_back(p);
  }
  if (pts.back() != start) return std::nullopt;
  if (pts.size() > 1) pts.pop_back();
  return pts;
}

}  // namespace modelcap
