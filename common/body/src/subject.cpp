#include "modelcap/body/subject.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include <opencv2/imgproc.hpp>

#include "modelcap/core/strings.hpp"

namespace modelcap {

namespace {

using Eigen::Vector3d;

// splitmix64: a portable, fully specified generator (std distributions are not).
class Rng {
 public:
  explicit Rng(uint64_t seed) : s_(seed ^ 0x6d6f64656c636170ull) {}
  uint64_t next() {
    uint64_t z = (s_ += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double uniform(double a, double b) {
    return a + (b - a) * static_cast<double>(next() >> 11) * 0x1.0p-53;
  }
  bool chance(double p) { return uniform(0, 1) < p; }
  int pick(int n) { return static_cast<int>(next() % static_cast<uint64_t>(n)); }

 private:
  uint64_t s_;
};

cv::Vec3b hsvColour(Rng& r, double sMin, double sMax, double vMin, double vMax) {
  cv::Mat hsv(
      1, 1, CV_8UC3,
      cv::Scalar(r.uniform(0, 180), r.uniform(sMin, sMax) * 255, r.uniform(vMin, vMax) * 255));
  cv::Mat bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  return bgr.at<cv::Vec3b>(0, 0);
}

cv::Vec3b mix(const cv::Vec3b& a, const cv::Vec3b& b, double t) {
  cv::Vec3b o;
  for (int c = 0; c < 3; ++c) o[c] = cv::saturate_cast<uchar>(a[c] * (1 - t) + b[c] * t);
  return o;
}

}  // namespace

SubjectParams subjectParams(uint64_t seed) {
  Rng r(seed);
  SubjectParams p;
  p.seed = seed;
  p.height_m = r.uniform(1.50, 1.95);
  p.legLength = r.uniform(0.94, 1.06);
  p.armLength = r.uniform(0.94, 1.06);
  p.torsoLength = r.uniform(0.95, 1.05);
  p.shoulderWidth_m = r.uniform(-0.012, 0.022);
  p.hipWidth_m = r.uniform(-0.008, 0.016);
  const double build = r.uniform(0.9, 1.14);  // slim .. heavy, correlates the girths
  auto g = [&](double spread) { return build * r.uniform(1 - spread, 1 + spread); };
  BodyShape& s = p.shape;
  s.torsoGirth = g(0.05);
  s.chestGirth = g(0.06);
  s.hipGirth = g(0.06);
  s.armGirth = g(0.07);
  s.forearmGirth = g(0.06);
  s.thighGirth = g(0.07);
  s.calfGirth = g(0.07);
  s.neckGirth = g(0.05);
  s.headSize = r.uniform(0.95, 1.05);
  s.handSize = r.uniform(0.95, 1.05);
  s.footSize = r.uniform(0.95, 1.05);
  s.belly = r.chance(0.4) ? r.uniform(0.0, 0.045) * build : 0.0;
  s.buttocks = r.uniform(0.0, 0.02);
  ClothingGeometry& c = p.clothing;
  const double lower = r.uniform(0, 1);
  c.lower = lower < 0.5 ? LowerGarment::kTrousers
                        : (lower < 0.75 ? LowerGarment::kShorts : LowerGarment::kSkirt);
  c.skirtHem = r.uniform(0.3, 0.62);
  c.skirtFlare = r.uniform(0.03, 0.14);
  c.longCoat = r.chance(0.2);
  c.coatHem = r.uniform(0.45, 0.7);
  c.longSleeves = r.chance(0.6);
  c.looseSleeves = c.longSleeves && r.chance(0.4);
  Appearance& a = p.appearance;
  static const cv::Vec3b skins[] = {{150, 180, 235}, {120, 160, 220}, {100, 140, 200},
                                    {80, 115, 170},  {60, 90, 140},   {40, 60, 100},
                                    {130, 175, 225}};
  a.skin = mix(skins[r.pick(7)], skins[r.pick(7)], r.uniform(0, 1));
  static const cv::Vec3b hairs[] = {{20, 25, 30},    {30, 50, 80},    {40, 90, 150},
                                    {120, 170, 210}, {150, 150, 150}, {20, 40, 110}};
  a.hair = hairs[r.pick(6)];
  a.eyes = r.chance(0.5) ? cv::Vec3b(40, 60, 90) : cv::Vec3b(140, 100, 60);
  a.lips = mix(a.skin, cv::Vec3b(80, 70, 170), 0.45);
  a.shirt = hsvColour(r, 0.3, 0.9, 0.35, 0.95);
  a.shirt2 = r.chance(0.5) ? cv::Vec3b(235, 235, 235) : hsvColour(r, 0.2, 0.9, 0.2, 0.9);
  a.lower = hsvColour(r, 0.2, 0.8, 0.15, 0.7);
  a.lower2 = mix(a.lower, cv::Vec3b(240, 240, 240), 0.35);
  a.shoes = hsvColour(r, 0.0, 0.5, 0.08, 0.45);
  a.coat = hsvColour(r, 0.2, 0.7, 0.2, 0.6);
  a.print = hsvColour(r, 0.6, 1.0, 0.7, 1.0);
  if (cv::norm(cv::Vec3d(a.print) - cv::Vec3d(a.shirt)) < 120 ||
      cv::norm(cv::Vec3d(a.print) - cv::Vec3d(a.shirt2)) < 120)
    a.print = cv::Vec3b(static_cast<uchar>(255 - a.shirt[0]), static_cast<uchar>(255 - a.shirt[1]),
                        static_cast<uchar>(255 - a.shirt[2]));
  const double pat = r.uniform(0, 1);
  a.shirtPattern =
      pat < 0.4 ? Pattern::kPlain : (pat < 0.75 ? Pattern::kStripes : Pattern::kChecks);
  a.lowerPattern = r.chance(0.25) ? Pattern::kChecks : Pattern::kPlain;
  a.patternPeriod_m = r.uniform(0.03, 0.07);
  a.longHair = r.chance(0.4);
  a.printShape = r.pick(3);
  return p;
}

Skeleton subjectSkeleton(const SubjectParams& p) {
  const Skeleton base = Skeleton::capture(1.75);
  std::map<std::string, Vector3d> c, s;
  auto J = [&](const char* n) { return base.joint(*base.indexOf(n)).center; };
  auto S = [&](const char* n) {
    return base.sites()[static_cast<size_t>(*base.siteIndexOf(n))].position;
  };
  c["HumanoidRoot"] = J("HumanoidRoot");
  c["sacroiliac"] = J("sacroiliac");
  const Vector3d vl5 = J("vl5");
  c["vl5"] = vl5;
  auto up = [&](const Vector3d& x) {
    return Vector3d(x.x(), vl5.y() + (x.y() - vl5.y()) * p.torsoLength, x.z());
  };
  c["vc4"] = up(J("vc4"));
  c["skullbase"] = up(J("skullbase"));
  s["skull_tip"] = c["skullbase"] + (S("skull_tip") - J("skullbase"));
  for (int side = 0; side < 2; ++side) {
    const std::string L = side == 0 ? "l_" : "r_";
    const double sx = side == 0 ? 1.0 : -1.0;
    auto j = [&](const std::string& n) { return J((L + n).c_str()); };
    auto st = [&](const std::string& n) { return S((L + n).c_str()); };
    const Vector3d sh = up(j("shoulder")) + Vector3d(sx * p.shoulderWidth_m, 0, 0);
    const Vector3d el = sh + (j("elbow") - j("shoulder")) * p.armLength;
    const Vector3d wr = el + (j("wrist") - j("elbow")) * p.armLength;
    c[L + "shoulder"] = sh;
    c[L + "elbow"] = el;
    c[L + "wrist"] = wr;
    s[L + "hand_tip"] = wr + (st("hand_tip") - j("wrist"));
    const Vector3d hp = j("hip") + Vector3d(sx * p.hipWidth_m, 0, 0);
    const Vector3d kn = hp + (j("knee") - j("hip")) * p.legLength;
    const Vector3d an = kn + (j("ankle") - j("knee")) * p.legLength;
    c[L + "hip"] = hp;
    c[L + "knee"] = kn;
    c[L + "ankle"] = an;
    s[L + "forefoot_tip"] = an + (st("forefoot_tip") - j("ankle"));
    s[L + "heel"] = an + (st("heel") - j("ankle"));
  }
  // soles back on y = 0
  double minY = 1e9;
  for (const auto& [n, x] : s) minY = std::min(minY, x.y());
  for (auto& [n, x] : c) x.y() -= minY;
  for (auto& [n, x] : s) x.y() -= minY;
  Skeleton sk = base;
  MC_CHECK(sk.setCenters(c, false).isOk(), "subject joint centres");
  MC_CHECK(sk.setSites(s, true).isOk(), "subject sites");
  return sk.scaledToHeight(p.height_m);
}

namespace {

enum Region : uint8_t { kNone = 0, kSkin, kHair, kShirt, kLower, kShoes, kCoat };

struct PaintContext {
  const BodyModel& body;
  const ClothingGeometry& cl;
  const Appearance& look;
  double sc, hs, tipY, skbY, hipY, waistY, neckY, coatHemY, skirtHemY, shY;
  std::vector<std::string> jointName;
};

Region regionAt(const PaintContext& c, const Vector3d& p, int label, bool front) {
  const Skeleton& sk = c.body.skeleton;
  const std::string& n = c.jointName[static_cast<size_t>(label)];
  auto along = [&](int j) {
    const Vector3d a = sk.joint(j).center;
    const double L = sk.segmentLength(j);
    return L > 0 ? (p - a).dot(sk.boneDirection(j)) / L : 0.0;
  };
  const bool coat = c.cl.longCoat;
  if (n == "skullbase") {
    const double hairline = c.tipY - 0.062 * c.hs;
    if (p.y() > hairline) return kHair;
    if (!front && p.y() > c.skbY - (c.look.longHair ? 0.04 : 0.0) * c.sc) return kHair;
    if (std::abs(p.x()) > 0.066 * c.hs && p.y() > c.tipY - 0.13 * c.hs && p.z() < 0.03 * c.hs)
      return kHair;
    return kSkin;
  }
  if (n == "vc4") {
    if (c.look.longHair && !front && p.y() > c.neckY) return kHair;
    if (coat && p.y() < c.neckY + 0.015) return kCoat;
    return kSkin;
  }
  if (n == "vl5" || n == "sacroiliac") {
    if (coat && p.y() > c.coatHemY) return kCoat;
    if (p.y() >= c.waistY) {
      if (p.y() > c.neckY - 0.035 * c.sc && front && std::abs(p.x()) < 0.055 * c.sc) return kSkin;
      if (c.look.longHair && !front && p.y() > c.neckY - 0.03 * c.sc &&
          std::abs(p.x()) < 0.08 * c.sc)
        return kHair;
      return kShirt;
    }
    return kLower;
  }
  if (n == "l_shoulder" || n == "r_shoulder") {
    if (coat) return kCoat;
    return (c.cl.longSleeves || along(label) < 0.5) ? kShirt : kSkin;
  }
  if (n == "l_elbow" || n == "r_elbow") {
    if (coat) return kCoat;
    return (c.cl.longSleeves || c.cl.looseSleeves) && along(label) < 0.96 ? kShirt : kSkin;
  }
  if (n == "l_wrist" || n == "r_wrist") return kSkin;
  if (n == "l_hip" || n == "r_hip") {
    if (coat && p.y() > c.coatHemY) return kCoat;
    switch (c.cl.lower) {
      case LowerGarment::kTrousers:
        return kLower;
      case LowerGarment::kShorts:
        return along(label) < 0.5 ? kLower : kSkin;
      case LowerGarment::kSkirt:
        return p.y() > c.skirtHemY ? kLower : kSkin;
    }
  }
  if (n == "l_knee" || n == "r_knee") {
    if (coat && p.y() > c.coatHemY) return kCoat;
    if (c.cl.lower == LowerGarment::kTrousers) return kLower;
    if (c.cl.lower == LowerGarment::kSkirt && p.y() > c.skirtHemY) return kLower;
    return kSkin;
  }
  if (n == "l_ankle" || n == "r_ankle") {
    if (p.y() < 0.075 * c.sc) return kShoes;
    return c.cl.lower == LowerGarment::kTrousers ? kLower : kSkin;
  }
  return kSkin;
}

cv::Vec3b patterned(Pattern pat, const cv::Vec3b& a, const cv::Vec3b& b, const Vector3d& p,
                    double period) {
  const int iy = static_cast<int>(std::floor(p.y() / period));
  const int ix = static_cast<int>(std::floor((p.x() + 2.0) / period));
  const int iz = static_cast<int>(std::floor((p.z() + 2.0) / period));
  switch (pat) {
    case Pattern::kPlain:
      return a;
    case Pattern::kStripes:
      return (iy & 1) ? b : a;
    case Pattern::kChecks:
      return ((iy + ix + iz) & 1) ? mix(a, b, 0.6) : a;
  }
  return a;
}

}  // namespace

cv::Mat paintTexture(const BodyModel& body, const ClothingGeometry& clothing,
                     const Appearance& look, int size) {
  const Skeleton& sk = body.skeleton;
  const TriMesh& m = body.mesh;
  auto J = [&](const char* n) { return sk.joint(*sk.indexOf(n)).center; };
  const double H = sk.height();
  PaintContext c{body, clothing, look, H / 1.75, H / 1.75, 0, 0, 0, 0, 0, 0, 0, 0, {}};
  c.tipY = sk.sites()[static_cast<size_t>(*sk.siteIndexOf("skull_tip"))].position.y();
  c.skbY = J("skullbase").y();
  c.hipY = 0.5 * (J("l_hip").y() + J("r_hip").y());
  c.shY = 0.5 * (J("l_shoulder").y() + J("r_shoulder").y());
  c.waistY = c.hipY + 0.2 * (c.shY - c.hipY);
  c.neckY = c.hipY + 1.06 * (c.shY - c.hipY);
  c.coatHemY = clothing.coatHem * c.hipY;
  c.skirtHemY = clothing.skirtHem * c.hipY - 0.02 * c.sc;  // includes the hem's underside
  for (const auto& j : sk.joints()) c.jointName.push_back(j.name);

  // Bake 3D position, label and chart of every covered texel from the corner-UV triangles.
  cv::Mat posImg(size, size, CV_32FC3, cv::Scalar(0, 0, 0));
  cv::Mat labelImg(size, size, CV_32S, cv::Scalar(-1));
  cv::Mat frontImg(size, size, CV_8U, cv::Scalar(0));
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    Eigen::Vector2d q[3];
    for (int k = 0; k < 3; ++k) q[k] = m.cornerUvs[t][static_cast<size_t>(k)] * size;
    const int x0 =
        std::max(0, static_cast<int>(std::floor(std::min({q[0].x(), q[1].x(), q[2].x()}))));
    const int x1 =
        std::min(size - 1, static_cast<int>(std::ceil(std::max({q[0].x(), q[1].x(), q[2].x()}))));
    const int y0 =
        std::max(0, static_cast<int>(std::floor(std::min({q[0].y(), q[1].y(), q[2].y()}))));
    const int y1 =
        std::min(size - 1, static_cast<int>(std::ceil(std::max({q[0].y(), q[1].y(), q[2].y()}))));
    const double area =
        (q[1] - q[0]).x() * (q[2] - q[0]).y() - (q[1] - q[0]).y() * (q[2] - q[0]).x();
    if (std::abs(area) < 1e-12) continue;
    const auto& tr = m.triangles[t];
    const bool front = m.cornerUvs[t][0].x() < 0.5;
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2d s(x + 0.5, y + 0.5);
        auto edge = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
          return ((b - a).x() * (s - a).y() - (b - a).y() * (s - a).x()) / area;
        };
        const double w0 = edge(q[1], q[2]), w1 = edge(q[2], q[0]), w2 = edge(q[0], q[1]);
        const double eps = -0.02;
        if (w0 < eps || w1 < eps || w2 < eps) continue;
        const Vector3d p = w0 * m.positions[static_cast<size_t>(tr[0])] +
                           w1 * m.positions[static_cast<size_t>(tr[1])] +
                           w2 * m.positions[static_cast<size_t>(tr[2])];
        posImg.at<cv::Vec3f>(y, x) = cv::Vec3f(static_cast<float>(p.x()), static_cast<float>(p.y()),
                                               static_cast<float>(p.z()));
        const int best = w0 >= w1 && w0 >= w2 ? 0 : (w1 >= w2 ? 1 : 2);
        labelImg.at<int>(y, x) = m.segment[static_cast<size_t>(tr[best])];
        frontImg.at<uchar>(y, x) = front ? 1 : 0;
      }
  }
  cv::Mat tex(size, size, CV_8UC3, cv::Scalar(look.skin[0], look.skin[1], look.skin[2]));
  cv::Mat region(size, size, CV_8U, cv::Scalar(kNone));
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const int label = labelImg.at<int>(y, x);
      if (label < 0) continue;
      const cv::Vec3f& pf = posImg.at<cv::Vec3f>(y, x);
      const Vector3d p(pf[0], pf[1], pf[2]);
      const Region r = regionAt(c, p, label, frontImg.at<uchar>(y, x) != 0);
      region.at<uchar>(y, x) = r;
      cv::Vec3b col = look.skin;
      switch (r) {
        case kSkin:
        case kNone:
          col = look.skin;
          break;
        case kHair:
          col = look.hair;
          break;
        case kShirt:
          col = patterned(look.shirtPattern, look.shirt, look.shirt2, p, look.patternPeriod_m);
          break;
        case kLower:
          col =
              patterned(look.lowerPattern, look.lower, look.lower2, p, look.patternPeriod_m * 1.4);
          break;
        case kShoes:
          col = look.shoes;
          break;
        case kCoat:
          col = look.coat;
          break;
      }
      // fine deterministic grain so the surface is not a flat colour (helps tracking)
      const uint32_t hsh =
          static_cast<uint32_t>(x * 73856093u) ^ static_cast<uint32_t>(y * 19349663u);
      const int grain = static_cast<int>(hsh % 13u) - 6;
      for (int k = 0; k < 3; ++k) col[k] = cv::saturate_cast<uchar>(col[k] + grain);
      tex.at<cv::Vec3b>(y, x) = col;
    }
  // grow covered texels into the gaps (bilinear lookups near chart borders stay on colour)
  cv::Mat covered = region != kNone;
  tex.setTo(cv::Scalar(0, 0, 0), ~covered);  // dilation takes the max: empty texels must be 0
  for (int it = 0; it < 4; ++it) {
    cv::Mat grown;
    cv::dilate(tex, grown, cv::Mat());
    cv::Mat newCovered;
    cv::dilate(covered, newCovered, cv::Mat());
    cv::Mat fill = newCovered & ~covered;
    grown.copyTo(tex, fill);
    covered = newCovered;
  }
  tex.setTo(cv::Scalar(look.skin[0], look.skin[1], look.skin[2]), ~covered);

  // Face and print, drawn in the front chart.
  auto px = [&](const Vector3d& p) {
    const Eigen::Vector2d uv = body.atlas.uv(p, true) * size;
    return cv::Point2d(uv.x(), uv.y());
  };
  const double sxPerM = 0.49 * size / (body.atlas.xmax - body.atlas.xmin);
  const double syPerM = 0.99 * size / (body.atlas.ymax - body.atlas.ymin);
  auto axes = [&](double rx, double ry) {
    return cv::Size(std::max(1, static_cast<int>(std::lround(rx * sxPerM))),
                    std::max(1, static_cast<int>(std::lround(ry * syPerM))));
  };
  auto ipt = [](cv::Point2d p) {
    return cv::Point(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)));
  };
  const double hs = c.hs;
  const double eyeY = c.tipY - 0.112 * hs;
  for (double sx : {-1.0, 1.0}) {
    const cv::Point e = ipt(px(Vector3d(sx * 0.031 * hs, eyeY, 0)));
    cv::ellipse(tex, e, axes(0.011 * hs, 0.0055 * hs), 0, 0, 360, cv::Scalar(245, 245, 245),
                cv::FILLED, cv::LINE_AA);
    cv::ellipse(tex, e, axes(0.0048 * hs, 0.0048 * hs), 0, 0, 360,
                cv::Scalar(look.eyes[0], look.eyes[1], look.eyes[2]), cv::FILLED, cv::LINE_AA);
    cv::ellipse(tex, e, axes(0.002 * hs, 0.002 * hs), 0, 0, 360, cv::Scalar(10, 10, 10), cv::FILLED,
                cv::LINE_AA);
    const cv::Point b0 = ipt(px(Vector3d(sx * 0.018 * hs, eyeY + 0.016 * hs, 0)));
    const cv::Point b1 = ipt(px(Vector3d(sx * 0.045 * hs, eyeY + 0.013 * hs, 0)));
    cv::line(tex, b0, b1, cv::Scalar(look.hair[0], look.hair[1], look.hair[2]) * 0.8, 3,
             cv::LINE_AA);
  }
  const cv::Vec3b shadow = mix(look.skin, cv::Vec3b(30, 40, 60), 0.35);
  cv::ellipse(tex, ipt(px(Vector3d(0, c.tipY - 0.152 * hs, 0))), axes(0.009 * hs, 0.004 * hs), 0, 0,
              360, cv::Scalar(shadow[0], shadow[1], shadow[2]), cv::FILLED, cv::LINE_AA);
  cv::ellipse(tex, ipt(px(Vector3d(0, c.tipY - 0.178 * hs, 0))), axes(0.021 * hs, 0.006 * hs), 0, 0,
              360, cv::Scalar(look.lips[0], look.lips[1], look.lips[2]), cv::FILLED, cv::LINE_AA);
  // shirt / coat print on the chest front only
  {
    cv::Mat layer = tex.clone();
    const Vector3d centre(0, c.hipY + 0.66 * (c.shY - c.hipY), 0);
    const cv::Point ctr = ipt(px(centre));
    const cv::Scalar pc(look.print[0], look.print[1], look.print[2]);
    if (look.printShape == 0) {
      cv::ellipse(layer, ctr, axes(0.055 * c.sc, 0.055 * c.sc), 0, 0, 360, pc, cv::FILLED,
                  cv::LINE_AA);
      cv::ellipse(layer, ctr, axes(0.03 * c.sc, 0.03 * c.sc), 0, 0, 360,
                  cv::Scalar(255, 255, 255) - pc, cv::FILLED, cv::LINE_AA);
    } else if (look.printShape == 1) {
      std::vector<cv::Point> star;
      for (int k = 0; k < 10; ++k) {
        const double a = M_PI / 2 + k * M_PI / 5, r = (k % 2 ? 0.026 : 0.062) * c.sc;
        star.push_back(ipt(px(centre + Vector3d(r * std::cos(a), r * std::sin(a), 0))));
      }
      cv::fillPoly(layer, std::vector<std::vector<cv::Point>>{star}, pc, cv::LINE_AA);
    } else {
      const cv::Point a = ipt(px(centre + Vector3d(-0.09 * c.sc, 0.035 * c.sc, 0)));
      const cv::Point b = ipt(px(centre + Vector3d(0.09 * c.sc, -0.035 * c.sc, 0)));
      cv::rectangle(layer, a, b, pc, cv::FILLED);
      cv::putText(layer, "MC", cv::Point(a.x + 6, b.y - 6), cv::FONT_HERSHEY_SIMPLEX, 0.9,
                  cv::Scalar(20, 20, 20), 2, cv::LINE_AA);
    }
    const cv::Mat mask = (region == kShirt) | (region == kCoat);
    layer.copyTo(tex, mask);
  }
  return tex;
}

