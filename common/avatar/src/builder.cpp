#include "modelcap/avatar/builder.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <numeric>

#include "modelcap/avatar/uv_atlas.hpp"
#include "modelcap/core/strings.hpp"
#include "smooth_field.hpp"

namespace modelcap {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector2d;
using Eigen::Vector3d;

bool sameCamera(const Camera& a, const Camera& b) {
  return a.name == b.name && a.width == b.width && a.height == b.height && a.K == b.K &&
         a.R == b.R && a.t == b.t && a.dist.size() == b.dist.size() &&
         (a.dist.size() == 0 || a.dist == b.dist);
}

// The limb part of a segment (by its H-Anim name), or kNone for the trunk and head.
BodyPart limbPart(const std::string& segment) {
  auto has = [&](const char* k) { return segment.find(k) != std::string::npos; };
  const bool left = segment.rfind("l_", 0) == 0;
  if (has("upperarm") || has("forearm") || has("hand")) {
    return left ? BodyPart::kLeftArm : BodyPart::kRightArm;
  }
  if (has("thigh") || has("calf") || has("foot")) {
    return left ? BodyPart::kLeftLeg : BodyPart::kRightLeg;
  }
  return BodyPart::kNone;
}

// A trunk vertex's part from the view's limit rows.
BodyPart trunkPart(double row, const PartLimits& l) {
  if (row < l.neckY) return BodyPart::kHead;
  if (row < l.armpitY) return BodyPart::kShoulders;
  return BodyPart::kTorso;
}

// Back-projects a (distorted) pixel at camera depth `depth` into the world.
Vector3d backProject(const Camera& cam, const Vector2d& pixel, double depth) {
  const Vector2d xn = cam.pixelToNormalized(pixel);
  return cam.toWorld(Vector3d(xn.x() * depth, xn.y() * depth, depth));
}

// The person's standing axis (x, z) from the views' body columns: the point nearest, in the
// least-squares sense, to every view's vertical plane through its column.
std::optional<Vector2d> personAxis(const std::vector<const Camera*>& cams,
                                   const std::vector<const ViewFeatures*>& feats) {
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
  Vector2d b = Vector2d::Zero();
  for (size_t i = 0; i < cams.size(); ++i) {
    const ViewFeatures& f = *feats[i];
    const double row = 0.5 * (f.limits.headTopY + f.limits.soleY);
    const Camera::Ray r = cams[i]->ray(Vector2d(f.bodyColumn, row));
    Vector2d d(r.direction.x(), r.direction.z());
    if (d.norm() < 1e-9) continue;
    d.normalize();
    const Vector2d nrm(-d.y(), d.x());
    const Vector2d o(r.origin.x(), r.origin.z());
    A += nrm * nrm.transpose();
    b += nrm * nrm.dot(o);
  }
  if (std::abs(A.determinant()) < 1e-6) return std::nullopt;
  return Vector2d(A.ldlt().solve(b));
}

struct LocalAffine {
  Matrix3d A = Matrix3d::Identity();
  Vector3d b = Vector3d::Zero();
  double weight = 0;
};

// Weighted least-squares affine map from rest positions to displaced ones around `centre`
// (coordinates relative to it), regularised towards a translation.
LocalAffine fitLocalAffine(const std::vector<Vector3d>& rest, const std::vector<Vector3d>& moved,
                           const std::vector<int>& segment, const std::vector<uint8_t>& useSegment,
                           const Vector3d& centre, double sigma, double regularisation) {
  Eigen::Matrix4d N = Eigen::Matrix4d::Zero();
  Eigen::Matrix<double, 4, 3> R = Eigen::Matrix<double, 4, 3>::Zero();
  double W = 0;
  const double cutoff2 = 6.25 * sigma * sigma;
  for (size_t v = 0; v < rest.size(); ++v) {
    if (!useSegment[static_cast<size_t>(segment[v])]) continue;
    const Vector3d d = rest[v] - centre;
    const double d2 = d.squaredNorm();
    if (d2 > cutoff2) continue;
    const double w = std::exp(-0.5 * d2 / (sigma * sigma));
    Eigen::Vector4d h(d.x(), d.y(), d.z(), 1.0);
    N += w * h * h.transpose();
    R += w * h * (moved[v] - centre).transpose();
    W += w;
  }
  LocalAffine out;
  out.weight = W;
  if (W <= 0) return out;
  const double rho = regularisation * sigma * sigma * W;
  for (int k = 0; k < 3; ++k) {
    N(k, k) += rho;
    R(k, k) += rho;  // pulls A towards the identity
  }
  const Eigen::Matrix<double, 4, 3> X = N.ldlt().solve(R);
  out.A = X.topRows<3>().transpose();
  out.b = X.row(3).transpose();
  return out;
}

Vector3d triangleNormal(const std::vector<Vector3d>& p, const Eigen::Vector3i& t) {
  return (p[static_cast<size_t>(t[1])] - p[static_cast<size_t>(t[0])])
      .cross(p[static_cast<size_t>(t[2])] - p[static_cast<size_t>(t[0])]);
}

}  // namespace

