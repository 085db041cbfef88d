// modelcap-feature-overlay: pictures of what the segment pipeline found, from bags.
//
//   modelcap-feature-overlay --out DIR BAG...
//
// Reads /camera/<view>/image, /silhouette/<view> and /features/<view> from the bags (e.g. the
// input bag and the recording of a `modelcap bag replay` of launch/segment_nodes.yaml), matches
// them by view and header.seq, and writes per frame set and view DIR/<view>_<seq:06d>.png
// (drawFeatureOverlay: parts tinted, border chain by part, landmarks, limits, status and
// reason) and a 2-column sheet of the set's views cut to the person, DIR/sheet_<seq:06d>.png.
// The same bags give the same files.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <tuple>
#include <vector>

#include "modelcap/bag/reader.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/feature_detector/feature_detector_node.hpp"
#include "modelcap/segmenter/segmenter_node.hpp"

namespace {

using modelcap::str;

struct ViewFrame {
  cv::Mat image;
  std::optional<modelcap::msgs::Silhouette> silhouette;
  std::optional<modelcap::msgs::BodyFeatures> features;
};

// "/camera/front/image" -> ("camera", "front"); "/features/front" -> ("features", "front").
bool parseTopic(const std::string& topic, std::string* kind, std::string* view) {
  const auto parts = modelcap::split(topic, '/');
  // split keeps the empty first part of "/a/b".
  std::vector<std::string> p;
  for (const auto& s : parts)
    if (!s.empty()) p.push_back(s);
  if (p.size() == 3 && p[0] == "camera" && p[2] == "image") {
    *kind = "image";
    *view = p[1];
    return true;
  }
  if (p.size() == 2 && (p[0] == "silhouette" || p[0] == "features")) {
    *kind = p[0];
    *view = p[1];
    return true;
  }
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app(
      "Draws the silhouettes, border chains, landmarks and body parts found by the segment "
      "pipeline (/camera/<view>/image, /silhouette/<view>, /features/<view> from the bags) into "
      "PNGs.",
      "modelcap-feature-overlay");
  std::vector<std::string> bags;
  std::string out;
  int tileWidth = 480;
  app.add_option("BAG", bags, "Bags to read (images, silhouettes, features)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("-o,--out", out, "Folder for the PNGs")->required();
  app.add_option("--tile-width", tileWidth, "Width of a view in the sheet, pixels")
      ->capture_default_str()
      ->check(CLI::Range(64, 4096));
  bool crop = true;
  app.add_flag("!--no-crop", crop, "Sheet tiles show the whole image, not the person's box");
  CLI11_PARSE(app, argc, argv);

  // (seq, view) -> what the bags hold.
  std::map<std::pair<uint64_t, std::string>, ViewFrame> frames;
  for (const auto& path : bags) {
    auto reader = modelcap::bag::McapReader::open(path);
    if (!reader) {
      std::fprintf(stderr, "modelcap-feature-overlay: %s\n", reader.status().message().c_str());
      return 1;
    }
    std::string error;
    modelcap::Status s = (*reader)->forEach({}, [&](const modelcap::bag::MessageView& m) {
      std::string kind, view;
      if (!m.channel || !parseTopic(m.channel->topic, &kind, &view)) return true;
      const std::string& data = m.message.data;
      if (kind == "image") {
        modelcap::msgs::Image img;
        if (!img.ParseFromString(data)) return true;
        auto bgr = modelcap::decodeImage(img);
        if (bgr) frames[{img.header().seq(), view}].image = std::move(*bgr);
      } else if (kind == "silhouette") {
        modelcap::msgs::Silhouette sil;
        if (sil.ParseFromString(data)) frames[{sil.header().seq(), view}].silhouette = sil;
      } else {
        modelcap::msgs::BodyFeatures f;
        if (f.ParseFromString(data)) frames[{f.header().seq(), view}].features = f;
      }
      return true;
    });
    if (!s.isOk()) {
      std::fprintf(stderr, "modelcap-feature-overlay: %s: %s\n", path.c_str(), s.message().c_str());
      return 1;
    }
  }

  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) {
    std::fprintf(stderr, "modelcap-feature-overlay: cannot create %s: %s\n", out.c_str(),
                 ec.message().c_str());
    return 1;
  }
  // The sheet shows every view of a set cut to the same box: the union of the silhouettes'
  // boxes, grown by a tenth of its height (and room for names at the sides).
  std::map<uint64_t, cv::Rect> crops;
  if (crop) {
    for (const auto& [key, f] : frames) {
      if (!f.silhouette || f.silhouette->bbox_width() <= 0) continue;
      const cv::Rect b(f.silhouette->bbox_x(), f.silhouette->bbox_y(), f.silhouette->bbox_width(),
                       f.silhouette->bbox_height());
      auto [it, fresh] = crops.emplace(key.first, b);
      if (!fresh) it->second |= b;
    }
    for (auto& [seq, r] : crops) {
      const int m = std::max(8, r.height / 10);
      const int mx = std::max(m, 90);  // room for the landmark names beside the hands
      r = cv::Rect(r.x - mx, r.y - m, r.width + 2 * mx, r.height + 2 * m);
    }
  }
  const std::vector<int> png = {cv::IMWRITE_PNG_COMPRESSION, 6};
  int written = 0;
  // seq -> (rank of the view, view) -> tile; front, left, back, right first, others by name.
  std::map<uint64_t, std::map<std::pair<int, std::string>, cv::Mat>> sheets;
  auto rank = [](const std::string& v) {
    static const char* kOrder[] = {"front", "left", "back", "right"};
    for (int i = 0; i < 4; ++i)
      if (v == kOrder[i]) return i;
    return 4;
  };
  for (const auto& [key, f] : frames) {
    if (!f.features) continue;
    const modelcap::msgs::Silhouette sil = f.silhouette.value_or(modelcap::msgs::Silhouette{});
    const cv::Mat img = modelcap::drawFeatureOverlay(f.image, sil, *f.features);
    const std::string file =
        (std::filesystem::path(out) /
         str(key.second, "_", cv::format("%06llu", (unsigned long long)key.first), ".png"))
            .string();
    if (!cv::imwrite(file, img, png)) {
      std::fprintf(stderr, "modelcap-feature-overlay: cannot write %s\n", file.c_str());
      return 1;
    }
    ++written;
    std::printf("%s seq %llu: %s, %d features: %s\n", key.second.c_str(),
                static_cast<unsigned long long>(key.first),
                modelcap::msgs::BodyFeatures::Status_Name(f.features->status()).c_str(),
                f.features->features_size(), f.features->reason().c_str());
    cv::Mat tile = img;
    if (!crops.empty()) {
      tile = modelcap::drawFeatureOverlay(f.image, sil, *f.features, crops[key.first]);
    }
    const double scale = double(tileWidth) / tile.cols;
    cv::resize(tile, tile, {tileWidth, static_cast<int>(std::lround(tile.rows * scale))}, 0, 0,
               tile.cols > tileWidth ? cv::INTER_AREA : cv::INTER_LINEAR);
    sheets[key.first][{rank(key.second), key.second}] = tile;
  }
  for (auto& [seq, byView] : sheets) {
    std::vector<cv::Mat> tiles;
    for (auto& [k, t] : byView) tiles.push_back(t);
    int rowsH = 0;
    for (const auto& t : tiles) rowsH = std::max(rowsH, t.rows);
    const int cols = std::min<int>(2, static_cast<int>(tiles.size()));
    const int rows = (static_cast<int>(tiles.size()) + cols - 1) / cols;
    cv::Mat sheet(rows * rowsH, cols * tileWidth, CV_8UC3, cv::Scalar(32, 32, 32));
    for (size_t i = 0; i < tiles.size(); ++i) {
      const int r = static_cast<int>(i) / cols, c = static_cast<int>(i) % cols;
      tiles[i].copyTo(sheet(cv::Rect(c * tileWidth, r * rowsH, tiles[i].cols, tiles[i].rows)));
    }
    const std::string file = (std::filesystem::path(out) /
                              str("sheet_", cv::format("%06llu", (unsigned long long)seq), ".png"))
                                 .string();
    if (!cv::imwrite(file, sheet, png)) {
      std::fprintf(stderr, "modelcap-feature-overlay: cannot write %s\n", file.c_str());
      return 1;
    }
  }
  if (written == 0) {
    std::fprintf(stderr,
                 "modelcap-feature-overlay: no /features/<view> messages in the bags; record "
                 "them with `modelcap bag replay launch/segment_nodes.yaml BAG --record ...`\n");
    return 1;
  }
  std::printf("wrote %d overlays and %zu sheets to %s\n", written, sheets.size(), out.c_str());
  return 0;
}