Landmarks findLandmarks(const BodyModel& body) {
  const Skeleton& sk = body.skeleton;
  const TriMesh& m = body.mesh;
  auto JI = [&](const char* n) { return *sk.indexOf(n); };
  auto J = [&](const char* n) { return sk.joint(JI(n)).center; };
  auto argbest = [&](int label, auto score) {
    double best = -1e18;
    Vector3d bp = Vector3d::Zero();
    for (size_t v = 0; v < m.positions.size(); ++v) {
      if (label >= 0 && m.segment[v] != label) continue;
      const double s = score(m.positions[v]);
      if (s > best) {
        best = s;
        bp = m.positions[v];
      }
    }
    return bp;
  };
  Landmarks L;
  L.headTop = argbest(JI("skullbase"), [](const Vector3d& p) { return p.y(); });
  const double sc = sk.height() / 1.75;
  for (int side = 0; side < 2; ++side) {
    const std::string s = side == 0 ? "l_" : "r_";
    const int wr = JI((s + "wrist").c_str());
    const Vector3d w = sk.joint(wr).center, d = sk.boneDirection(wr);
    const Vector3d tip = argbest(wr, [&](const Vector3d& p) { return (p - w).dot(d); });
    const int an = JI((s + "ankle").c_str());
    const Vector3d toe = argbest(an, [&](const Vector3d& p) { return p.z() - 3.0 * p.y(); });
    const Vector3d heel = argbest(an, [&](const Vector3d& p) { return -p.z() - 3.0 * p.y(); });
    // armpit: the top of the gap between the arm and the torso in the frontal plane through
    // the shoulder centre (the apex a front or back camera sees): the highest surface point
    // that a vertical ray from below, in the gap, reaches.
    const int shj = JI((s + "shoulder").c_str());
    const Vector3d sh = sk.joint(shj).center;
    const double out = side == 0 ? 1.0 : -1.0;  // +X is the subject's left
    const double y0 = sh.y() - 0.30 * sc;
    Vector3d pit = sh - Vector3d(0, 0.1 * sc, 0);
    double bestTop = -1e18;
    for (double dx = -0.12 * sc; dx <= 0.25 * sc; dx += 0.001) {
      const Vector3d from(sh.x() + out * dx, y0, sh.z());
      if (isInside(m, from)) continue;
      const auto up = raycast(m, from, Vector3d::UnitY());
      if (!up || y0 + *up > sh.y() || y0 + *up <= bestTop) continue;
      bestTop = y0 + *up;
      pit = from + Vector3d(0, *up, 0);
    }
    (side == 0 ? L.leftHandTip : L.rightHandTip) = tip;
    (side == 0 ? L.leftToe : L.rightToe) = toe;
    (side == 0 ? L.leftHeel : L.rightHeel) = heel;
    (side == 0 ? L.leftArmpit : L.rightArmpit) = pit;
  }
  const Vector3d hipMid = 0.5 * (J("l_hip") + J("r_hip"));
  const auto hit = raycast(m, hipMid, Vector3d(0, -1, 0));
  L.crotch = hit ? Vector3d(hipMid - Vector3d(0, *hit, 0)) : hipMid - Vector3d(0, 0.08 * sc, 0);
  return L;
}

