#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "modelcap/camera/rigs.hpp"
#include "modelcap/render/render.hpp"
#include "modelcap/render/shapes.hpp"

namespace modelcap {
namespace {

namespace fs = std::filesystem;

std::string outDir() {
  const fs::path dir = fs::path(MODELCAP_BIN_DIR).parent_path() / "tests" / "render_png";
  fs::create_directories(dir);
  return dir.string();
}

Camera frontCamera(int w = 640, int h = 480) {
  RigOptions o;
  o.width = w;
  o.height = h;
  return orthogonal4(o)[0];
}

bool sameBytes(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int y = 0; y < a.rows; ++y) {
    if (std::memcmp(a.ptr(y), b.ptr(y), a.cols * a.elemSize()) != 0) return false;
  }
  return true;
}

// A quad (two triangles) with UVs 0..1, counter-clockwise seen from +normal.
RenderMesh makeQuad(const Eigen::Vector3f& o, const Eigen::Vector3f& ex, const Eigen::Vector3f& ey,
                    float uvScale) {
  RenderMesh m;
  m.positions = {o, o + ex, o + ex + ey, o + ey};
  m.uvs = {{0, uvScale}, {uvScale, uvScale}, {uvScale, 0}, {0, 0}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

TEST(Render, CubeLandsWhereProjectionSays) {
  const Camera cam = frontCamera();
  RenderMesh box = makeBox({-0.3f, 0.6f, -0.3f}, {0.4f, 1.3f, 0.2f});
  auto out = renderView(box, cam);
  ASSERT_TRUE(out.isOk()) << out.status().toString();
  // Expected silhouette: the convex hull of the projected corners.
  std::vector<cv::Point2f> pts;
  for (const auto& p : box.positions) {
    const auto pr = cam.project(p.cast<double>());
    pts.emplace_back(static_cast<float>(pr.pixel.x()), static_cast<float>(pr.pixel.y()));
  }
  std::vector<cv::Point2f> hull;
  cv::convexHull(pts, hull);
  int mismatches = 0, inside = 0;
  double sx = 0, sy = 0, n = 0;
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      const double d = cv::pointPolygonTest(hull, cv::Point2f(float(x), float(y)), true);
      const bool m = out->mask.at<uint8_t>(y, x) == 255;
      if (m) {
        sx += x;
        sy += y;
        n += 1;
      }
      if (d > 0) ++inside;
      if (std::abs(d) > 1e-3 && m != (d > 0)) ++mismatches;
    }
  }
  EXPECT_EQ(mismatches, 0);
  EXPECT_GT(inside, 1000);
  const cv::Moments mo = cv::moments(hull);
  EXPECT_NEAR(sx / n, mo.m10 / mo.m00, 0.1);
  EXPECT_NEAR(sy / n, mo.m01 / mo.m00, 0.1);
  // Background is exactly the blue screen, depth 0, label 0 there.
  EXPECT_EQ(out->colour.at<cv::Vec3b>(0, 0), RenderOptions{}.background);
  EXPECT_EQ(out->depth.at<float>(0, 0), 0.0f);
  EXPECT_EQ(out->labels.at<uint8_t>(0, 0), 0);
}

TEST(Render, SphereSilhouetteHasNoCracksAndMatchesProjection) {
  const Camera cam = frontCamera();
  const Eigen::Vector3f c(0.2f, 1.0f, 0.3f);
  const float radius = 0.5f;
  RenderMesh s = makeUvSphere(c, radius, 60, 80);
  auto out = renderView(s, cam);
  ASSERT_TRUE(out.isOk());
  cv::Mat filled = out->mask.clone();
  cv::floodFill(filled, cv::Point(0, 0), 128);
  EXPECT_EQ(cv::countNonZero(filled == 0), 0) << "holes inside the sphere's mask";
  const cv::Moments mo = cv::moments(out->mask, true);
  const auto pc = cam.project(c.cast<double>());
  // The projected sphere is an ellipse whose centre is slightly off the projected centre;
  // for this geometry the offset is under 1 px.
  EXPECT_NEAR(mo.m10 / mo.m00, pc.pixel.x(), 1.0);
  EXPECT_NEAR(mo.m01 / mo.m00, pc.pixel.y(), 1.0);
}

TEST(Render, DepthIsTheCameraZOfTheSurface) {
  const Camera cam = frontCamera();
  // An oblique plane through (0, 1, 0) with normal n.
  const Eigen::Vector3f n = Eigen::Vector3f(0.5f, 0.2f, 1.0f).normalized();
  const Eigen::Vector3f ex = Eigen::Vector3f::UnitY().cross(n).normalized();
  const Eigen::Vector3f ey = n.cross(ex);
  RenderMesh q =
      makeQuad(Eigen::Vector3f(0, 1, 0) - 0.8f * ex - 0.8f * ey, 1.6f * ex, 1.6f * ey, 1);
  auto out = renderView(q, cam);
  ASSERT_TRUE(out.isOk());
  int checked = 0;
  double worst = 0;
  for (int y = 0; y < cam.height; y += 7) {
    for (int x = 0; x < cam.width; x += 7) {
      const float d = out->depth.at<float>(y, x);
      if (d == 0) continue;
      const auto ray = cam.ray({x, y});
      const double s = (Eigen::Vector3d(0, 1, 0) - ray.origin).dot(n.cast<double>()) /
                       ray.direction.dot(n.cast<double>());
      const double z = cam.toCamera(ray.origin + s * ray.direction).z();
      worst = std::max(worst, std::abs(d - z) / z);
      ++checked;
    }
  }
  EXPECT_GT(checked, 200);
  EXPECT_LT(worst, 2e-5);
}

TEST(Render, PerspectiveCorrectTexture) {
  const Camera cam = frontCamera();
  // A checkerboard floor-like plane receding from the camera: strongly oblique.
  const Eigen::Vector3f o(-1.0f, 0.3f, 1.5f);
  const Eigen::Vector3f ex(2.0f, 0.0f, 0.0f), ey(0.0f, 0.9f, -4.0f);
  const int cells = 8;
  RenderMesh q = makeQuad(o, ex, ey, 1.0f);
  q.textures = {makeChecker(cells, 16, {255, 255, 255}, {0, 0, 0})};
  RenderOptions opts;
  opts.ambient = 1.0f;
  opts.diffuse = 0.0f;
  auto out = renderView(q, cam, opts);
  ASSERT_TRUE(out.isOk());
  const Eigen::Vector3d nrm = ex.cross(ey).normalized().cast<double>();
  int checked = 0, wrong = 0;
  for (int y = 0; y < cam.height; y += 3) {
    for (int x = 0; x < cam.width; x += 3) {
      if (out->mask.at<uint8_t>(y, x) == 0) continue;
      const auto ray = cam.ray({x, y});
      const double s = (o.cast<double>() - ray.origin).dot(nrm) / ray.direction.dot(nrm);
      const Eigen::Vector3d p = ray.origin + s * ray.direction - o.cast<double>();
      const double a = p.dot(ex.cast<double>()) / ex.squaredNorm();  // 0..1 along ex = u
      const double b = p.dot(ey.cast<double>()) / ey.squaredNorm();  // 0..1 along ey = 1 - v
      const double u = a * cells, v = (1.0 - b) * cells;
      const double fu = u - std::floor(u), fv = v - std::floor(v);
      if (fu < 0.1 || fu > 0.9 || fv < 0.1 || fv > 0.9) continue;  // near a cell border
      const bool white =
          (static_cast<int>(std::floor(u)) + static_cast<int>(std::floor(v))) % 2 == 0;
      const cv::Vec3b c = out->colour.at<cv::Vec3b>(y, x);
      ++checked;
      if (c != (white ? cv::Vec3b(255, 255, 255) : cv::Vec3b(0, 0, 0))) ++wrong;
    }
  }
  EXPECT_GT(checked, 500);
  EXPECT_EQ(wrong, 0);
  cv::imwrite(outDir() + "/checker_oblique.png", out->colour);
}

// The face of the box a ray hits first, 1..6 in makeBox's order (+X -X +Y -Y +Z -Z), or 0.
int rayBoxFace(const Camera::Ray& r, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
               double* margin) {
  double tNear = -1e30, tFar = 1e30;
  int face = 0;
  double second = -1e30;
  for (int a = 0; a < 3; ++a) {
    const double t1 = (lo[a] - r.origin[a]) / r.direction[a];
    const double t2 = (hi[a] - r.origin[a]) / r.direction[a];
    const double tn = std::min(t1, t2), tf = std::max(t1, t2);
    if (tn > tNear) {
      second = tNear;
      tNear = tn;
      face = 2 * a + (t1 > t2 ? 0 : 1) + 1;
    } else {
      second = std::max(second, tn);
    }
    tFar = std::min(tFar, tf);
  }
  *margin = std::min(tFar - tNear, tNear - second);
  return tNear <= tFar ? face : 0;
}

TEST(Render, LabelImageMatchesTheFacesHit) {
  Camera cam = Camera::lookAt("oblique", 640, 480, 600, {1.8, 2.2, 2.6}, {0, 0.9, 0});
  const Eigen::Vector3d lo(-0.4, 0.5, -0.3), hi(0.3, 1.3, 0.5);
  RenderMesh box = makeBox(lo.cast<float>(), hi.cast<float>());
  auto out = renderView(box, cam);
  ASSERT_TRUE(out.isOk());
  int checked = 0, wrong = 0;
  std::set<int> seen;
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      double margin = 0;
      const int face = rayBoxFace(cam.ray({x, y}), lo, hi, &margin);
      if (std::abs(margin) < 1e-3) continue;  // within ~1 mm of an edge
      ++checked;
      if (out->labels.at<uint8_t>(y, x) != face) ++wrong;
      if ((out->mask.at<uint8_t>(y, x) == 255) != (face != 0)) ++wrong;
      seen.insert(face);
    }
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(seen.size(), 4u);  // background and three visible faces
  cv::Mat vis;
  out->labels.convertTo(vis, CV_8U, 40);
  cv::applyColorMap(vis, vis, cv::COLORMAP_JET);
  cv::imwrite(outDir() + "/box_labels.png", vis);
}