Status AvatarBuilderOptions::validate() const {
  if (!(maxRoleAngleDeg > 0 && maxRoleAngleDeg <= 45)) {
    return invalidArgument("maxRoleAngleDeg must be in (0, 45] degrees");
  }
  if (!(smoothness >= 0)) return invalidArgument("smoothness must be >= 0");
  if (solverIterations < 1) return invalidArgument("solverIterations must be >= 1");
  if (!(visibilityTolerance_m > 0)) return invalidArgument("visibilityTolerance_m must be > 0");
  if (!(jointSigma_m > 0.005 && jointSigma_m < 0.5)) {
    return invalidArgument("jointSigma_m must be in (0.005, 0.5) metres");
  }
  if (!(jointRegularisation >= 0)) return invalidArgument("jointRegularisation must be >= 0");
  if (!(statureSpread > 0 && failStatureSpread >= statureSpread)) {
    return invalidArgument("statureSpread must be > 0 and <= failStatureSpread");
  }
  if (!(minFitIou >= 0 && minFitIou <= 1)) return invalidArgument("minFitIou must be in [0, 1]");
  if (!(maxFoldFraction >= 0 && maxFoldFraction < 1)) {
    return invalidArgument("maxFoldFraction must be in [0, 1)");
  }
  if (!(solverTolerance > 0 && solverTolerance < 1))
    return invalidArgument("solverTolerance must be in (0, 1)");
  if (foldRepairRounds < 0 || foldRepairRounds > 20)
    return invalidArgument("foldRepairRounds must be in 0..20");
  if (!(foldRepairWeight > 0 && foldRepairWeight <= 1))
    return invalidArgument("foldRepairWeight must be in (0, 1]");
  MC_RETURN_IF_ERROR(partMap.validate());
  MC_RETURN_IF_ERROR(refineOptions.validate());
  MC_RETURN_IF_ERROR(texture.validate());
  return features.validate();
}

std::optional<ViewRole> orthogonalRole(const Camera& camera, double maxAngleDeg) {
  double angle = 0;
  const ViewRole role = viewRoleOf(camera, &angle);
  if (angle > maxAngleDeg) return std::nullopt;
  return role;
}

RenderMesh toRenderMesh(const TriMesh& source, const cv::Mat& texture) {
  const bool textured = !texture.empty() && (!source.uvs.empty() || !source.cornerUvs.empty());
  const TriMesh split = textured && !source.cornerUvs.empty() ? splitUvSeams(source) : TriMesh{};
  const TriMesh& mesh = textured && !source.cornerUvs.empty() ? split : source;
  RenderMesh r;
  r.positions.resize(mesh.positions.size());
  for (size_t i = 0; i < mesh.positions.size(); ++i)
    r.positions[i] = mesh.positions[i].cast<float>();
  r.triangles = mesh.triangles;
  r.normals.resize(mesh.normals.size());
  for (size_t i = 0; i < mesh.normals.size(); ++i) r.normals[i] = mesh.normals[i].cast<float>();
  r.vertexLabels.resize(mesh.segment.size());
  for (size_t i = 0; i < mesh.segment.size(); ++i) {
    r.vertexLabels[i] = static_cast<uint8_t>(mesh.segment[i]);
  }
  if (textured) {
    r.uvs.resize(mesh.uvs.size());
    for (size_t i = 0; i < mesh.uvs.size(); ++i) r.uvs[i] = mesh.uvs[i].cast<float>();
    r.textures = {texture};
  }
  return r;
}

double projectionIou(const TriMesh& mesh, const Camera& camera, const cv::Mat& mask,
                     Renderer* renderer) {
  Renderer local;
  Renderer& rr = renderer ? *renderer : local;
  RenderOutput out;
  RenderOptions ro;
  if (!rr.render(toRenderMesh(mesh), camera, ro, &out).isOk()) return 0;
  if (mask.size() != out.mask.size()) return 0;
  const cv::Mat a = out.mask != 0, b = mask != 0;
  const double inter = cv::countNonZero(a & b), uni = cv::countNonZero(a | b);
  return uni > 0 ? inter / uni : 1.0;
}

struct AvatarBuilder::Impl {
  Renderer renderer;
  FeatureDetector detector;
  // Model images of the last rig (by camera) and their features.
  std::vector<Camera> cachedCameras;
  std::vector<ViewRole> cachedRoles;
  std::vector<RenderOutput> modelRenders;
  std::vector<ViewFeatures> modelFeatures;
  std::vector<std::vector<int>> neighbours;
  std::vector<BodyPart> limbOfJoint;  // per skeleton joint index