Subject makeSubject(const SubjectParams& params, const BodyMeshOptions& options, int textureSize) {
  Subject s;
  s.params = params;
  s.body = buildBodyModel(subjectSkeleton(params), params.shape, params.clothing, options);
  s.texture = paintTexture(s.body, params.clothing, params.appearance, textureSize);
  s.landmarks = findLandmarks(s.body);
  return s;
}

Subject makeSubject(uint64_t seed) {
  return makeSubject(subjectParams(seed));
}

std::string Subject::describe() const {
  const char* lower[] = {"trousers", "shorts", "skirt"};
  const char* pat[] = {"plain", "stripes", "checks"};
  return str("seed ", params.seed, ": ", static_cast<int>(std::lround(params.height_m * 100)),
             " cm, ", lower[static_cast<int>(params.clothing.lower)],
             params.clothing.longCoat ? ", long coat" : "",
             params.clothing.looseSleeves
                 ? ", loose sleeves"
                 : (params.clothing.longSleeves ? ", long sleeves" : ", short sleeves"),
             ", shirt ", pat[static_cast<int>(params.appearance.shirtPattern)], ", ",
             body.mesh.numTriangles(), " triangles");
}

cv::Mat previewImage(const TriMesh& mesh, const cv::Mat& texture, PreviewView view, int height) {
  Vector3d right, toCam;
  switch (view) {
    case PreviewView::kFront:
      right = {1, 0, 0};
      toCam = {0, 0, 1};
      break;
    case PreviewView::kLeft:
      right = {0, 0, -1};
      toCam = {1, 0, 0};
      break;
    case PreviewView::kBack:
      right = {-1, 0, 0};
      toCam = {0, 0, -1};
      break;
    case PreviewView::kRight:
      right = {0, 0, 1};
      toCam = {-1, 0, 0};
      break;
  }
  const Aabb box = boundingBox(mesh);
  const double s = 0.92 * height / std::max(box.size().y(), 1e-6);
  double umin = 1e9, umax = -1e9;
  for (const auto& p : mesh.positions) {
    umin = std::min(umin, p.dot(right));
    umax = std::max(umax, p.dot(right));
  }
  const int width = static_cast<int>(std::ceil((umax - umin) * s + 0.08 * height));
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(235, 235, 235));
  cv::Mat depth(height, width, CV_64F, cv::Scalar(-1e9));
  const double ox = 0.04 * height - umin * s, oy = 0.04 * height + box.max.y() * s;
  const bool hasTex = !texture.empty() && (!mesh.cornerUvs.empty() || !mesh.uvs.empty());
  const bool hasN = mesh.normals.size() == mesh.positions.size();
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tr = mesh.triangles[t];
    Eigen::Vector2d q[3];
    double z[3];
    for (int k = 0; k < 3; ++k) {
      const Vector3d& p = mesh.positions[static_cast<size_t>(tr[k])];
      q[k] = {ox + p.dot(right) * s, oy - p.y() * s};
      z[k] = p.dot(toCam);
    }
    const double area =
        (q[1] - q[0]).x() * (q[2] - q[0]).y() - (q[1] - q[0]).y() * (q[2] - q[0]).x();
    if (std::abs(area) < 1e-12) continue;
    const Vector3d fn =
        (mesh.positions[static_cast<size_t>(tr[1])] - mesh.positions[static_cast<size_t>(tr[0])])
            .cross(mesh.positions[static_cast<size_t>(tr[2])] -
                   mesh.positions[static_cast<size_t>(tr[0])])
            .normalized();
    const int x0 =
        std::max(0, static_cast<int>(std::floor(std::min({q[0].x(), q[1].x(), q[2].x()}))));
    const int x1 =
        std::min(width - 1, static_cast<int>(std::ceil(std::max({q[0].x(), q[1].x(), q[2].x()}))));
    const int y0 =
        std::max(0, static_cast<int>(std::floor(std::min({q[0].y(), q[1].y(), q[2].y()}))));
    const int y1 =
        std::min(height - 1, static_cast<int>(std::ceil(std::max({q[0].y(), q[1].y(), q[2].y()}))));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2d sp(x + 0.5, y + 0.5);
        auto edge = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
          return ((b - a).x() * (sp - a).y() - (b - a).y() * (sp - a).x()) / area;
        };
        const double w0 = edge(q[1], q[2]), w1 = edge(q[2], q[0]), w2 = edge(q[0], q[1]);
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const double zz = w0 * z[0] + w1 * z[1] + w2 * z[2];
        if (zz <= depth.at<double>(y, x)) continue;
        depth.at<double>(y, x) = zz;
        Vector3d n = fn;
        if (hasN)
          n = (w0 * mesh.normals[static_cast<size_t>(tr[0])] +
               w1 * mesh.normals[static_cast<size_t>(tr[1])] +
               w2 * mesh.normals[static_cast<size_t>(tr[2])])
                  .normalized();
        const double shade =
            0.3 + 0.7 * std::max(0.0, n.dot((toCam + Vector3d(0.3, 0.5, 0)).normalized()));
        cv::Vec3d col(170, 170, 170);
        if (hasTex) {
          Eigen::Vector2d uv = Eigen::Vector2d::Zero();
          for (int k = 0; k < 3; ++k) {
            const Eigen::Vector2d c = mesh.cornerUvs.empty()
                                          ? mesh.uvs[static_cast<size_t>(tr[k])]
                                          : mesh.cornerUvs[t][static_cast<size_t>(k)];
            uv += (k == 0 ? w0 : (k == 1 ? w1 : w2)) * c;
          }
          const int tx = std::clamp(static_cast<int>(uv.x() * texture.cols), 0, texture.cols - 1);
          const int ty = std::clamp(static_cast<int>(uv.y() * texture.rows), 0, texture.rows - 1);
          const cv::Vec3b tc = texture.at<cv::Vec3b>(ty, tx);
          col = cv::Vec3d(tc[0], tc[1], tc[2]);
        }
        img.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(col[0] * shade),
                                            cv::saturate_cast<uchar>(col[1] * shade),
                                            cv::saturate_cast<uchar>(col[2] * shade));
      }
  }
  return img;
}

cv::Mat previewSheet(const TriMesh& mesh, const cv::Mat& texture, int height) {
  std::vector<cv::Mat> v;
  for (PreviewView pv :
       {PreviewView::kFront, PreviewView::kLeft, PreviewView::kBack, PreviewView::kRight})
    v.push_back(previewImage(mesh, texture, pv, height));
  cv::Mat out;
  cv::hconcat(v, out);
  return out;
}

}  // namespace modelcap