TEST(Render, GeometryOnlyGivesTheSameMaskLabelsAndDepth) {
  Camera cam = Camera::lookAt("oblique", 640, 480, 600, {1.8, 2.2, 2.6}, {0, 0.9, 0});
  cam.dist = Eigen::VectorXd(5);
  cam.dist << -0.2, 0.05, 0.001, -0.001, 0.0;  // through the distortion canvas too
  for (bool distorted : {false, true}) {
    Camera c = cam;
    if (!distorted) c.dist = Eigen::VectorXd::Zero(5);
    RenderMesh s = makeUvSphere({0, 1, 0}, 0.5f, 20, 24);
    s.vertexLabels.assign(s.positions.size(), 0);
    for (size_t i = 0; i < s.positions.size(); ++i)
      s.vertexLabels[i] = s.positions[i].y() > 1.0f ? 3 : 7;
    RenderOptions shaded, geometry;
    shaded.realism = *RealismOptions::preset("studio", 1);
    geometry = shaded;
    geometry.shade = false;
    auto a = renderView(s, c, shaded);
    auto b = renderView(s, c, geometry);
    ASSERT_TRUE(a.isOk() && b.isOk());
    EXPECT_EQ(cv::countNonZero(a->mask != b->mask), 0) << distorted;
    EXPECT_EQ(cv::countNonZero(a->labels != b->labels), 0) << distorted;
    EXPECT_EQ(cv::countNonZero(a->depth != b->depth), 0) << distorted;
    EXPECT_GT(cv::countNonZero(b->mask), 10000);
    // The colour is the background alone.
    cv::Mat bg(b->colour.size(), CV_8UC3, cv::Scalar(190, 80, 30));
    cv::Mat diff;
    cv::absdiff(b->colour, bg, diff);
    EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0) << distorted;
  }
}

