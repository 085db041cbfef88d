#include "modelcap/body/generic_model.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <map>
#include <unordered_map>

#include "modelcap/core/status.hpp"

namespace modelcap {

namespace {

using Eigen::Vector3d;

double smin(double a, double b, double k) {
  if (k <= 0) return std::min(a, b);
  const double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - h * h * k * 0.25;
}

double smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// One cross-section of a swept part: at axial fraction t, half-axis r1 along e1, r2p / r2n
// towards +e2 / -e2, centre offsets o1, o2 (metres).
struct Knot {
  double t, r1, r2p, r2n, o1 = 0, o2 = 0;
};

enum class LabelRule { kFixed, kSplitAlongAxis, kSkirt };

}  // namespace

struct ImplicitBody::Part {
  bool ellipsoid = false;
  Vector3d a = Vector3d::Zero(), d = Vector3d::UnitY(), e1 = Vector3d::UnitX(),
           e2 = Vector3d::UnitZ();
  double L = 1;
  std::vector<Knot> knots;  // sweep; ellipsoid: knots[0] = (0, r1, r2, r3(axial))
  double power = 2.0;       // superellipse exponent of the cross-section
  double capScale = 1.0;    // axial radius of the end caps / min cross-section radius
  double blend = -1;        // smooth-union radius with the rest (-1: the body's default)
  LabelRule rule = LabelRule::kFixed;
  int joint = 1, jointHigh = 1;          // label joint(s)
  double splitS = 0, splitWidth = 0.04;  // kSplitAlongAxis: metres along the axis from a
  int skirtL = 1, skirtR = 1;            // kSkirt: left/right thigh joints (jointHigh = pelvis)
  double skirtSplitY = 0;
  Vector3d lo, hi;  // conservative bounds

  Knot knotAt(double t) const {
    if (knots.size() == 1 || t <= knots.front().t) return knots.front();
    if (t >= knots.back().t) return knots.back();
    size_t i = 0;
    while (i + 2 < knots.size() && t > knots[i + 1].t) ++i;
    const Knot& k0 = knots[i];
    const Knot& k1 = knots[i + 1];
    const double h = k1.t - k0.t;
    const double u = (t - k0.t) / h;
    // Catmull-Rom tangents on non-uniform knots (one-sided at the ends).
    auto tangent = [&](size_t j, double Knot::*f) {
      const size_t a = j == 0 ? 0 : j - 1, b = std::min(j + 1, knots.size() - 1);
      return (knots[b].*f - knots[a].*f) / (knots[b].t - knots[a].t);
    };
    const double h00 = 2 * u * u * u - 3 * u * u + 1, h10 = u * u * u - 2 * u * u + u;
    const double h01 = -2 * u * u * u + 3 * u * u, h11 = u * u * u - u * u;
    auto interp = [&](double Knot::*f) {
      return h00 * (k0.*f) + h10 * h * tangent(i, f) + h01 * (k1.*f) + h11 * h * tangent(i + 1, f);
    };
    Knot k;
    k.t = t;
    k.r1 = interp(&Knot::r1);
    k.r2p = interp(&Knot::r2p);
    k.r2n = interp(&Knot::r2n);
    k.o1 = interp(&Knot::o1);
    k.o2 = interp(&Knot::o2);
    return k;
  }

  double value(const Vector3d& p) const {
    const Vector3d q = p - a;
    if (ellipsoid) {
      const Knot& k = knots[0];
      const double u = q.dot(e1) / k.r1, v = q.dot(e2) / k.r2p, w = q.dot(d) / k.r2n;
      return (std::sqrt(u * u + v * v + w * w) - 1.0) * std::min({k.r1, k.r2p, k.r2n});
    }
    const double s = q.dot(d);
    const double t = s / L;
    const double tc = std::clamp(t, knots.front().t, knots.back().t);
    const Knot k = knotAt(tc);
    const double u = q.dot(e1) - k.o1, v = q.dot(e2) - k.o2;
    const double r2 = v >= 0 ? k.r2p : k.r2n;
    const double rmin = std::min(k.r1, r2);
    double n;
    if (power == 2.0) {
      n = std::sqrt((u / k.r1) * (u / k.r1) + (v / r2) * (v / r2));
    } else {
      n = std::pow(std::pow(std::abs(u) / k.r1, power) + std::pow(std::abs(v) / r2, power),
                   1.0 / power);
    }
    const double e = (t - tc) * L / (rmin * capScale);
    return (std::sqrt(n * n + e * e) - 1.0) * rmin;
  }

  void finishBounds() {
    double rmax = 0, omax = 0;
    for (const Knot& k : knots) {
      rmax = std::max({rmax, k.r1, k.r2p, k.r2n});
      omax = std::max({omax, std::abs(k.o1), std::abs(k.o2)});
    }
    const double pad = rmax + omax + (ellipsoid ? 0 : rmax * capScale);
    if (ellipsoid) {
      lo = a.array() - pad;
      hi = a.array() + pad;
      return;
    }
    const Vector3d p0 = a + d * (knots.front().t * L), p1 = a + d * (knots.back().t * L);
    lo = p0.cwiseMin(p1).array() - pad;
    hi = p0.cwiseMax(p1).array() + pad;
  }

