#include "modelcap/features/front_end.hpp"

#include "modelcap/core/status.hpp"

namespace modelcap {

ViewSilhouette toViewSilhouette(const Segmentation& seg, const Camera& camera,
                                const cv::Mat& image) {
  ViewSilhouette s;
  s.view = camera.name;
  s.role = viewRoleOf(camera);
  s.camera = &camera;
  s.mask = seg.mask;
  s.image = image;
  s.chain = seg.chain;
  s.hasPerson = seg.hasPerson();
  s.segmenterReason = seg.reason;
  s.touchesBorder = seg.flags & kFlagTouchesBorder;
  s.severalBlobs = seg.flags & kFlagSeveralBlobs;
  s.keyColouredClothes = seg.flags & (kFlagJoinedPieces | kFlagKeyLikeClothes);
  s.cameApart = seg.flags & kFlagCameApart;
  return s;
}

std::vector<FrontEndView> runFrontEnd(const std::vector<cv::Mat>& images,
                                      const std::vector<Camera>& cameras,
                                      std::vector<Segmenter>* segmenters,
                                      const FeatureDetector& detector) {
  MC_CHECK(images.size() == cameras.size() && segmenters->size() == cameras.size(),
           "one image and one segmenter per camera");
  std::vector<FrontEndView> out(cameras.size());
  std::vector<ViewSilhouette> sil(cameras.size());
  for (size_t v = 0; v < cameras.size(); ++v) {
    (*segmenters)[v].segment(images[v], &out[v].segmentation);
    sil[v] = toViewSilhouette(out[v].segmentation, cameras[v], images[v]);
  }
  std::vector<ViewFeatures> feats;
  detector.detect(sil, &feats);
  for (size_t v = 0; v < cameras.size(); ++v) {
    out[v].silhouette = std::move(sil[v]);
    out[v].features = std::move(feats[v]);
  }
  return out;
}

}  // namespace modelcap