TEST(Render, VertexLabelsAndColours) {
  const Camera cam = frontCamera();
  RenderMesh s = makeUvSphere({0, 1, 0}, 0.5f, 20, 24);
  s.triangleLabels.clear();
  for (const auto& p : s.positions) {
    s.vertexLabels.push_back(p.x() > 0 ? 2 : 3);
    s.vertexColours.push_back(p.y() > 1 ? cv::Vec3b(0, 0, 255) : cv::Vec3b(0, 255, 0));
  }
  auto out = renderView(s, cam);
  ASSERT_TRUE(out.isOk());
  const auto right = cam.project({0.3, 1.0, 0.4}), left = cam.project({-0.3, 1.0, 0.4});
  EXPECT_EQ(out->labels.at<uint8_t>(int(right.pixel.y()), int(right.pixel.x())), 2);
  EXPECT_EQ(out->labels.at<uint8_t>(int(left.pixel.y()), int(left.pixel.x())), 3);
  const auto top = cam.project({0.0, 1.35, 0.35}), bottom = cam.project({0.0, 0.65, 0.35});
  const cv::Vec3b ct = out->colour.at<cv::Vec3b>(int(top.pixel.y()), int(top.pixel.x()));
  const cv::Vec3b cb = out->colour.at<cv::Vec3b>(int(bottom.pixel.y()), int(bottom.pixel.x()));
  EXPECT_GT(ct[2], 60);
  EXPECT_EQ(ct[1], 0);
  EXPECT_GT(cb[1], 60);
  EXPECT_EQ(cb[2], 0);
}