  void shares(const Vector3d& p, std::vector<std::pair<int, double>>* out) const {
    out->clear();
    switch (rule) {
      case LabelRule::kFixed:
        out->push_back({joint, 1.0});
        break;
      case LabelRule::kSplitAlongAxis: {
        const double w = smoothstep(splitS - splitWidth, splitS + splitWidth, (p - a).dot(d));
        if (w < 1) out->push_back({joint, 1 - w});
        if (w > 0) out->push_back({jointHigh, w});
        break;
      }
      case LabelRule::kSkirt: {
        const double up = smoothstep(skirtSplitY - 0.05, skirtSplitY + 0.05, p.y());
        const double left = smoothstep(-0.04, 0.04, p.x());
        if (up > 0) out->push_back({jointHigh, up});
        if ((1 - up) * left > 0) out->push_back({skirtL, (1 - up) * left});
        if ((1 - up) * (1 - left) > 0) out->push_back({skirtR, (1 - up) * (1 - left)});
        break;
      }
    }
  }
  int label(const Vector3d& p) const {
    switch (rule) {
      case LabelRule::kFixed:
        return joint;
      case LabelRule::kSplitAlongAxis:
        return (p - a).dot(d) < splitS ? joint : jointHigh;
      case LabelRule::kSkirt:
        return p.y() >= skirtSplitY ? jointHigh : (p.x() >= 0 ? skirtL : skirtR);
    }
    return joint;
  }
};

struct ImplicitBody::Impl {
  std::vector<Part> parts;
  double blend = 0.022;
  double cutoff = 0.08;
};

namespace {

using Part = ImplicitBody::Part;

// Frame for a bone along d: e2 follows `hint` (made orthogonal), e1 = e2 x d.
void setFrame(Part* p, const Vector3d& from, const Vector3d& to, const Vector3d& hint) {
  p->a = from;
  p->L = std::max((to - from).norm(), 1e-6);
  p->d = (to - from) / p->L;
  Vector3d e2 = hint - hint.dot(p->d) * p->d;
  if (e2.norm() < 1e-6) e2 = Vector3d::UnitZ() - Vector3d::UnitZ().dot(p->d) * p->d;
  p->e2 = e2.normalized();
  p->e1 = p->e2.cross(p->d);
}

Knot scaled(Knot k, double s) {
  k.r1 *= s;
  k.r2p *= s;
  k.r2n *= s;
  k.o1 *= s;
  k.o2 *= s;
  return k;
}

std::vector<Part> makeParts(const Skeleton& sk, const BodyShape& sh, const ClothingGeometry& cl) {
  auto J = [&](const char* n) { return sk.joint(*sk.indexOf(n)).center; };
  auto JI = [&](const char* n) { return *sk.indexOf(n); };
  auto S = [&](const char* n) {
    return sk.sites()[static_cast<size_t>(*sk.siteIndexOf(n))].position;
  };
  const double H = sk.height();
  const double sc = H / 1.75;
  std::vector<Part> parts;

  // ---- torso: a vertical superelliptic sweep from below the hips to the base of the neck.
  const Vector3d hipL = J("l_hip"), hipR = J("r_hip"), shL = J("l_shoulder"), shR = J("r_shoulder");
  const double hipY = 0.5 * (hipL.y() + hipR.y()), shY = 0.5 * (shL.y() + shR.y());
  const double span = shY - hipY;
  const double hipRatio = (hipL.x() - hipR.x()) / (2 * 0.0549 * H);
  const double shRatio = (shL.x() - shR.x()) / (2 * 0.1160 * H);
  const double cloth = cl.clothThickness;
  {
    Part p;
    const double y0 = hipY - 0.12 * span, y1 = hipY + 1.10 * span;
    setFrame(&p, Vector3d(0, y0, 0), Vector3d(0, y1, 0), Vector3d::UnitZ());
    p.power = 2.4;
    p.capScale = 0.55;
    // level (fraction of hip->shoulder span), half-width, front depth, back depth (metres @1.75)
    struct Lv {
      double f, hw, df, db;
    };
    const Lv lv[] = {
        {-0.12, 0.126, 0.074, 0.090}, {-0.06, 0.168, 0.086, 0.113}, {0.07, 0.163, 0.092, 0.104},
        {0.20, 0.146, 0.098, 0.090},  {0.32, 0.137, 0.094, 0.084},  {0.50, 0.148, 0.102, 0.088},
        {0.68, 0.160, 0.112, 0.094},  {0.84, 0.168, 0.104, 0.094},  {0.97, 0.168, 0.078, 0.082},
        {1.04, 0.130, 0.066, 0.070},  {1.10, 0.080, 0.056, 0.058}};
    for (const Lv& l : lv) {
      const double wr = hipRatio + (shRatio - hipRatio) * std::clamp((l.f - 0.1) / 0.6, 0.0, 1.0);
      const double g = l.f < 0.15 ? sh.hipGirth : (l.f < 0.45 ? sh.torsoGirth : sh.chestGirth);
      const double bellyW = std::exp(-std::pow((l.f - 0.2) / 0.14, 2));
      const double buttW = std::exp(-std::pow((l.f + 0.04) / 0.08, 2));
      Knot k{(l.f + 0.12) / 1.22, l.hw * sc * wr * g + cloth,
             l.df * sc * g + sh.belly * bellyW + cloth,
             l.db * sc * g + sh.buttocks * buttW + cloth};
      p.knots.push_back(k);
    }
    p.rule = LabelRule::kSplitAlongAxis;
    p.joint = JI("sacroiliac");
    p.jointHigh = JI("vl5");
    p.splitS = J("vl5").y() - y0;
    p.splitWidth = 0.05 * sc;
    parts.push_back(p);
  }
  // ---- neck
  const Vector3d vc4 = J("vc4"), skb = J("skullbase"), tip = S("skull_tip");
  {
    Part p;
    setFrame(&p, vc4 - Vector3d(0, 0.06 * sc, 0), skb + Vector3d(0, 0.02 * sc, 0),
             Vector3d::UnitZ());
    const double g = sh.neckGirth * sc;
    p.knots = {scaled({0.0, 0.068, 0.062, 0.066, 0, 0.0}, g),
               scaled({0.5, 0.057, 0.054, 0.058, 0, 0.006}, g),
               scaled({1.0, 0.054, 0.054, 0.056, 0, 0.01}, g)};
    p.joint = JI("vc4");
    p.capScale = 0.8;
    parts.push_back(p);
  }
  // ---- head: skull, jaw/face, nose (a single segment: skull)
  {
    const double hs = sc * sh.headSize;
    auto ell = [&](Vector3d c, double rx, double ry, double rz) {
      Part p;
      p.ellipsoid = true;
      p.a = c;
      p.e1 = Vector3d::UnitX();
      p.e2 = Vector3d::UnitZ();
      p.d = Vector3d::UnitY();
      p.knots = {{0, rx, rz, ry}};
      p.joint = JI("skullbase");
      p.blend = 0.02 * hs;
      return p;
    };
    const double top = tip.y();
    parts.push_back(
        ell(Vector3d(0, top - 0.105 * hs, -0.008 * hs), 0.080 * hs, 0.107 * hs, 0.100 * hs));
    parts.push_back(
        ell(Vector3d(0, top - 0.168 * hs, 0.022 * hs), 0.061 * hs, 0.064 * hs, 0.072 * hs));
    Part nose = ell(Vector3d(0, top - 0.142 * hs, 0.086 * hs), 0.014 * hs, 0.026 * hs, 0.022 * hs);
    nose.blend = 0.012 * hs;
    parts.push_back(nose);
    // ears
    for (double sx : {1.0, -1.0}) {
      Part ear = ell(Vector3d(sx * 0.079 * hs, top - 0.118 * hs, -0.01 * hs), 0.012 * hs, 0.03 * hs,
                     0.02 * hs);
      ear.blend = 0.01 * hs;
      parts.push_back(ear);
    }
  }
  // ---- arms
  for (int side = 0; side < 2; ++side) {
    const char* L = side == 0 ? "l_" : "r_";
    auto nm = [&](const char* base) { return std::string(L) + base; };
    const Vector3d sh_ = J(nm("shoulder").c_str()), el = J(nm("elbow").c_str()),
                   wr = J(nm("wrist").c_str());
    const Vector3d ht = S(nm("hand_tip").c_str());
    const double coat = cl.longCoat ? 0.012 : 0.0;
    {
      Part p;
      setFrame(&p, sh_, el, Vector3d::UnitZ());
      const double g = sh.armGirth * sc;
      const double c = coat + (cl.longSleeves ? cloth : cloth * 0.5);
      auto k = [&](double t, double r1, double r2) {
        return Knot{t, r1 * g + c, r2 * g + c, r2 * g + c};
      };
      p.knots = {k(-0.14, 0.040, 0.044), k(0.0, 0.050, 0.053), k(0.25, 0.050, 0.049),
                 k(0.6, 0.044, 0.043), k(1.0, 0.038, 0.037)};
      p.joint = JI(nm("shoulder").c_str());
      parts.push_back(p);
    }
    {
      Part p;
      setFrame(&p, el, wr, Vector3d::UnitZ());
      const double g = sh.forearmGirth * sc;
      const double c = coat + (cl.longSleeves ? cloth : 0.0);
      auto k = [&](double t, double r1, double r2) {
        const double loose = cl.looseSleeves ? (0.004 + 0.022 * smoothstep(0.1, 0.95, t)) : 0.0;
        return Knot{t, r1 * g + c + loose, r2 * g + c + loose * 1.3, r2 * g + c + loose * 1.3};
      };
      p.knots = {k(0.0, 0.039, 0.040), k(0.22, 0.042, 0.044), k(0.6, 0.033, 0.034),
                 k(1.0, 0.022, 0.029)};
      p.joint = JI(nm("elbow").c_str());
      parts.push_back(p);
    }
    {
      Part p;
      setFrame(&p, wr, ht, Vector3d::UnitZ());
      const double g = sh.handSize * sc;
      auto k = [&](double t, double r1, double r2) { return Knot{t, r1 * g, r2 * g, r2 * g}; };
      p.knots = {k(-0.04, 0.021, 0.028), k(0.3, 0.0185, 0.045), k(0.55, 0.016, 0.046),
                 k(0.8, 0.0135, 0.040), k(0.93, 0.012, 0.032)};
      p.power = 2.3;
      p.capScale = 0.9;
      p.joint = JI(nm("wrist").c_str());
      p.blend = 0.012 * sc;
      parts.push_back(p);
      // thumb: from the base of the palm, forward (+z) and along the hand
      Part t;
      const Vector3d dir = p.d;
      setFrame(&t, wr + dir * (0.02 * g) + Vector3d::UnitZ() * (0.026 * g),
               wr + dir * (0.08 * g) + Vector3d::UnitZ() * (0.046 * g), Vector3d::UnitX());
      t.knots = {{0, 0.014 * g, 0.014 * g, 0.014 * g}, {1, 0.0125 * g, 0.0125 * g, 0.0125 * g}};
      t.joint = p.joint;
      t.blend = 0.016 * sc;
      parts.push_back(t);
    }
  }
  // ---- legs
  const double kneeY = 0.5 * (J("l_knee").y() + J("r_knee").y());
  for (int side = 0; side < 2; ++side) {
    const char* L = side == 0 ? "l_" : "r_";
    auto nm = [&](const char* base) { return std::string(L) + base; };
    const Vector3d hp = J(nm("hip").c_str()), kn = J(nm("knee").c_str()),
                   an = J(nm("ankle").c_str());
    const Vector3d heel = S(nm("heel").c_str()), toe = S(nm("forefoot_tip").c_str());
    const double trousers = cl.lower == LowerGarment::kTrousers ? cloth : 0.0;
    {
      Part p;
      setFrame(&p, hp, kn, Vector3d::UnitZ());
      const double g = sh.thighGirth * sc;
      auto k = [&](double t, double r1, double r2, double o2) {
        return Knot{t, r1 * g + trousers, r2 * g + trousers, r2 * g + trousers, 0, o2 * g};
      };
      p.knots = {k(-0.1, 0.078, 0.082, 0.0), k(0.1, 0.080, 0.083, 0.004),
                 k(0.4, 0.069, 0.071, 0.006), k(0.75, 0.057, 0.057, 0.004),
                 k(1.0, 0.050, 0.052, 0.0)};
      p.joint = JI(nm("hip").c_str());
      parts.push_back(p);
      if (cl.lower == LowerGarment::kShorts) {
        Part s = p;
        s.knots = {k(-0.1, 0.090, 0.094, 0.0), k(0.1, 0.092, 0.095, 0.004),
                   k(0.5, 0.083, 0.085, 0.006)};
        s.capScale = 0.15;
        s.blend = 0.006;
        parts.push_back(s);
      }
    }
    {
      Part p;
      setFrame(&p, kn, an, Vector3d::UnitZ());
      const double g = sh.calfGirth * sc;
      auto k = [&](double t, double r1, double r2p, double r2n, double o2) {
        return Knot{t, r1 * g + trousers, r2p * g + trousers, r2n * g + trousers, 0, o2 * g};
      };
      p.knots = {k(0.0, 0.050, 0.050, 0.050, 0.0), k(0.28, 0.052, 0.046, 0.060, -0.008),
                 k(0.6, 0.043, 0.040, 0.046, -0.004), k(0.9, 0.032, 0.033, 0.035, 0.0),
                 k(1.0, 0.031, 0.033, 0.034, 0.0)};
      p.joint = JI(nm("knee").c_str());
      parts.push_back(p);
    }
    {
      const double g = sh.footSize * sc;
      // ankle down to the heel
      Part a;
      const Vector3d heelTop(heel.x(), 0.045 * g, heel.z() + 0.03 * g);
      setFrame(&a, an, heelTop, Vector3d::UnitZ());
      a.knots = {{0, 0.032 * g, 0.034 * g, 0.034 * g}, {1, 0.030 * g, 0.032 * g, 0.032 * g}};
      a.joint = JI(nm("ankle").c_str());
      parts.push_back(a);
      // foot: sole at y = 0 from heel to toe, e2 up
      Part f;
      const Vector3d heelF(heel.x(), 0, heel.z()), toeF(toe.x(), 0, toe.z());
      setFrame(&f, heelF, toeF, Vector3d::UnitY());
      auto k = [&](double t, double w, double up, double down) {
        return Knot{t, w * g, up * g, down * g, 0, down * g};
      };
      f.knots = {k(0.10, 0.030, 0.040, 0.026), k(0.35, 0.034, 0.046, 0.025),
                 k(0.72, 0.046, 0.024, 0.016), k(0.93, 0.037, 0.013, 0.012)};
      f.capScale = 1.0;
      f.power = 2.2;
      f.joint = a.joint;
      f.blend = 0.015 * sc;
      parts.push_back(f);
    }
  }
  // ---- clothing volumes
  const int pelvis = JI("sacroiliac");
  if (cl.lower == LowerGarment::kSkirt) {
    Part p;
    const double yTop = hipY + 0.24 * span, yHem = std::clamp(cl.skirtHem, 0.2, 0.9) * hipY;
    setFrame(&p, Vector3d(0, yTop, 0), Vector3d(0, yHem, 0), Vector3d::UnitZ());
    const double legOut = (hipL.x() - hipR.x()) * 0.5 + 0.085 * sc * sh.thighGirth;
    auto k = [&](double t, double hw, double df, double db) { return Knot{t, hw, df, db}; };
    const double fl = cl.skirtFlare;
    p.knots = {k(0.0, 0.142 * sc * sh.torsoGirth + cloth, 0.098 * sc + sh.belly * 0.6, 0.090 * sc),
               k(0.35, std::max(0.175 * sc * hipRatio * sh.hipGirth, legOut) + 0.012,
                 0.105 * sc + sh.belly * 0.3, 0.125 * sc + sh.buttocks),
               k(1.0, legOut + 0.02 + fl, 0.115 * sc + fl * 0.8, 0.125 * sc + fl * 0.8)};
    p.capScale = 0.12;
    p.power = 2.0;
    p.blend = 0.01;
    p.rule = LabelRule::kSkirt;
    p.jointHigh = pelvis;
    p.skirtL = JI("l_hip");
    p.skirtR = JI("r_hip");
    p.skirtSplitY = hipY - 0.05 * sc;
    parts.push_back(p);
  }
  if (cl.longCoat) {
    Part p;
    const double yTop = hipY + 0.93 * span, yHem = std::clamp(cl.coatHem, 0.3, 0.95) * hipY;
    setFrame(&p, Vector3d(0, yTop, 0), Vector3d(0, yHem, 0), Vector3d::UnitZ());
    const double legOut = (hipL.x() - hipR.x()) * 0.5 + 0.085 * sc * sh.thighGirth;
    const double c = 0.016;
    const double t1 = (yTop - (hipY + 0.68 * span)) / (yTop - yHem);  // chest
    const double t2 = (yTop - (hipY + 0.32 * span)) / (yTop - yHem);  // waist
    const double t3 = (yTop - (hipY - 0.06 * span)) / (yTop - yHem);  // hips
    auto k = [&](double t, double hw, double df, double db) {
      return Knot{t, hw + c, df + c, db + c};
    };
    p.knots = {k(0.0, 0.165 * sc * shRatio * sh.chestGirth, 0.08 * sc, 0.082 * sc),
               k(t1, 0.160 * sc * shRatio * sh.chestGirth, 0.112 * sc * sh.chestGirth, 0.094 * sc),
               k(t2, 0.140 * sc * sh.torsoGirth + 0.01, 0.098 * sc + sh.belly, 0.088 * sc),
               k(t3, std::max(0.168 * sc * hipRatio * sh.hipGirth, legOut) + 0.008,
                 0.09 * sc + sh.belly * 0.5, 0.115 * sc + sh.buttocks),
               k(1.0, legOut + 0.035, 0.10 * sc, 0.12 * sc)};
    p.capScale = 0.12;
    p.power = 2.3;
    p.blend = 0.01;
    p.rule = LabelRule::kSkirt;
    p.jointHigh = pelvis;
    p.skirtL = JI("l_hip");
    p.skirtR = JI("r_hip");
    p.skirtSplitY = hipY - 0.05 * sc;
    parts.push_back(p);
    // upper coat labels: above the waist the coat belongs to the trunk
    (void)kneeY;
  }
  for (auto& p : parts) p.finishBounds();
  return parts;
}

}  // namespace

Eigen::Vector2d FrontBackAtlas::uv(const Eigen::Vector3d& p, bool front) const {
  const double fx = std::clamp((p.x() - xmin) / (xmax - xmin), 0.0, 1.0);
  const double fy = std::clamp((ymax - p.y()) / (ymax - ymin), 0.0, 1.0);
  const double u = front ? 0.005 + 0.49 * fx : 0.505 + 0.49 * (1.0 - fx);
  return {u, 0.005 + 0.99 * fy};
}

ImplicitBody::ImplicitBody(const Skeleton& skeleton, const BodyShape& shape,
                           const ClothingGeometry& clothing, double blend_m) {
  auto impl = std::make_shared<Impl>();
  impl->parts = makeParts(skeleton, shape, clothing);
  impl->blend = blend_m;
  impl->cutoff = 0.08;
  lo_ = impl->parts[0].lo;
  hi_ = impl->parts[0].hi;
  for (const auto& p : impl->parts) {
    lo_ = lo_.cwiseMin(p.lo);
    hi_ = hi_.cwiseMax(p.hi);
  }
  impl_ = impl;
}

int ImplicitBody::numParts() const {
  return static_cast<int>(impl_->parts.size());
}

double ImplicitBody::value(const Eigen::Vector3d& p) const {
  const double c = impl_->cutoff;
  double f = c;
  for (const Part& part : impl_->parts) {
    if ((p.array() < part.lo.array() - c).any() || (p.array() > part.hi.array() + c).any())
      continue;
    const double v = part.value(p);
    f = smin(f, v, part.blend >= 0 ? part.blend : impl_->blend);
  }
  return f;
}

void ImplicitBody::partValues(const Eigen::Vector3d& p, std::vector<double>* values) const {
  values->resize(impl_->parts.size());
  for (size_t i = 0; i < impl_->parts.size(); ++i) (*values)[i] = impl_->parts[i].value(p);
}

int ImplicitBody::partJoint(int i, const Eigen::Vector3d& p) const {
  return impl_->parts.at(static_cast<size_t>(i)).label(p);
}

void ImplicitBody::partJointShares(int i, const Eigen::Vector3d& p,
                                   std::vector<std::pair<int, double>>* out) const {
  impl_->parts.at(static_cast<size_t>(i)).shares(p, out);
}

namespace {

// Marching tetrahedra over a regular grid (Freudenthal split: 6 tetrahedra around the main
// diagonal of every cube, consistent across faces), vertices shared through grid edges.
TriMesh polygonize(const ImplicitBody& body, double h) {
  const Vector3d lo = body.boundsMin().array() - 2 * h, hi = body.boundsMax().array() + 2 * h;
  const int nx = static_cast<int>(std::ceil((hi.x() - lo.x()) / h)) + 1;
  const int ny = static_cast<int>(std::ceil((hi.y() - lo.y()) / h)) + 1;
  const int nz = static_cast<int>(std::ceil((hi.z() - lo.z()) / h)) + 1;
  auto idx = [&](int i, int j, int k) { return (static_cast<int64_t>(k) * ny + j) * nx + i; };
  auto pos = [&](int64_t g) {
    const int64_t i = g % nx, j = (g / nx) % ny, k = g / (static_cast<int64_t>(nx) * ny);
    return Vector3d(lo.x() + static_cast<double>(i) * h, lo.y() + static_cast<double>(j) * h,
                    lo.z() + static_cast<double>(k) * h);
  };
  std::vector<float> f(static_cast<size_t>(nx) * ny * nz);
  // Coarse pass every 4th point: fine points whose coarse cell is far from the surface on all
  // corners take the coarse sign without evaluating the field.
  const int S = 4;
  const int cx = (nx - 1) / S + 2, cy = (ny - 1) / S + 2, cz = (nz - 1) / S + 2;
  std::vector<float> coarse(static_cast<size_t>(cx) * cy * cz);
  auto cidx = [&](int i, int j, int k) { return (static_cast<size_t>(k) * cy + j) * cx + i; };
  for (int k = 0; k < cz; ++k)
    for (int j = 0; j < cy; ++j)
      for (int i = 0; i < cx; ++i)
        coarse[cidx(i, j, k)] = static_cast<float>(
            body.value(Vector3d(lo.x() + i * S * h, lo.y() + j * S * h, lo.z() + k * S * h)));
  const float farAway = static_cast<float>(2.2 * S * h);
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const int ci = i / S, cj = j / S, ck = k / S;
        bool allOut = true, allIn = true;
        for (int c = 0; c < 8; ++c) {
          const float v = coarse[cidx(ci + (c & 1), cj + ((c >> 1) & 1), ck + ((c >> 2) & 1))];
          allOut = allOut && v > farAway;
          allIn = allIn && v < -farAway;
        }
        double v;
        if (allOut)
          v = farAway;
        else if (allIn)
          v = -farAway;
        else
          v = body.value(pos(idx(i, j, k)));
        if (i == 0 || j == 0 || k == 0 || i == nx - 1 || j == ny - 1 || k == nz - 1)
          v = std::max(v, h);
        if (v == 0.0) v = 1e-9;
        f[static_cast<size_t>(idx(i, j, k))] = static_cast<float>(v);
      }

