#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <string>

#include "modelcap/camera/calibration_io.hpp"
#include "modelcap/camera/camera.hpp"
#include "modelcap/camera/rigs.hpp"

namespace modelcap {
namespace {

namespace fs = std::filesystem;

std::string tempDir(const std::string& name) {
  const fs::path dir = fs::path(MODELCAP_BIN_DIR).parent_path() / "tests" / "camera_tmp" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

void writeText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

Camera distortedCamera() {
  Camera c = Camera::lookAt("cam", 640, 480, 500.0, {0.3, 1.2, 3.5}, {0.0, 0.9, 0.0});
  c.K(0, 2) = 321.25;
  c.K(1, 1) = 502.5;
  c.dist.resize(5);
  c.dist << -0.21, 0.07, 0.0012, -0.0008, -0.011;
  return c;
}

TEST(Camera, ProjectsKnownPoints) {
  Camera c;
  c.name = "c";
  c.width = 640;
  c.height = 480;
  c.K << 500, 0, 320, 0, 400, 240, 0, 0, 1;
  c.t = Eigen::Vector3d(0, 0, 2);
  auto p = c.project({0.2, -0.1, 0.0});
  EXPECT_TRUE(p.inFront);
  EXPECT_DOUBLE_EQ(p.depth, 2.0);
  EXPECT_NEAR(p.pixel.x(), 320 + 500 * 0.1, 1e-12);
  EXPECT_NEAR(p.pixel.y(), 240 - 400 * 0.05, 1e-12);
  EXPECT_FALSE(c.project({0, 0, -3}).inFront);
  // Same as the paper's P = K [R | t].
  const Eigen::Vector4d xh(0.2, -0.1, 0.0, 1.0);
  const Eigen::Vector3d u = c.projectionMatrix() * xh;
  EXPECT_NEAR(u.x() / u.z(), p.pixel.x(), 1e-12);
  EXPECT_NEAR(u.y() / u.z(), p.pixel.y(), 1e-12);
  EXPECT_TRUE(c.validate().isOk());
}

TEST(Camera, CentreViewDirectionAndRays) {
  const Camera c = distortedCamera();
  EXPECT_NEAR((c.centre() - Eigen::Vector3d(0.3, 1.2, 3.5)).norm(), 0, 1e-12);
  const Eigen::Vector3d expectDir = (Eigen::Vector3d(0, 0.9, 0) - c.centre()).normalized();
  EXPECT_NEAR((c.viewDirection() - expectDir).norm(), 0, 1e-12);
  // A ray through the projection of a point passes through the point.
  const Eigen::Vector3d X(0.4, 1.5, 0.2);
  const auto p = c.project(X);
  const auto r = c.ray(p.pixel);
  const Eigen::Vector3d toX = X - r.origin;
  EXPECT_NEAR((toX.normalized() - r.direction).norm(), 0, 1e-10);
  EXPECT_NEAR(r.direction.norm(), 1.0, 1e-12);
}

TEST(Camera, DistortionRoundTrip) {
  const Camera c = distortedCamera();
  double worst = 0, worstPx = 0;
  for (int y = 0; y < c.height; y += 24) {
    for (int x = 0; x < c.width; x += 32) {
      const Eigen::Vector2d px(x, y);
      bool ok = false;
      const Eigen::Vector2d xn =
          c.undistortNormalized((c.K.inverse() * Eigen::Vector3d(x, y, 1)).head<2>(), &ok);
      EXPECT_TRUE(ok);
      const Eigen::Vector2d back = c.distortNormalized(xn);
      const Eigen::Vector2d xd = (c.K.inverse() * Eigen::Vector3d(x, y, 1)).head<2>();
      worst = std::max(worst, (back - xd).norm());
      worstPx = std::max(worstPx, (c.distortPixel(c.undistortPixel(px)) - px).norm());
    }
  }
  EXPECT_LT(worst, 1e-12);
  EXPECT_LT(worstPx, 1e-9);
  // And the other way round: undistort(distort(x)) = x.
  const Eigen::Vector2d xn(0.31, -0.22);
  EXPECT_LT((c.undistortNormalized(c.distortNormalized(xn)) - xn).norm(), 1e-12);
  // project() = distort(projectIdeal()).
  const Eigen::Vector3d X(-0.5, 0.2, 0.1);
  EXPECT_LT((c.distortPixel(c.projectIdeal(X).pixel) - c.project(X).pixel).norm(), 1e-9);
}

TEST(Camera, RationalAndFourTermDistortion) {
  Camera c = distortedCamera();
  c.dist.resize(8);
  c.dist << 0.1, 0.01, 0.001, 0.002, 0.0, 0.05, 0.002, 0.0;
  const Eigen::Vector2d xn(0.25, 0.18);
  EXPECT_LT((c.undistortNormalized(c.distortNormalized(xn)) - xn).norm(), 1e-12);
  c.dist.resize(4);
  c.dist << -0.1, 0.02, 0.0, 0.0;
  EXPECT_LT((c.undistortNormalized(c.distortNormalized(xn)) - xn).norm(), 1e-12);
  EXPECT_TRUE(c.validate().isOk());
}

TEST(Rigs, Orthogonal4LooksAtThePerson) {
  for (auto [w, h] : {std::pair{320, 240}, {640, 480}, {1280, 720}, {1920, 1080}}) {
    RigOptions o;
    o.width = w;
    o.height = h;
    const auto cams = orthogonal4(o);
    ASSERT_EQ(cams.size(), 4u);
    EXPECT_EQ(cams[0].name, "front");
    EXPECT_EQ(cams[1].name, "left");
    EXPECT_EQ(cams[2].name, "back");
    EXPECT_EQ(cams[3].name, "right");
    EXPECT_GT(cams[0].centre().z(), 3.9);
    EXPECT_GT(cams[1].centre().x(), 3.9);  // on the person's left (+X)
    EXPECT_LT(cams[2].centre().z(), -3.9);
    EXPECT_LT(cams[3].centre().x(), -3.9);
    EXPECT_NEAR(cams[0].viewDirection().z(), -1.0, 1e-12);
    EXPECT_NEAR(cams[1].viewDirection().x(), -1.0, 1e-12);
    for (const auto& c : cams) {
      ASSERT_TRUE(c.validate().isOk()) << c.validate().toString();
      EXPECT_EQ(c.width, w);
      // Head top (1.9 m) and feet are in the image and span most of its height.
      const auto top = c.project({0, 1.9, 0}), feet = c.project({0, 0, 0});
      EXPECT_TRUE(c.inImage(top.pixel));
      EXPECT_TRUE(c.inImage(feet.pixel));
      EXPECT_GT(feet.pixel.y() - top.pixel.y(), 0.75 * h);
      EXPECT_LT(top.pixel.y(), feet.pixel.y());  // image +y is down
    }
    // Front view: the person's left hand (+X, arms out 0.95 m) is on the image right, in view.
    const auto lhand = cams[0].project({0.95, 1.4, 0});
    EXPECT_GT(lhand.pixel.x(), (w - 1) / 2.0);
    EXPECT_TRUE(cams[0].inImage(lhand.pixel));
    EXPECT_TRUE(cams[0].inImage(cams[0].project({-0.95, 1.4, 0}).pixel));
  }
}

TEST(Rigs, RingSpacing) {
  const auto cams = ring(6);
  ASSERT_EQ(cams.size(), 6u);
  EXPECT_EQ(cams[5].name, "cam05");
  for (size_t i = 0; i < cams.size(); ++i) {
    const Eigen::Vector3d c = cams[i].centre();
    EXPECT_NEAR(std::hypot(c.x(), c.z()), 4.0, 1e-12);
    const double a = std::atan2(c.x(), c.z());
    const double expect = std::remainder(2 * M_PI * static_cast<double>(i) / 6, 2 * M_PI);
    EXPECT_NEAR(std::remainder(a - expect, 2 * M_PI), 0.0, 1e-12);
    EXPECT_TRUE(cams[i].validate().isOk());
  }
}

TEST(Calibration, WriteReadRoundTripIsExact) {
  const std::string dir = tempDir("roundtrip");
  RigOptions o;
  o.width = 1920;
  o.height = 1080;
  std::vector<Camera> cams = orthogonal4(o);
  cams.push_back(distortedCamera());
  cams.back().R = Eigen::AngleAxisd(0.123456789012345, Eigen::Vector3d(0.3, -0.5, 0.8).normalized())
                      .toRotationMatrix();
  cams.back().t << 0.1 / 3.0, -1e-17, 12345.678901234567;
  const std::string path = dir + "/calibration.yaml";
  ASSERT_TRUE(writeCalibration(path, cams).isOk());
  auto back = readCalibration(path);
  ASSERT_TRUE(back.isOk()) << back.status().toString();
  ASSERT_EQ(back->size(), cams.size());
  for (size_t i = 0; i < cams.size(); ++i) {
    const Camera& a = cams[i];
    const Camera& b = (*back)[i];
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.width, b.width);
    EXPECT_EQ(a.height, b.height);
    EXPECT_EQ(a.K, b.K);
    EXPECT_EQ(a.dist.size(), b.dist.size());
    if (a.dist.size() == b.dist.size()) {
      EXPECT_EQ(a.dist, b.dist);
    }
    EXPECT_EQ(a.R, b.R);
    EXPECT_EQ(a.t, b.t);
  }
  // Writing what was read gives the same text.
  ASSERT_TRUE(writeCalibration(dir + "/again.yaml", *back).isOk());
  EXPECT_EQ(*calibrationToString(cams), *calibrationToString(*back));
}

// Writes an EasyMocap pair the way EasyMocap's own writer lays it out (CRLF, %YAML:1.0).
void writeEasyMocapPair(const std::string& dir, const std::string& rotationStyle) {
  std::string intri = "%YAML:1.0\r\n---\r\nnames:\r\n  - \"01\"\r\n  - \"02\"\r\n";
  std::string extri = intri;
  for (const char* n : {"01", "02"}) {
    const std::string name = n;
    intri += "K_" + name +
             ": !!opencv-matrix\r\n  rows: 3\r\n  cols: 3\r\n  dt: d\r\n  data: [1000.5, 0.0, "
             "959.5, 0.0, 1001.0, 539.5, 0.0, 0.0, 1.0]\r\n";
    intri += "dist_" + name +
             ": !!opencv-matrix\r\n  rows: 1\r\n  cols: 5\r\n  dt: d\r\n  data: [-0.1, 0.01, "
             "0.0, 0.0, 0.0]\r\n";
    if (name == "01") intri += "H_01: 1080\r\nW_01: 1920\r\n";
    const double angle = name == "01" ? 0.5 : -1.0;
    if (rotationStyle == "R") {
      extri += "R_" + name +
               ": !!opencv-matrix\r\n  rows: 3\r\n  cols: 1\r\n  dt: d\r\n  data: [0.0, " +
               std::to_string(angle) + ", 0.0]\r\n";
    } else {
      const Eigen::Matrix3d R =
          Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
      char buf[512];
      std::snprintf(
          buf, sizeof buf,
          "Rot_%s: !!opencv-matrix\r\n  rows: 3\r\n  cols: 3\r\n  dt: d\r\n  data: [%.17g, "
          "%.17g, %.17g, %.17g, %.17g, %.17g, %.17g, %.17g, %.17g]\r\n",
          n, R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2));
      extri += buf;
    }
    extri +=
        "T_" + name +
        ": !!opencv-matrix\r\n  rows: 3\r\n  cols: 1\r\n  dt: d\r\n  data: [0.1, -0.9, 4.0]\r\n";
  }
  writeText(dir + "/intri.yml", intri);
  writeText(dir + "/extri.yml", extri);
}

TEST(Calibration, ReadsEasyMocapPair) {
  for (const std::string style : {"R", "Rot"}) {
    const std::string dir = tempDir("easymocap_" + style);
    writeEasyMocapPair(dir, style);
    EasyMocapOptions opts;
    auto cams = readEasyMocap(dir + "/intri.yml", dir + "/extri.yml", opts);
    ASSERT_TRUE(cams.isOk()) << cams.status().toString();
    ASSERT_EQ(cams->size(), 2u);
    const Camera& a = (*cams)[0];
    EXPECT_EQ(a.name, "01");
    EXPECT_EQ(a.width, 1920);
    EXPECT_EQ(a.height, 1080);
    EXPECT_EQ(a.K(0, 0), 1000.5);
    EXPECT_EQ(a.K(1, 2), 539.5);
    ASSERT_EQ(a.dist.size(), 5);
    EXPECT_EQ(a.dist[0], -0.1);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()).toRotationMatrix();
    EXPECT_LT((a.R - R).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_EQ(a.t, Eigen::Vector3d(0.1, -0.9, 4.0));
    // Camera "02" has no H_/W_: the size is estimated from the principal point.
    EXPECT_EQ((*cams)[1].width, 1919);
    EXPECT_EQ((*cams)[1].height, 1079);
    opts.width = 1920;
    opts.height = 1080;
    auto withSize = readEasyMocap(dir + "/intri.yml", dir + "/extri.yml", opts);
    ASSERT_TRUE(withSize.isOk());
    EXPECT_EQ((*withSize)[1].width, 1920);
  }
}

TEST(Calibration, EasyMocapWriteReadRoundTrip) {
  const std::string dir = tempDir("easymocap_roundtrip");
  std::vector<Camera> cams = orthogonal4();
  cams.push_back(distortedCamera());
  cams.back().name = "01";  // looks like a number: must stay a string
  ASSERT_TRUE(writeEasyMocap(dir + "/intri.yml", dir + "/extri.yml", cams).isOk());
  auto back = readEasyMocap(dir + "/intri.yml", dir + "/extri.yml");
  ASSERT_TRUE(back.isOk()) << back.status().toString();
  ASSERT_EQ(back->size(), cams.size());
  for (size_t i = 0; i < cams.size(); ++i) {
    EXPECT_EQ((*back)[i].name, cams[i].name);
    EXPECT_EQ((*back)[i].width, cams[i].width);
    EXPECT_EQ((*back)[i].K, cams[i].K);
    EXPECT_EQ((*back)[i].R, cams[i].R);  // Rot_ is read, exactly
    EXPECT_EQ((*back)[i].t, cams[i].t);
  }
}

// A valid one-camera modelcap file whose parts can be swapped out.
std::string calibText(const std::string& name, const std::string& K, const std::string& R,
                      const std::string& t, const std::string& extra = "",
                      const std::string& width = "640") {
  auto mat = [](int r, int c, const std::string& data) {
    return "!!opencv-matrix\n         rows: " + std::to_string(r) +
           "\n         cols: " + std::to_string(c) + "\n         dt: d\n         data: [" + data +
           "]\n";
  };
  const int kr = K == "3x4" ? 3 : 3, kc = K == "3x4" ? 4 : 3;
  const std::string kdata = K == "3x4"    ? "500,0,320,0, 0,500,240,0, 0,0,1,0"
                            : K == "negf" ? "-500,0,320, 0,500,240, 0,0,1"
                                          : "500,0,320, 0,500,240, 0,0,1";
  std::string s = "%YAML:1.0\n---\nformat: modelcap-calibration\nversion: 1\ncameras:\n";
  s += "   -\n      name: " + name + "\n";
  if (width != "none") s += "      image_width: " + width + "\n";
  s += "      image_height: 480\n";
  if (K != "none") s += "      K: " + mat(kr, kc, kdata);
  if (R != "none") {
    s += "      R: " + mat(3, 3, R == "scaled" ? "2,0,0, 0,1,0, 0,0,1" : "1,0,0, 0,1,0, 0,0,1");
  }
  if (t != "none") s += "      t: " + (t == "2x1" ? mat(2, 1, "0,0") : mat(3, 1, "0,0,4"));
  s += extra;
  return s;
}

struct BadCase {
  std::string label;
  std::string text;  // empty = no file at all
  std::string expectInMessage;
};

TEST(Calibration, MalformedFilesNameFileAndKey) {
  const std::string dir = tempDir("malformed");
  const std::string good = calibText("front", "ok", "ok", "ok");
  {
    const std::string p = dir + "/good.yaml";
    writeText(p, good);
    auto r = readCalibration(p);
    ASSERT_TRUE(r.isOk()) << r.status().toString();
  }
  const std::string dup =
      good + "   -\n      name: front\n      image_width: 640\n      image_height: 480\n";
  const std::vector<BadCase> cases = {
      {"missing_file", "", "no such calibration file"},
      {"missing_K", calibText("front", "none", "ok", "ok"), "key 'K': missing"},
      {"missing_t", calibText("front", "ok", "ok", "none"), "key 't': missing"},
      {"missing_width", calibText("front", "ok", "ok", "ok", "", "none"),
       "key 'image_width': missing"},
      {"width_not_int", calibText("front", "ok", "ok", "ok", "", "abc"),
       "key 'image_width': not an integer"},
      {"K_3x4", calibText("front", "3x4", "ok", "ok"), "key 'K': expected a 3x3 matrix, got 3x4"},
      {"t_2x1", calibText("front", "ok", "ok", "2x1"), "key 't': expected a 3x1 vector, got 2x1"},
      {"R_not_rotation", calibText("front", "ok", "scaled", "ok"), "key 'R': not a rotation"},
      {"negative_focal", calibText("front", "negf", "ok", "ok"),
       "key 'K': focal lengths must be positive"},
      {"duplicate_names", dup, "duplicate camera name 'front'"},
      {"bad_dist",
       calibText("front", "ok", "ok", "ok",
                 "      dist: !!opencv-matrix\n         rows: 1\n         cols: 3\n         dt: "
                 "d\n         data: [0,0,0]\n"),
       "distortion has 3 coefficients"},
      {"no_cameras", "%YAML:1.0\n---\nformat: modelcap-calibration\n", "key 'cameras': missing"},
      {"not_yaml", "%YAML:1.0\n---\ncameras: [ {\n", "not a valid OpenCV YAML"},
  };
  for (const auto& c : cases) {
    const std::string path = dir + "/" + c.label + ".yaml";
    if (!c.text.empty()) writeText(path, c.text);
    auto r = readCalibration(path);
    ASSERT_FALSE(r.isOk()) << c.label;
    const std::string msg = r.status().message();
    EXPECT_NE(msg.find(path), std::string::npos) << c.label << ": " << msg;
    EXPECT_NE(msg.find(c.expectInMessage), std::string::npos) << c.label << ": " << msg;
  }
}

TEST(Calibration, MalformedEasyMocap) {
  const std::string dir = tempDir("malformed_easymocap");
  writeEasyMocapPair(dir, "Rot");
  const std::string intri = dir + "/intri.yml", extri = dir + "/extri.yml";
  auto readText = [](const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const std::string intriText = readText(intri), extriText = readText(extri);
  auto replaced = [](std::string s, const std::string& from, const std::string& to) {
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) s.replace(at, from.size(), to);
    return s;
  };
  struct Case {
    std::string label, intriText, extriText, file, expect;
  };
  const std::vector<Case> cases = {
      {"no_names", replaced(intriText, "names:", "nomes:"), extriText, "intri",
       "key 'names': missing"},
      {"dup_names", replaced(intriText, "\"02\"", "\"01\""), extriText, "intri",
       "duplicate camera name '01'"},
      {"no_K", replaced(intriText, "K_02", "X_02"), extriText, "intri", "key 'K_02': missing"},
      {"K_size", replaced(intriText, "rows: 3\r\n  cols: 3", "rows: 1\r\n  cols: 9"), extriText,
       "intri", "key 'K_01': expected a 3x3 matrix, got 1x9"},
      {"neg_f", replaced(intriText, "[1000.5", "[-1000.5"), extriText, "intri",
       "key 'K_01': focal lengths must be positive"},
      {"no_R", intriText, replaced(extriText, "Rot_02", "Rox_02"), "extri",
       "keys 'Rot_02' and 'R_02': missing"},
      {"bad_R", intriText, replaced(extriText, "data: [0.8", "data: [1.8"), "extri",
       "key 'Rot_01': not a rotation"},
      {"no_T", intriText, replaced(extriText, "T_01", "U_01"), "extri", "key 'T_01': missing"},
  };
  for (const auto& c : cases) {
    const std::string sub = tempDir("malformed_easymocap_" + c.label);
    writeText(sub + "/intri.yml", c.intriText);
    writeText(sub + "/extri.yml", c.extriText);
    auto r = readEasyMocap(sub + "/intri.yml", sub + "/extri.yml");
    ASSERT_FALSE(r.isOk()) << c.label;
    const std::string msg = r.status().message();
    EXPECT_NE(msg.find(sub + "/" + c.file + ".yml"), std::string::npos) << c.label << ": " << msg;
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.label << ": " << msg;
  }
  auto missing = readEasyMocap(dir + "/nope.yml", extri);
  ASSERT_FALSE(missing.isOk());
  EXPECT_NE(missing.status().message().find("nope.yml"), std::string::npos);
}

TEST(Calibration, WriteRejectsInvalidCameras) {
  const std::string dir = tempDir("write_invalid");
  auto cams = orthogonal4();
  cams[1].name = "front";
  Status st = writeCalibration(dir + "/c.yaml", cams);
  EXPECT_FALSE(st.isOk());
  EXPECT_NE(st.message().find("duplicate"), std::string::npos);
  cams = orthogonal4();
  cams[2].R(0, 0) = 3;
  st = writeCalibration(dir + "/c.yaml", cams);
  EXPECT_NE(st.message().find("not a rotation"), std::string::npos) << st.message();
}

}  // namespace
}  // namespace modelcap