RenderMesh studioScene() {
  RenderMesh scene = makeUvSphere({-0.35f, 1.25f, 0.0f}, 0.35f, 40, 60);
  scene.textures = {makeChecker(8, 32, {40, 200, 240}, {30, 30, 160})};
  RenderMesh box = makeBox({0.05f, 0.0f, -0.3f}, {0.65f, 0.8f, 0.3f});
  box.vertexColours.assign(box.positions.size(), cv::Vec3b(90, 160, 90));
  box.triangleTexture.assign(box.triangles.size(), -1);
  appendMesh(scene, box);
  return scene;
}

TEST(Render, DeterministicBytesAlsoWithRealism) {
  const RenderMesh scene = studioScene();
  for (const std::string preset : {"clean", "studio", "harsh"}) {
    RenderOptions opts;
    opts.realism = *RealismOptions::preset(preset, 7);
    for (const Camera& cam : orthogonal4()) {
      Renderer r1, r2;
      RenderOutput a, b, c;
      ASSERT_TRUE(r1.render(scene, cam, opts, &a).isOk());
      ASSERT_TRUE(r2.render(scene, cam, opts, &b).isOk());
      ASSERT_TRUE(r1.render(scene, cam, opts, &c).isOk());  // reused buffers
      for (const RenderOutput* o : {&b, &c}) {
        EXPECT_TRUE(sameBytes(a.colour, o->colour)) << preset << " " << cam.name;
        EXPECT_TRUE(sameBytes(a.mask, o->mask));
        EXPECT_TRUE(sameBytes(a.labels, o->labels));
        EXPECT_TRUE(sameBytes(a.depth, o->depth));
      }
    }
  }
}