  TriMesh mesh;
  std::unordered_map<uint64_t, int> edgeVertex;
  const uint64_t N = static_cast<uint64_t>(f.size());
  auto vertexOn = [&](int64_t a, int64_t b) {
    if (a > b) std::swap(a, b);
    const uint64_t key = static_cast<uint64_t>(a) * N + static_cast<uint64_t>(b);
    auto it = edgeVertex.find(key);
    if (it != edgeVertex.end()) return it->second;
    const double fa = f[static_cast<size_t>(a)], fb = f[static_cast<size_t>(b)];
    const double t = std::clamp(fa / (fa - fb), 0.02, 0.98);
    const Vector3d pa = pos(a), pb = pos(b);
    mesh.positions.push_back(pa + t * (pb - pa));
    const int id = mesh.numVertices() - 1;
    edgeVertex.emplace(key, id);
    return id;
  };
  auto emit = [&](int v0, int v1, int v2, const Vector3d& outDir) {
    const Vector3d& p0 = mesh.positions[static_cast<size_t>(v0)];
    const Vector3d n = (mesh.positions[static_cast<size_t>(v1)] - p0)
                           .cross(mesh.positions[static_cast<size_t>(v2)] - p0);
    if (n.dot(outDir) >= 0)
      mesh.triangles.emplace_back(v0, v1, v2);
    else
      mesh.triangles.emplace_back(v0, v2, v1);
  };
  static const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (int k = 0; k + 1 < nz; ++k)
    for (int j = 0; j + 1 < ny; ++j)
      for (int i = 0; i + 1 < nx; ++i) {
        int64_t g[8];
        int neg = 0;
        for (int c = 0; c < 8; ++c) {
          g[c] = idx(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
          if (f[static_cast<size_t>(g[c])] < 0) ++neg;
        }
        if (neg == 0 || neg == 8) continue;
        for (const auto& pm : perms) {
          const int c1 = 1 << pm[0], c2 = c1 | (1 << pm[1]);
          const int64_t tv[4] = {g[0], g[c1], g[c2], g[7]};
          int in[4], out[4], ni = 0, no = 0;
          for (int q = 0; q < 4; ++q) {
            if (f[static_cast<size_t>(tv[q])] < 0)
              in[ni++] = q;
            else
              out[no++] = q;
          }
          if (ni == 0 || ni == 4) continue;
          Vector3d ci = Vector3d::Zero(), co = Vector3d::Zero();
          for (int q = 0; q < ni; ++q) ci += pos(tv[in[q]]) / ni;
          for (int q = 0; q < no; ++q) co += pos(tv[out[q]]) / no;
          const Vector3d dir = co - ci;
          if (ni == 1 || ni == 3) {
            const int lone = ni == 1 ? in[0] : out[0];
            const int* others = ni == 1 ? out : in;
            emit(vertexOn(tv[lone], tv[others[0]]), vertexOn(tv[lone], tv[others[1]]),
                 vertexOn(tv[lone], tv[others[2]]), dir);
          } else {
            const int a = vertexOn(tv[in[0]], tv[out[0]]), b = vertexOn(tv[in[0]], tv[out[1]]);
            const int c = vertexOn(tv[in[1]], tv[out[1]]), d = vertexOn(tv[in[1]], tv[out[0]]);
            emit(a, b, c, dir);
            emit(a, c, d, dir);
          }
        }
      }
  return mesh;
}

// Shortest-edge-first midpoint edge collapses in passes of independent collapses, keeping the
// surface a closed manifold (link condition, valence >= 4 around the collapsed edge, no face
// turning by more than ~70 degrees) until at most `target` triangles remain.
void decimate(TriMesh* mesh, int target) {
  std::vector<Eigen::Vector3i>& F = mesh->triangles;
  std::vector<Vector3d>& P = mesh->positions;
  std::vector<char> faceAlive(F.size(), 1);
  std::vector<std::vector<int>> VF(P.size());
  for (size_t f = 0; f < F.size(); ++f)
    for (int k = 0; k < 3; ++k) VF[static_cast<size_t>(F[f][k])].push_back(static_cast<int>(f));
  int alive = static_cast<int>(F.size());
  auto neighbours = [&](int v, std::vector<int>* out) {
    out->clear();
    for (int f : VF[static_cast<size_t>(v)])
      for (int k = 0; k < 3; ++k)
        if (F[static_cast<size_t>(f)][k] != v) out->push_back(F[static_cast<size_t>(f)][k]);
    std::sort(out->begin(), out->end());
    out->erase(std::unique(out->begin(), out->end()), out->end());
  };
  auto has = [](const Eigen::Vector3i& t, int v) { return t[0] == v || t[1] == v || t[2] == v; };
  std::vector<int> na, nb, nc, common;
  for (int pass = 0; pass < 40 && alive > target; ++pass) {
    struct E {
      double len;
      int a, b;
    };
    std::vector<E> edges;
    for (size_t f = 0; f < F.size(); ++f) {
      if (!faceAlive[f]) continue;
      for (int k = 0; k < 3; ++k) {
        const int a = F[f][k], b = F[f][(k + 1) % 3];
        if (a < b)
          edges.push_back({(P[static_cast<size_t>(a)] - P[static_cast<size_t>(b)]).norm(), a, b});
      }
    }
    std::sort(edges.begin(), edges.end(), [](const E& x, const E& y) {
      return x.len != y.len ? x.len < y.len : (x.a != y.a ? x.a < y.a : x.b < y.b);
    });
    std::vector<char> touched(P.size(), 0);
    int collapsed = 0;
    for (const E& e : edges) {
      if (alive <= target) break;
      const int a = e.a, b = e.b;
      if (touched[static_cast<size_t>(a)] || touched[static_cast<size_t>(b)]) continue;
      neighbours(a, &na);
      neighbours(b, &nb);
      common.clear();
      std::set_intersection(na.begin(), na.end(), nb.begin(), nb.end(), std::back_inserter(common));
      if (common.size() != 2) continue;
      int shared = 0;
      for (int f : VF[static_cast<size_t>(a)])
        if (has(F[static_cast<size_t>(f)], b)) ++shared;
      if (shared != 2) continue;
      bool ok = true;
      for (int c : common) {
        neighbours(c, &nc);
        if (nc.size() <= 3) ok = false;
      }
      if (!ok || na.size() + nb.size() < 10) continue;
      const Vector3d m = 0.5 * (P[static_cast<size_t>(a)] + P[static_cast<size_t>(b)]);
      for (int v : {a, b}) {
        for (int f : VF[static_cast<size_t>(v)]) {
          const Eigen::Vector3i& t = F[static_cast<size_t>(f)];
          if (has(t, a) && has(t, b)) continue;
          Vector3d q[3], r[3];
          for (int k = 0; k < 3; ++k) {
            q[k] = P[static_cast<size_t>(t[k])];
            r[k] = (t[k] == a || t[k] == b) ? m : q[k];
          }
          const Vector3d n0 = (q[1] - q[0]).cross(q[2] - q[0]),
                         n1 = (r[1] - r[0]).cross(r[2] - r[0]);
          if (n1.norm() < 1e-14 || n0.normalized().dot(n1.normalized()) < 0.35) ok = false;
        }
        if (!ok) break;
      }
      if (!ok) continue;
      // collapse b into a
      P[static_cast<size_t>(a)] = m;
      for (int f : VF[static_cast<size_t>(b)]) {
        Eigen::Vector3i& t = F[static_cast<size_t>(f)];
        if (has(t, a)) {
          faceAlive[static_cast<size_t>(f)] = 0;
          --alive;
          for (int k = 0; k < 3; ++k) {
            if (t[k] == b) continue;
            auto& l = VF[static_cast<size_t>(t[k])];
            l.erase(std::remove(l.begin(), l.end(), f), l.end());
          }
        } else {
          for (int k = 0; k < 3; ++k)
            if (t[k] == b) t[k] = a;
          VF[static_cast<size_t>(a)].push_back(f);
        }
      }
      VF[static_cast<size_t>(b)].clear();
      touched[static_cast<size_t>(a)] = touched[static_cast<size_t>(b)] = 1;
      ++collapsed;
    }
    if (collapsed == 0) break;
  }
  // compact
  std::vector<int> remap(P.size(), -1);
  TriMesh out;
  for (size_t f = 0; f < F.size(); ++f) {
    if (!faceAlive[f]) continue;
    Eigen::Vector3i t;
    for (int k = 0; k < 3; ++k) {
      int& r = remap[static_cast<size_t>(F[f][k])];
      if (r < 0) {
        r = out.numVertices();
        out.positions.push_back(P[static_cast<size_t>(F[f][k])]);
      }
      t[k] = r;
    }
    out.triangles.push_back(t);
  }
  *mesh = std::move(out);
}

// Moves vertices onto the zero set of the field (Newton steps along its numerical gradient,
// each limited to `maxStep`).
void projectToSurface(TriMesh* mesh, const ImplicitBody& body, int iterations, double maxStep) {
  const double e = 1e-4;
  for (auto& p : mesh->positions)
    for (int it = 0; it < iterations; ++it) {
      const double f = body.value(p);
      const Vector3d g(
          (body.value(p + Vector3d(e, 0, 0)) - body.value(p - Vector3d(e, 0, 0))) / (2 * e),
          (body.value(p + Vector3d(0, e, 0)) - body.value(p - Vector3d(0, e, 0))) / (2 * e),
          (body.value(p + Vector3d(0, 0, e)) - body.value(p - Vector3d(0, 0, e))) / (2 * e));
      const double g2 = g.squaredNorm();
      if (g2 < 1e-8) break;
      Vector3d step = -f * g / g2;
      if (step.norm() > maxStep) step *= maxStep / step.norm();
      p += step;
    }
}

void taubinSmooth(TriMesh* mesh, int iterations) {
  const size_t n = mesh->positions.size();
  std::vector<std::vector<int>> nb(n);
  for (const auto& t : mesh->triangles)
    for (int k = 0; k < 3; ++k) {
      nb[static_cast<size_t>(t[k])].push_back(t[(k + 1) % 3]);
      nb[static_cast<size_t>(t[k])].push_back(t[(k + 2) % 3]);
    }
  for (auto& v : nb) {
    std::sort(v.begin(), v.end());
    v.erase(std::unique(v.begin(), v.end()), v.end());
  }
  std::vector<Vector3d> tmp(n);
  auto pass = [&](double lambda) {
    for (size_t i = 0; i < n; ++i) {
      Vector3d c = Vector3d::Zero();
      for (int j : nb[i]) c += mesh->positions[static_cast<size_t>(j)];
      c /= static_cast<double>(std::max<size_t>(nb[i].size(), 1));
      tmp[i] = mesh->positions[i] + lambda * (c - mesh->positions[i]);
    }
    mesh->positions.swap(tmp);
  };
  for (int it = 0; it < iterations; ++it) {
    pass(0.5);
    pass(-0.53);
  }
}

}  // namespace

BodyModel buildBodyModel(const Skeleton& skeleton, const BodyShape& shape,
                         const ClothingGeometry& clothing, const BodyMeshOptions& options) {
  BodyModel model;
  model.skeleton = skeleton;
  const ImplicitBody body(skeleton, shape, clothing, options.blend_m);
  TriMesh mesh = polygonize(body, options.voxel_m);
  decimate(&mesh, options.targetTriangles);
  taubinSmooth(&mesh, options.smoothIterations);
  if (options.projectIterations > 0)
    projectToSurface(&mesh, body, options.projectIterations, 0.5 * options.voxel_m);
  computeNormals(&mesh);

  // Labels and skin weights from the part fields.
  const size_t n = mesh.positions.size();
  mesh.segment.resize(n);
  mesh.skin.resize(n);
  std::vector<double> values;
  std::vector<std::pair<int, double>> shares;
  const int nj = skeleton.size();
  std::vector<std::vector<int>> allowedBy(static_cast<size_t>(nj));
  for (int j = 0; j < nj; ++j) {
    auto& a = allowedBy[static_cast<size_t>(j)];
    a.push_back(j);
    if (skeleton.joint(j).parent > 0) a.push_back(skeleton.joint(j).parent);
    for (int c : skeleton.children(j)) a.push_back(c);
  }
  const double sigma = options.skinSigma_m;
  std::vector<double> acc(static_cast<size_t>(nj));
  for (size_t v = 0; v < n; ++v) {
    const Vector3d& p = mesh.positions[v];
    body.partValues(p, &values);
    const size_t best =
        static_cast<size_t>(std::min_element(values.begin(), values.end()) - values.begin());
    const int label = body.partJoint(static_cast<int>(best), p);
    mesh.segment[v] = label;
    std::fill(acc.begin(), acc.end(), 0.0);
    body.partJointShares(static_cast<int>(best), p, &shares);
    std::vector<int> allowed = allowedBy[static_cast<size_t>(label)];
    for (const auto& s : shares) allowed.push_back(s.first);
    for (size_t i = 0; i < values.size(); ++i) {
      const double dv = values[i] - values[best];
      if (dv > 5 * sigma) continue;
      const double a = std::exp(-dv / sigma);
      body.partJointShares(static_cast<int>(i), p, &shares);
      for (const auto& s : shares)
        if (std::find(allowed.begin(), allowed.end(), s.first) != allowed.end())
          acc[static_cast<size_t>(s.first)] += a * s.second;
    }
    std::vector<std::pair<double, int>> ranked;
    for (int j = 0; j < nj; ++j)
      if (acc[static_cast<size_t>(j)] > 1e-4) ranked.push_back({acc[static_cast<size_t>(j)], j});
    std::sort(ranked.begin(), ranked.end(), [](const auto& x, const auto& y) {
      return x.first != y.first ? x.first > y.first : x.second < y.second;
    });
    if (ranked.empty()) ranked.push_back({1.0, label});
    if (ranked.size() > 4) ranked.resize(4);
    double sum = 0;
    for (const auto& r : ranked) sum += r.first;
    SkinInfluence inf;
    float fsum = 0;
    for (size_t k = 0; k < ranked.size(); ++k) {
      inf.joint[k] = ranked[k].second;
      inf.weight[k] = static_cast<float>(ranked[k].first / sum);
      fsum += inf.weight[k];
    }
    inf.weight[0] += 1.0f - fsum;  // exact float sum
    mesh.skin[v] = inf;
  }

  // Front/back atlas.
  const Aabb box = boundingBox(mesh);
  const double m = 0.01;
  model.atlas = FrontBackAtlas{box.min.x() - m, box.max.x() + m, box.min.y() - m, box.max.y() + m};
  mesh.uvs.resize(n);
  for (size_t v = 0; v < n; ++v)
    mesh.uvs[v] = model.atlas.uv(mesh.positions[v], mesh.normals[v].z() >= 0);
  mesh.cornerUvs.resize(mesh.triangles.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tr = mesh.triangles[t];
    const Vector3d& a = mesh.positions[static_cast<size_t>(tr[0])];
    const Vector3d fn = (mesh.positions[static_cast<size_t>(tr[1])] - a)
                            .cross(mesh.positions[static_cast<size_t>(tr[2])] - a);
    for (int k = 0; k < 3; ++k)
      mesh.cornerUvs[t][static_cast<size_t>(k)] =
          model.atlas.uv(mesh.positions[static_cast<size_t>(tr[k])], fn.z() >= 0);
  }
  model.mesh = std::move(mesh);
  return model;
}

const BodyModel& genericModel() {
  static const BodyModel model = buildBodyModel(Skeleton::capture(1.75));
  return model;
}

}  // namespace modelcap