  explicit Impl(const AvatarBuilderOptions& o) : detector(o.features) {}
};

AvatarBuilder::AvatarBuilder(const AvatarBuilderOptions& options, const BodyModel* generic)
    : options_(options), generic_(generic ? generic : &genericModel()) {
  MC_CHECK(options_.validate().isOk(), options_.validate().message());
  impl_ = std::make_unique<Impl>(options_);
  // The builder's skeleton steps name H-Anim's joints and sites.
  for (const char* j :
       {"HumanoidRoot", "sacroiliac", "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle"}) {
    MC_CHECK(generic_->skeleton.indexOf(j).has_value(),
             std::string("generic model without joint ") + j);
  }
  for (const char* site : {"skull_tip", "l_heel", "r_heel", "l_forefoot_tip", "r_forefoot_tip"}) {
    MC_CHECK(generic_->skeleton.siteIndexOf(site).has_value(),
             std::string("generic model without site ") + site);
  }
  impl_->neighbours = vertexNeighbours(generic_->mesh);
  const Skeleton& sk = generic_->skeleton;
  impl_->limbOfJoint.resize(static_cast<size_t>(sk.size()));
  for (int j = 0; j < sk.size(); ++j) {
    impl_->limbOfJoint[static_cast<size_t>(j)] = limbPart(sk.joint(j).segment);
  }
}

AvatarBuilder::~AvatarBuilder() = default;