TEST(Render, RealismKeepsTheTruthAndWritesPictures) {
  const RenderMesh scene = studioScene();
  const std::string dir = outDir();
  for (const Camera& cam : orthogonal4()) {
    RenderOptions clean, studio, harsh;
    studio.realism = RealismOptions::studio(3);
    harsh.realism = RealismOptions::harsh(3);
    auto a = renderView(scene, cam, clean);
    auto b = renderView(scene, cam, studio);
    auto c = renderView(scene, cam, harsh);
    ASSERT_TRUE(a.isOk() && b.isOk() && c.isOk());
    for (const auto* o : {&*b, &*c}) {
      EXPECT_TRUE(sameBytes(a->mask, o->mask));
      EXPECT_TRUE(sameBytes(a->labels, o->labels));
      EXPECT_TRUE(sameBytes(a->depth, o->depth));
    }
    EXPECT_FALSE(sameBytes(a->colour, b->colour));
    // Different views get different noise.
    cv::imwrite(dir + "/scene_" + cam.name + "_clean.png", a->colour);
    cv::imwrite(dir + "/scene_" + cam.name + "_studio.png", b->colour);
    cv::imwrite(dir + "/scene_" + cam.name + "_harsh.png", c->colour);
    cv::imwrite(dir + "/scene_" + cam.name + "_mask.png", a->mask);
  }
}

TEST(Render, DistortedCameraFollowsProjection) {
  Camera cam = frontCamera();
  cam.dist.resize(5);
  cam.dist << -0.25, 0.08, 0.0, 0.0, 0.0;
  // Small spheres near the corners, where distortion moves them most.
  for (const Eigen::Vector3f& c :
       {Eigen::Vector3f(1.2f, 1.9f, 0.0f), Eigen::Vector3f(-1.3f, 0.1f, 0.0f),
        Eigen::Vector3f(0.0f, 0.95f, 0.0f)}) {
    RenderMesh s = makeUvSphere(c, 0.06f, 16, 24);
    auto out = renderView(s, cam);
    ASSERT_TRUE(out.isOk());
    const cv::Moments mo = cv::moments(out->mask, true);
    ASSERT_GT(mo.m00, 50);
    const auto pd = cam.project(c.cast<double>()), pi = cam.projectIdeal(c.cast<double>());
    EXPECT_NEAR(mo.m10 / mo.m00, pd.pixel.x(), 0.6);
    EXPECT_NEAR(mo.m01 / mo.m00, pd.pixel.y(), 0.6);
    if (c.x() != 0) {
      EXPECT_GT((pd.pixel - pi.pixel).norm(), 5.0);  // distortion matters here
    }
  }
}

TEST(Render, DistortedStudioViewAndLargeImages) {
  const RenderMesh scene = studioScene();
  RenderMesh floor = makeQuad({-2.5f, 0.0f, 2.0f}, {5.0f, 0.0f, 0.0f}, {0.0f, 0.0f, -4.0f}, 1.0f);
  floor.textures = {makeChecker(10, 16, {200, 200, 200}, {120, 120, 120})};
  RenderMesh all = scene;
  appendMesh(all, floor);
  RigOptions o;
  o.width = 1280;
  o.height = 720;
  o.dist.resize(5);
  o.dist << -0.3, 0.1, 0.0, 0.0, 0.0;
  for (const Camera& cam : ring(3, o)) {
    RenderOptions opts;
    opts.realism = RealismOptions::studio(1);
    auto out = renderView(all, cam, opts);
    ASSERT_TRUE(out.isOk()) << out.status().toString();
    EXPECT_EQ(out->colour.cols, 1280);
    EXPECT_EQ(out->mask.rows, 720);
    EXPECT_GT(cv::countNonZero(out->mask), 10000);
    cv::imwrite(outDir() + "/distorted_" + cam.name + ".png", out->colour);
  }
}