Avatar AvatarBuilder::build(const std::vector<AvatarInputView>& inputs,
                            AvatarBuildDetails* details) {
  const auto t0 = std::chrono::steady_clock::now();
  AvatarBuildDetails localDetails;
  AvatarBuildDetails& det = details ? *details : localDetails;
  det = {};
  Avatar avatar;
  avatar.source = str("generic H-Anim model (", generic_->skeleton.height(), " m, ",
                      generic_->mesh.numTriangles(), " triangles)");
  std::vector<std::string> sentences;
  auto fail = [&](const std::string& why) {
    avatar.status = AvatarStatus::kFailed;
    avatar.mesh = {};
    avatar.texture.release();
    avatar.skeleton = Skeleton();
    sentences.push_back(why);
    avatar.reason = join(sentences, " ");
    const auto t1 = std::chrono::steady_clock::now();
    det.seconds = std::chrono::duration<double>(t1 - t0).count();
    return avatar;
  };

  // --- Which views: one per orthogonal role, usable ones only. ---
  det.views.resize(inputs.size());
  std::array<int, 4> byRole{-1, -1, -1, -1};
  std::array<double, 4> roleAngle{1e9, 1e9, 1e9, 1e9};
  for (size_t i = 0; i < inputs.size(); ++i) {
    const AvatarInputView& in = inputs[i];
    auto& dv = det.views[i];
    dv.name = in.camera.name;
    if (Status s = in.camera.validate(); !s.isOk()) {
      dv.note = str("its calibration is invalid (", s.message(), ")");
      avatar.flags |= kAvatarBadView;
      sentences.push_back(str("View '", in.camera.name, "' was not used: ", dv.note,
                              "; fix the calibration file."));
      continue;
    }
    const cv::Size size(in.camera.width, in.camera.height);
    if (in.mask.empty() || in.mask.type() != CV_8U || in.mask.size() != size) {
      dv.note = in.mask.empty() ? "it has no silhouette"
                                : str("its silhouette is ", in.mask.cols, "x", in.mask.rows,
                                      ", the calibration says ", size.width, "x", size.height);
      avatar.flags |= kAvatarBadView;
      sentences.push_back(str("View '", in.camera.name, "' was not used: ", dv.note,
                              "; give each view the images of its own calibrated camera."));
      continue;
    }
    if (!in.image.empty() && (in.image.type() != CV_8UC3 || in.image.size() != size)) {
      dv.note = str("its image is ", in.image.cols, "x", in.image.rows, " (type ", in.image.type(),
                    "), the calibration says ", size.width, "x", size.height, " BGR");
      avatar.flags |= kAvatarBadView;
      sentences.push_back(str("View '", in.camera.name, "' was not used: ", dv.note, "."));
      continue;
    }
    double angle = 0;
    const ViewRole role = viewRoleOf(in.camera, &angle);
    dv.role = role;
    if (angle > options_.maxRoleAngleDeg) {
      dv.note = str("held out: ", static_cast<int>(std::lround(angle)),
                    " degrees from the nearest orthogonal view");
      continue;
    }
    const FeatureStatus fs = in.features.status;
    if (fs == FeatureStatus::kNoPerson || fs == FeatureStatus::kBadInput) {
      dv.note = fs == FeatureStatus::kNoPerson ? "no person in it" : "its silhouette was unusable";
      avatar.flags |= fs == FeatureStatus::kNoPerson ? kAvatarNoPerson : kAvatarBadView;
      sentences.push_back(str("View '", in.camera.name, "' (", toString(role), ") shows ",
                              fs == FeatureStatus::kNoPerson ? "no person" : "no usable silhouette",
                              " (", in.features.reason, ")."));
      continue;
    }
    if (in.features.role != role) {
      dv.note = str("its features were found for the role ", toString(in.features.role),
                    ", the calibration gives ", toString(role));
      avatar.flags |= kAvatarBadView;
      sentences.push_back(str("View '", in.camera.name, "' was not used: ", dv.note,
                              "; set the feature detector's roles to match the calibration."));
      continue;
    }
    if (in.features.flags & kFeatureImplausibleShape) {
      dv.note = "its silhouette is not the shape of a standing person";
      avatar.flags |= kAvatarBadView;
      sentences.push_back(str("View '", in.camera.name, "' was not used: ", dv.note, " (",
                              in.features.reason, ")."));
      continue;
    }
    const size_t r = static_cast<size_t>(role);
    if (angle < roleAngle[r]) {
      if (byRole[r] >= 0) {
        det.views[static_cast<size_t>(byRole[r])].note =
            str("held out: view '", in.camera.name, "' is nearer the ", toString(role), " role");
      }
      byRole[r] = static_cast<int>(i);
      roleAngle[r] = angle;
    } else {
      dv.note = str("held out: view '", inputs[static_cast<size_t>(byRole[r])].camera.name,
                    "' is nearer the ", toString(role), " role");
    }
  }
  const bool haveFrontBack = byRole[static_cast<size_t>(ViewRole::kFront)] >= 0 ||
                             byRole[static_cast<size_t>(ViewRole::kBack)] >= 0;
  const bool haveSide = byRole[static_cast<size_t>(ViewRole::kLeft)] >= 0 ||
                        byRole[static_cast<size_t>(ViewRole::kRight)] >= 0;
  for (int r = 0; r < 4; ++r) {
    if (byRole[static_cast<size_t>(r)] < 0) {
      avatar.flags |= kAvatarMissingView;
      sentences.push_back(str("No usable ", toString(static_cast<ViewRole>(r)),
                              " view: the avatar is built from ",
                              haveFrontBack && haveSide ? "the others" : "too few views", "."));
    }
  }
  if (!haveFrontBack || !haveSide) {
    return fail(
        "An avatar needs a front or back view and a left or right view of the person in the "
        "capture pose (the paper uses all four): add calibrated cameras at those positions.");
  }
  std::vector<size_t> used;  // input indices, role order
  for (int r = 0; r < 4; ++r) {
    if (byRole[static_cast<size_t>(r)] >= 0)
      used.push_back(static_cast<size_t>(byRole[static_cast<size_t>(r)]));
  }
  for (size_t i : used) {
    det.views[i].used = true;
    avatar.views.push_back(inputs[i].camera.name);
  }

  // --- The pose and the front end's doubts. ---
  for (size_t i : used) {
    const ViewFeatures& f = inputs[i].features;
    const bool side = isSideRole(f.role);
    if (f.flags & kFeatureInPieces) {
      avatar.flags |= kAvatarFeaturesPartial;
      return fail(str("In the ", toString(f.role),
                      " view the person fell into pieces against the "
                      "screen, so the silhouette is only the largest piece (",
                      f.reason,
                      "): wear clothes without the screen's colour and keep the limbs joined to "
                      "the body in the image."));
    }
    if (!side && (f.flags & kFeatureNoArmpitGap)) {
      avatar.flags |= kAvatarArmsOnBody;
      return fail(str("An arm touches the body in the ", toString(f.role),
                      " view (no gap under the arm): the arms cannot be told from the torso. "
                      "Capture again with the arms held about 40 degrees away from the body."));
    }
    if (!side && (f.flags & kFeatureNoCrotchGap)) avatar.flags |= kAvatarLegsHidden;
    if (side && (f.flags & kFeatureStride)) avatar.flags |= kAvatarStride;
    if (f.flags & kFeatureObliqueView) avatar.flags |= kAvatarObliqueView;
    if (f.status == FeatureStatus::kPartial &&
        (f.flags & ~(kFeatureNoCrotchGap | kFeatureStride | kFeatureKeyColouredClothes)) != 0) {
      avatar.flags |= kAvatarFeaturesPartial;
    }
  }
  if (avatar.flags & kAvatarLegsHidden) {
    sentences.push_back(
        "The crotch is not seen in the front/back views (a skirt or coat, or the legs together): "
        "the legs' shape is the garment's, the hips and knees are placed from body proportions and "
        "the ankles from the feet; for an avatar that walks well, wear trousers or shorts and "
        "stand with the "
        "feet apart.");
  }
  if (avatar.flags & kAvatarStride) {
    sentences.push_back(
        "A side view shows the legs apart front to back (a step): their depth was taken from "
        "the other views only; stand with both feet level for the capture.");
  }
  if (avatar.flags & kAvatarFeaturesPartial) {
    for (size_t i : used) {
      const ViewFeatures& f = inputs[i].features;
      if (f.status == FeatureStatus::kPartial) {
        sentences.push_back(
            str("The ", toString(f.role), " view's features were partly estimated: ", f.reason));
      }
    }
  }

  // --- 1. Model images I^M and their features (cached per rig). ---
  std::vector<Camera> cams;
  std::vector<ViewRole> roles;
  for (size_t i : used) {
    cams.push_back(inputs[i].camera);
    roles.push_back(inputs[i].features.role);
  }
  bool cached = cams.size() == impl_->cachedCameras.size() && roles == impl_->cachedRoles;
  for (size_t k = 0; cached && k < cams.size(); ++k)
    cached = sameCamera(cams[k], impl_->cachedCameras[k]);
  if (!cached) {
    impl_->cachedCameras = cams;
    impl_->cachedRoles = roles;
    impl_->modelRenders.assign(cams.size(), {});
    const RenderMesh rm = toRenderMesh(generic_->mesh);
    RenderOptions ro;
    std::vector<ViewSilhouette> sil(cams.size());
    for (size_t k = 0; k < cams.size(); ++k) {
      Status s = impl_->renderer.render(rm, cams[k], ro, &impl_->modelRenders[k]);
      MC_CHECK(s.isOk(), s.message());
      sil[k].view = cams[k].name;
      sil[k].role = roles[k];
      sil[k].camera = &impl_->cachedCameras[k];
      sil[k].mask = impl_->modelRenders[k].mask;
    }
    impl_->detector.detect(sil, &impl_->modelFeatures);
  }
  for (size_t k = 0; k < used.size(); ++k) {
    auto& dv = det.views[used[k]];
    dv.model = impl_->modelRenders[k];
    dv.modelFeatures = impl_->modelFeatures[k];
    if (dv.modelFeatures.status != FeatureStatus::kOk) {
      // The generic model in a standard rig is always found; a rig that cuts it off is not.
      sentences.push_back(str("The generic model's own features in view '", cams[k].name, "' were ",
                              toString(dv.modelFeatures.status), " (", dv.modelFeatures.reason,
                              "): the camera may not frame the whole body."));
      avatar.flags |= kAvatarFeaturesPartial;
    }
  }

  // --- Statures: do the views (and their calibrations) agree? Each view's measure is the
  // person's height in the image over the generic model's in the same camera (so the feet's
  // and the head's perspective cancel), times the ratio of their distances from the camera.
  {
    std::vector<const Camera*> camsUsed;
    std::vector<const ViewFeatures*> feats;
    for (size_t i : used) {
      camsUsed.push_back(&inputs[i].camera);
      feats.push_back(&inputs[i].features);
    }
    const auto axis = personAxis(camsUsed, feats);
    std::vector<std::pair<double, std::string>> statures;
    const double genericStature = generic_->skeleton.height();
    for (size_t k = 0; axis && k < used.size(); ++k) {
      const PartLimits& d = feats[k]->limits;
      const PartLimits& m = det.views[used[k]].modelFeatures.limits;
      const double hm = m.soleY - m.headTopY;
      if (hm < 10) continue;
      const double mid = 0.5 * genericStature;
      const double zPerson = camsUsed[k]->toCamera(Vector3d(axis->x(), mid, axis->y())).z();
      const double zModel = camsUsed[k]->toCamera(Vector3d(0, mid, 0)).z();
      if (zPerson <= 0 || zModel <= 0) continue;
      statures.emplace_back(genericStature * (d.soleY - d.headTopY) / hm * zPerson / zModel,
                            camsUsed[k]->name);
    }
    if (statures.size() >= 2) {
      auto sorted = statures;
      std::sort(sorted.begin(), sorted.end());
      const double median = sorted[sorted.size() / 2].first;
      const double spread = (sorted.back().first - sorted.front().first) / std::max(median, 1e-6);
      if (spread > options_.statureSpread) {
        avatar.flags |= kAvatarViewsDisagree;
        std::vector<std::string> parts;
        for (const auto& [h, name] : statures)
          parts.push_back(str(name, " ", std::lround(h * 100), " cm"));
        const std::string what =
            str("The views disagree on the person's height (", join(parts, ", "),
                "): a calibration is wrong or the views were not taken at the same moment; "
                "check each camera's calibration and that the frame sets are synchronised.");
        if (spread > options_.failStatureSpread) return fail(what);
        sentences.push_back(what);
      }
    }
  }

  // --- 2. The 2D-to-2D part maps. ---
  for (size_t k = 0; k < used.size(); ++k) {
    auto& dv = det.views[used[k]];
    dv.maps = buildViewPartMaps(dv.modelFeatures, inputs[used[k]].features, options_.partMap);
    if (isSideRole(dv.role) && (inputs[used[k]].features.flags & kFeatureStride)) {
      for (BodyPart p : {BodyPart::kLeftLeg, BodyPart::kRightLeg}) {
        dv.maps.parts[static_cast<size_t>(p)].data.present = false;
      }
    }
  }

  // --- 3. 2D-to-3D: per-vertex displacement estimates, combined per axis (eq. 4-6). ---
  const TriMesh& gm = generic_->mesh;
  const int nv = gm.numVertices();
  internal::SmoothFieldProblem<3> problem;
  problem.weight.assign(static_cast<size_t>(nv), Matrix3d::Zero());
  problem.rhs.assign(static_cast<size_t>(nv), Vector3d::Zero());
  det.constrainedAxes.assign(static_cast<size_t>(nv), 0);
  for (size_t k = 0; k < used.size(); ++k) {
    auto& dv = det.views[used[k]];
    const Camera& cam = cams[k];
    const bool side = isSideRole(dv.role);
    const cv::Mat& depth = dv.model.depth;
    const cv::Mat& labels = dv.modelFeatures.labels;
    const Vector3d axis = cam.viewDirection();
    const Matrix3d P = Matrix3d::Identity() - axis * axis.transpose();
    Vector3d across = cam.R.row(0).transpose();  // the image's x axis, in the world
    across.y() = 0;
    across.normalize();
    const Matrix3d Pdepth = across * across.transpose();
    for (int v = 0; v < nv; ++v) {
      const Vector3d& x = gm.positions[static_cast<size_t>(v)];
      const Camera::Projection pr = cam.project(x);
      if (!pr.inFront) continue;
      const int px = static_cast<int>(std::lround(pr.pixel.x()));
      const int py = static_cast<int>(std::lround(pr.pixel.y()));
      if (px < 0 || py < 0 || px >= cam.width || py >= cam.height) continue;
      const BodyPart limb =
          impl_->limbOfJoint[static_cast<size_t>(gm.segment[static_cast<size_t>(v)])];
      BodyPart part =
          limb != BodyPart::kNone ? limb : trunkPart(pr.pixel.y(), dv.modelFeatures.limits);
      if (!side) {
        const float z = depth.at<float>(py, px);
        const bool visible = z > 0 && std::abs(pr.depth - z) < options_.visibilityTolerance_m;
        const BodyPart here = static_cast<BodyPart>(labels.at<uint8_t>(py, px));
        if (visible && here != BodyPart::kNone) {
          const BodyPart hereLimb = here == BodyPart::kLeftArm || here == BodyPart::kRightArm ||
                                            here == BodyPart::kLeftLeg ||
                                            here == BodyPart::kRightLeg
                                        ? here
                                        : BodyPart::kNone;
          // The region's own map (the paper's), except across two different limbs.
          if (!(limb != BodyPart::kNone && hereLimb != BodyPart::kNone && hereLimb != limb))
            part = here;
        }
      }
      const PartMap& map = dv.maps[part];
      const auto target = map.map(pr.pixel);
      if (!target) continue;
      const Vector3d moved = backProject(cam, *target, pr.depth);
      // A side view's near arm lies on the body, its label carried over from the front view:
      // it tells the arm's depth (across the image), not its height.
      const bool depthOnly = side && (part == BodyPart::kLeftArm || part == BodyPart::kRightArm);
      const Matrix3d& Pv = depthOnly ? Pdepth : P;
      const Vector3d d = Pv * (moved - x);
      problem.weight[static_cast<size_t>(v)] += Pv;
      problem.rhs[static_cast<size_t>(v)] += d;
      ++dv.constrainedVertices;
      uint8_t& bits = det.constrainedAxes[static_cast<size_t>(v)];
      for (int a = 0; a < 3; ++a) {
        if (Pv(a, a) > 0.5) bits |= static_cast<uint8_t>(1u << a);
      }
    }
  }
  // Start from the per-vertex least-squares estimates where they exist.
  det.displacement.assign(static_cast<size_t>(nv), Vector3d::Zero());
  for (int v = 0; v < nv; ++v) {
    const Matrix3d& W = problem.weight[static_cast<size_t>(v)];
    if (W.trace() <= 0) continue;
    det.displacement[static_cast<size_t>(v)] =
        (W + 1e-6 * Matrix3d::Identity()).ldlt().solve(problem.rhs[static_cast<size_t>(v)]);
  }
  det.solverIterations = internal::solveSmoothField<3>(
      impl_->neighbours, problem, options_.smoothness, options_.solverIterations,
      options_.solverTolerance, &det.displacement);

  TriMesh mesh = gm;
  auto applyDisplacement = [&] {
    for (int v = 0; v < nv; ++v) {
      mesh.positions[static_cast<size_t>(v)] =
          gm.positions[static_cast<size_t>(v)] + det.displacement[static_cast<size_t>(v)];
    }
  };
  applyDisplacement();
  // Folds: where slices of neighbouring parts or views disagree (near-horizontal surfaces,
  // such as the tops of the shoulders, change rows quickly), triangles can turn over. Their
  // vertices and two rings around them trust their estimates less and follow their
  // neighbours, a few rounds.
  for (int round = 0; round < options_.foldRepairRounds; ++round) {
    std::vector<uint8_t> mark(static_cast<size_t>(nv), 0);
    int folds = 0;
    for (const auto& t : gm.triangles) {
      if (triangleNormal(gm.positions, t).dot(triangleNormal(mesh.positions, t)) > 0) continue;
      ++folds;
      for (int k = 0; k < 3; ++k) mark[static_cast<size_t>(t[k])] = 1;
    }
    det.foldsRepaired.push_back(folds);
    if (folds == 0) break;
    for (int ring = 0; ring < 2; ++ring) {
      std::vector<uint8_t> grown = mark;
      for (int v = 0; v < nv; ++v) {
        if (!mark[static_cast<size_t>(v)]) continue;
        for (int u : impl_->neighbours[static_cast<size_t>(v)]) grown[static_cast<size_t>(u)] = 1;
      }
      mark = std::move(grown);
    }
    for (int v = 0; v < nv; ++v) {
      if (!mark[static_cast<size_t>(v)]) continue;
      problem.weight[static_cast<size_t>(v)] *= options_.foldRepairWeight;
      problem.rhs[static_cast<size_t>(v)] *= options_.foldRepairWeight;
    }
    det.solverIterations += internal::solveSmoothField<3>(
        impl_->neighbours, problem, options_.smoothness, options_.solverIterations,
        options_.solverTolerance, &det.displacement);
    applyDisplacement();
  }
  computeNormals(&mesh);

  // --- 6. Refinement against the silhouettes. ---
  if (options_.refine) {
    std::vector<RefineView> rv;
    for (size_t i : used) rv.push_back({&inputs[i].camera, inputs[i].mask});
    refineToSilhouettes(&mesh, rv, options_.refineOptions, &det.refine, &gm);
    avatar.refined = true;
  }

  bool finite = true;
  for (const auto& p : mesh.positions) finite = finite && p.allFinite();
  if (!finite) {
    return fail(
        "The deformation gave non-finite vertex positions (a bug, or options out of range): "
        "report it with the capture.");
  }

  // --- 4. The skeleton from the total displacement around each joint. ---
  const Skeleton& gs = generic_->skeleton;
  std::map<std::string, Vector3d> centres, sites;
  auto segmentsNear = [&](int j) {
    std::vector<uint8_t> use(static_cast<size_t>(gs.size()), 0);
    use[static_cast<size_t>(j)] = 1;
    if (gs.joint(j).parent >= 0) use[static_cast<size_t>(gs.joint(j).parent)] = 1;
    for (int c : gs.children(j)) use[static_cast<size_t>(c)] = 1;
    return use;
  };
  const double sigma = options_.jointSigma_m;
  for (int j = 0; j < gs.size(); ++j) {
    const LocalAffine f = fitLocalAffine(gm.positions, mesh.positions, gm.segment, segmentsNear(j),
                                         gs.joint(j).center, sigma, options_.jointRegularisation);
    centres[gs.joint(j).name] = gs.joint(j).center + f.b;
  }
  for (const Site& s : gs.sites()) {
    const LocalAffine f =
        fitLocalAffine(gm.positions, mesh.positions, gm.segment, segmentsNear(s.joint), s.position,
                       sigma, options_.jointRegularisation);
    sites[s.name] = s.position + f.b;
  }
  if (avatar.flags & kAvatarLegsHidden) {
    // Paper 2.5: under a skirt the silhouette misplaces the hips and knees. The legs' joints
    // go where the body's proportions put them, on the person's own axis and feet.
    const double genericStature = gs.height();
    double sole = 1e9;
    for (const char* n : {"l_heel", "r_heel", "l_forefoot_tip", "r_forefoot_tip"})
      sole = std::min(sole, sites[n].y());
    const double stature = sites["skull_tip"].y() - sole;
    const double k = stature / genericStature;
    const Vector3d pelvis = centres["sacroiliac"];
    const Vector3d gPelvis = gs.joint(*gs.indexOf("sacroiliac")).center;
    for (const char* side : {"l_", "r_"}) {
      const std::string hip = str(side, "hip"), knee = str(side, "knee"),
                        ankle = str(side, "ankle");
      const Vector3d gh = gs.joint(*gs.indexOf(hip)).center;
      const Vector3d gk = gs.joint(*gs.indexOf(knee)).center;
      const Vector3d ga = gs.joint(*gs.indexOf(ankle)).center;
      const Vector3d h(pelvis.x() + k * (gh.x() - gPelvis.x()), sole + k * gh.y(),
                       pelvis.z() + k * (gh.z() - gPelvis.z()));
      const Vector3d a = centres[ankle];
      // The knee where the generic leg has it, between the hip and the ankle.
      const double f = (gh.y() - gk.y()) / std::max(gh.y() - ga.y(), 1e-6);
      centres[hip] = h;
      centres[knee] = h + f * (a - h);
    }
  }
  Skeleton skeleton = gs;
  if (Status st = skeleton.setCenters(centres, false); !st.isOk()) {
    return fail(
        str("The skeleton could not be placed (", st.message(), "): report it with the capture."));
  }
  if (Status st = skeleton.setSites(sites, true); !st.isOk()) {
    return fail(str("The skeleton's sites could not be placed (", st.message(),
                    "): report it with the capture."));
  }

  // --- Checks of the mesh. ---
  int folded = 0;
  for (const auto& t : gm.triangles) {
    if (triangleNormal(gm.positions, t).dot(triangleNormal(mesh.positions, t)) <= 0) ++folded;
  }
  if (folded > options_.maxFoldFraction * gm.numTriangles()) {
    avatar.flags |= kAvatarMeshFolds;
    sentences.push_back(str(folded,
                            " triangles turned over in the deformation: the silhouettes "
                            "and the generic model disagree strongly somewhere (a pose far "
                            "from the capture pose?); check the preview."));
  }

  // --- 5. Texture. ---
  std::vector<TextureView> tv;
  for (size_t i : used) {
    if (inputs[i].image.empty()) continue;
    tv.push_back({&inputs[i].camera, inputs[i].image, inputs[i].mask, inputs[i].keyColour});
  }
  avatar.mesh = std::move(mesh);
  makeSegmentBoxAtlas(&avatar.mesh, options_.texture.size);
  if (tv.empty()) {
    sentences.push_back("No colour images were given: the avatar is untextured (grey).");
    avatar.texture =
        cv::Mat(options_.texture.size, options_.texture.size, CV_8UC3, cv::Scalar(170, 170, 170));
  } else {
    TextureReport tr;
    avatar.texture = bakeTexture(avatar.mesh, tv, options_.texture, &tr);
    avatar.lighting = tr.lighting;
    det.texture = tr;
  }
  avatar.skeleton = std::move(skeleton);

  // --- Fit in every view given. ---
  for (size_t i = 0; i < inputs.size(); ++i) {
    const AvatarInputView& in = inputs[i];
    AvatarViewFit fit;
    fit.view = in.camera.name;
    const auto role = orthogonalRole(in.camera, options_.maxRoleAngleDeg);
    fit.role = role ? toString(*role) : "";
    fit.used = det.views[i].used;
    if (in.camera.validate().isOk() && !in.mask.empty() &&
        in.mask.size() == cv::Size(in.camera.width, in.camera.height)) {
      fit.iou = projectionIou(avatar.mesh, in.camera, in.mask, &impl_->renderer);
    }
    if (fit.used && fit.iou < options_.minFitIou) {
      avatar.flags |= kAvatarPoorFit;
      sentences.push_back(str("The avatar fits view '", fit.view, "' badly (silhouette IoU ",
                              std::lround(fit.iou * 1000) / 1000.0,
                              "): check that view's silhouette and calibration."));
    }
    avatar.fits.push_back(fit);
  }

  const uint32_t partial = kAvatarMissingView | kAvatarNoPerson | kAvatarLegsHidden |
                           kAvatarStride | kAvatarFeaturesPartial | kAvatarViewsDisagree |
                           kAvatarPoorFit | kAvatarObliqueView | kAvatarBadView | kAvatarMeshFolds;
  avatar.status = (avatar.flags & partial) ? AvatarStatus::kPartial : AvatarStatus::kOk;
  avatar.reason = sentences.empty() ? "ok" : join(sentences, " ");
  if (Status s = validateAvatar(avatar); !s.isOk()) {
    return fail(str("The avatar did not pass its own checks (", s.message(),
                    "): report it with the capture."));
  }
  const auto t1 = std::chrono::steady_clock::now();
  det.seconds = std::chrono::duration<double>(t1 - t0).count();
  return avatar;
}

}  // namespace modelcap