TEST(Render, NearPlaneClipping) {
  const Camera cam = frontCamera();
  // A floor from far behind the camera to far in front: must be clipped, not mangled.
  RenderMesh floor = makeQuad({-500, 0, 30}, {1000, 0, 0}, {0, 0, -1000}, 1);
  RenderOptions opts;
  opts.cullBackFaces = false;
  auto out = renderView(floor, cam, opts);
  ASSERT_TRUE(out.isOk());
  // Below the horizon (the row of the aim height) everything is floor, above nothing.
  const int horizon = static_cast<int>(cam.K(1, 2));
  for (int y = 0; y < cam.height; y += 10) {
    for (int x = 0; x < cam.width; x += 10) {
      const bool m = out->mask.at<uint8_t>(y, x) == 255;
      if (y > horizon + 5) {
        EXPECT_TRUE(m) << x << "," << y;
      }
      if (y < horizon - 2) {
        EXPECT_FALSE(m) << x << "," << y;
      }
      if (m) {
        const auto ray = cam.ray({x, y});
        const double z =
            cam.toCamera(ray.origin - ray.origin.y() / ray.direction.y() * ray.direction).z();
        EXPECT_NEAR(out->depth.at<float>(y, x), z, 2e-5 * z + 1e-5);
      }
    }
  }
  // The camera's own position is inside this box: only the inside (back faces) is seen.
  RenderMesh room = makeBox({-3, -1, -3}, {3, 4, 6});
  auto inside = renderView(room, cam, opts);
  ASSERT_TRUE(inside.isOk());
  EXPECT_EQ(cv::countNonZero(inside->mask), cam.width * cam.height);
}

TEST(Render, SharedEdgesDrawnOnce) {
  // A fan of triangles sharing edges and a centre vertex: rendering each triangle alone and
  // counting coverage, every pixel of the fan is covered exactly once (top-left rule), and
  // the union equals the mask of the whole fan.
  Camera cam;
  cam.name = "ortho";
  cam.width = 64;
  cam.height = 64;
  cam.K << 32, 0, 31.5, 0, 32, 31.5, 0, 0, 1;
  cam.R = Eigen::Vector3d(1, -1, -1).asDiagonal();
  cam.t = Eigen::Vector3d(0, 0, 1);  // plane z = 0 at depth 1
  RenderMesh fan;
  fan.positions.emplace_back(0.1f, -0.05f, 0.0f);
  const int n = 12;
  for (int i = 0; i <= n; ++i) {
    const double a = 2 * M_PI * i / n;
    fan.positions.emplace_back(float(0.1 + 0.6 * std::cos(a)), float(-0.05 + 0.6 * std::sin(a)),
                               0.0f);
  }
  for (int i = 0; i < n; ++i) fan.triangles.emplace_back(0, i + 1, i + 2);
  fan.triangleLabels.assign(n, 1);
  auto out = renderView(fan, cam);
  ASSERT_TRUE(out.isOk());
  // Count coverage per pixel by rendering each triangle alone.
  cv::Mat count = cv::Mat::zeros(64, 64, CV_32S);
  for (int i = 0; i < n; ++i) {
    RenderMesh one = fan;
    one.triangles = {fan.triangles[static_cast<size_t>(i)]};
    one.triangleLabels = {1};
    auto o = renderView(one, cam);
    ASSERT_TRUE(o.isOk());
    cv::Mat m32;
    o->mask.convertTo(m32, CV_32S, 1.0 / 255);
    count += m32;
  }
  double maxCount = 0;
  cv::minMaxLoc(count, nullptr, &maxCount);
  EXPECT_EQ(maxCount, 1.0);
  cv::Mat once = count == 1;
  EXPECT_TRUE(sameBytes(once, out->mask));
}

TEST(Render, RejectsBadInput) {
  const Camera cam = frontCamera();
  RenderMesh m = makeBox({0, 0, 0}, {1, 1, 1});
  m.triangles.emplace_back(0, 1, 99);
  auto out = renderView(m, cam);
  ASSERT_FALSE(out.isOk());
  EXPECT_NE(out.status().message().find("triangles[12]"), std::string::npos);
  RenderOptions bad;
  bad.nearPlane = 0;
  EXPECT_FALSE(renderView(makeBox({0, 0, 0}, {1, 1, 1}), cam, bad).isOk());
  EXPECT_FALSE(RealismOptions::preset("sunny").isOk());
}

}  // namespace
}  // namespace modelcap
