#include "modelcap/camera/calibration_io.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>
#include <set>

#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {
namespace {

constexpr const char* kFormat = "modelcap-calibration";

cv::Mat toMat(const Eigen::MatrixXd& m) {
  cv::Mat out(static_cast<int>(m.rows()), static_cast<int>(m.cols()), CV_64F);
  for (int r = 0; r < out.rows; ++r)
    for (int c = 0; c < out.cols; ++c) out.at<double>(r, c) = m(r, c);
  return out;
}

// Reads a matrix node: an !!opencv-matrix or a flat sequence of numbers (read as 1xN).
Result<Eigen::MatrixXd> readMatrix(const cv::FileNode& node, const std::string& where) {
  if (node.empty() || node.isNone()) return notFound(str(where, ": missing"));
  Eigen::MatrixXd out;
  try {
    if (node.isSeq()) {
      out.resize(1, static_cast<Eigen::Index>(node.size()));
      int i = 0;
      for (const auto& e : node) {
        if (!e.isReal() && !e.isInt()) return invalidArgument(str(where, ": non-numeric entry"));
        out(0, i++) = static_cast<double>(e);
      }
      return out;
    }
    if (!node.isMap()) return invalidArgument(str(where, ": not a matrix"));
    cv::Mat m;
    node >> m;
    if (m.empty() && !(node["rows"].isInt() && node["cols"].isInt())) {
      return invalidArgument(str(where, ": not an opencv-matrix"));
    }
    if (m.channels() != 1) return invalidArgument(str(where, ": matrix has several channels"));
    m.convertTo(m, CV_64F);
    out.resize(m.rows, m.cols);
    for (int r = 0; r < m.rows; ++r)
      for (int c = 0; c < m.cols; ++c) out(r, c) = m.at<double>(r, c);
  } catch (const cv::Exception& e) {
    return invalidArgument(str(where, ": unreadable matrix (", e.what(), ")"));
  }
  return out;
}

Result<Eigen::MatrixXd> readSized(const cv::FileNode& node, const std::string& where, int rows,
                                  int cols) {
  auto m = readMatrix(node, where);
  if (!m) return m.status();
  if (m->rows() != rows || m->cols() != cols) {
    return invalidArgument(
        str(where, ": expected a ", rows, "x", cols, " matrix, got ", m->rows(), "x", m->cols()));
  }
  return m;
}

// A vector of n entries, stored as 1xn, nx1 or a flat list.
Result<Eigen::VectorXd> readVector(const cv::FileNode& node, const std::string& where) {
  auto m = readMatrix(node, where);
  if (!m) return m.status();
  if (m->rows() != 1 && m->cols() != 1 && m->size() != 0) {
    return invalidArgument(
        str(where, ": expected a vector, got a ", m->rows(), "x", m->cols(), " matrix"));
  }
  return Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(m->data(), m->size()));
}

Result<int> readInt(const cv::FileNode& node, const std::string& where) {
  if (node.empty() || node.isNone()) return notFound(str(where, ": missing"));
  if (!node.isInt()) return invalidArgument(str(where, ": not an integer"));
  return static_cast<int>(node);
}

Status checkFile(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return notFound(str(path, ": no such calibration file"));
  }
  return Status::ok();
}

// Opens a FileStorage for reading, turning parse errors into a Status.
Status openRead(cv::FileStorage& fs, const std::string& path) {
  MC_RETURN_IF_ERROR(checkFile(path));
  try {
    if (!fs.open(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_YAML)) {
      return invalidArgument(str(path, ": cannot be opened as OpenCV YAML"));
    }
  } catch (const cv::Exception& e) {
    return dataLoss(str(path, ": not a valid OpenCV YAML file (", e.err, ")"));
  }
  return Status::ok();
}

// Validates one camera, prefixing the message with the file and camera.
Status checkCamera(const Camera& cam, const std::string& prefix) {
  Status st = cam.validate();
  if (!st) return {st.code(), str(prefix, ": ", st.message())};
  return Status::ok();
}

Status checkRotation(const Eigen::Matrix3d& R, const std::string& where) {
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = R.determinant();
  if (!R.allFinite() || orth > kRotationTolerance || std::abs(det - 1.0) > kRotationTolerance) {
    return invalidArgument(
        str(where, ": not a rotation matrix (|R^T R - I| = ", orth, ", det = ", det, ")"));
  }
  return Status::ok();
}

Eigen::Matrix3d rodrigues(const Eigen::Vector3d& r) {
  const double a = r.norm();
  if (a < 1e-300) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, r / a).toRotationMatrix();
}

}  // namespace

Status validateCameras(const std::vector<Camera>& cameras) {
  std::set<std::string> names;
  for (size_t i = 0; i < cameras.size(); ++i) {
    const Camera& c = cameras[i];
    if (c.name.find('/') != std::string::npos) {
      return invalidArgument(str("cameras[", i, "]: name '", c.name, "' contains '/'"));
    }
    Status st = c.validate();
    if (!st) return {st.code(), str("cameras[", i, "]: ", st.message())};
    if (!names.insert(c.name).second) {
      return invalidArgument(str("cameras[", i, "]: duplicate camera name '", c.name, "'"));
    }
  }
  return Status::ok();
}

Result<std::string> calibrationToString(const std::vector<Camera>& cameras) {
  MC_RETURN_IF_ERROR(validateCameras(cameras));
  try {
    cv::FileStorage fs(
        ".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    fs << "format" << kFormat;
    fs << "version" << 1;
    fs << "cameras"
       << "[";
    for (const Camera& c : cameras) {
      fs << "{";
      fs << "name" << c.name;
      fs << "image_width" << c.width;
      fs << "image_height" << c.height;
      fs << "K" << toMat(c.K);
      if (c.dist.size() > 0) fs << "dist" << toMat(c.dist.transpose());
      fs << "R" << toMat(c.R);
      fs << "t" << toMat(c.t);
      fs << "}";
    }
    fs << "]";
    return fs.releaseAndGetString();
  } catch (const cv::Exception& e) {
    return internalError(str("cannot format calibration: ", e.what()));
  }
}

Status writeCalibration(const std::string& path, const std::vector<Camera>& cameras) {
  auto text = calibrationToString(cameras);
  if (!text) return {text.status().code(), str(path, ": ", text.status().message())};
  return writeFileAtomic(path, *text);
}

Result<std::vector<Camera>> readCalibration(const std::string& path) {
  cv::FileStorage fs;
  MC_RETURN_IF_ERROR(openRead(fs, path));
  const cv::FileNode format = fs["format"];
  if (!format.empty() && (!format.isString() || format.string() != kFormat)) {
    return invalidArgument(str(path, ": key 'format': expected '", kFormat, "'"));
  }
  const cv::FileNode version = fs["version"];
  if (!version.empty() && (!version.isInt() || static_cast<int>(version) != 1)) {
    return invalidArgument(str(path, ": key 'version': unsupported (expected 1)"));
  }
  const cv::FileNode list = fs["cameras"];
  if (list.empty() || list.isNone()) return notFound(str(path, ": key 'cameras': missing"));
  if (!list.isSeq()) return invalidArgument(str(path, ": key 'cameras': not a list"));
  std::vector<Camera> cams;
  std::set<std::string> names;
  int i = 0;
  for (const auto& node : list) {
    std::string prefix = str(path, ": cameras[", i, "]");
    const cv::FileNode nameNode = node["name"];
    if (!node.isMap()) return invalidArgument(str(prefix, ": not a map"));
    if (nameNode.empty()) return notFound(str(prefix, ": key 'name': missing"));
    if (!nameNode.isString() || nameNode.string().empty()) {
      return invalidArgument(str(prefix, ": key 'name': not a non-empty string"));
    }
    Camera c;
    c.name = nameNode.string();
    prefix = str(prefix, " ('", c.name, "')");
    auto key = [&](const char* k) { return str(prefix, ": key '", k, "'"); };
    if (c.name.find('/') != std::string::npos) {
      return invalidArgument(str(key("name"), ": contains '/'"));
    }
    if (!names.insert(c.name).second) {
      return invalidArgument(str(key("name"), ": duplicate camera name '", c.name, "'"));
    }
    auto w = readInt(node["image_width"], key("image_width"));
    if (!w) return w.status();
    auto h = readInt(node["image_height"], key("image_height"));
    if (!h) return h.status();
    c.width = *w;
    c.height = *h;
    if (c.width <= 0 || c.height <= 0) {
      return invalidArgument(str(prefix, ": image size ", c.width, "x", c.height,
                                 " is not positive (keys 'image_width', 'image_height')"));
    }
    auto K = readSized(node["K"], key("K"), 3, 3);
    if (!K) return K.status();
    c.K = *K;
    if (!(c.K(0, 0) > 0.0) || !(c.K(1, 1) > 0.0)) {
      return invalidArgument(str(key("K"), ": focal lengths must be positive (fu=", c.K(0, 0),
                                 ", fv=", c.K(1, 1), ")"));
    }
    if (!node["dist"].empty()) {
      auto d = readVector(node["dist"], key("dist"));
      if (!d) return d.status();
      c.dist = *d;
    }
    auto R = readSized(node["R"], key("R"), 3, 3);
    if (!R) return R.status();
    c.R = *R;
    MC_RETURN_IF_ERROR(checkRotation(c.R, key("R")));
    auto t = readMatrix(node["t"], key("t"));
    if (!t) return t.status();
    if (t->size() != 3 || (t->rows() != 3 && t->cols() != 3)) {
      return invalidArgument(
          str(key("t"), ": expected a 3x1 vector, got ", t->rows(), "x", t->cols()));
    }
    c.t = Eigen::Map<const Eigen::Vector3d>(t->data());
    MC_RETURN_IF_ERROR(checkCamera(c, prefix));
    cams.push_back(std::move(c));
    ++i;
  }
  if (cams.empty()) return invalidArgument(str(path, ": key 'cameras': the list is empty"));
  return cams;
}

Status writeEasyMocap(const std::string& intriPath, const std::string& extriPath,
                      const std::vector<Camera>& cameras) {
  MC_RETURN_IF_ERROR(validateCameras(cameras));
  std::string intriText, extriText;
  try {
    const int mode =
        cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML;
    cv::FileStorage intri(".yml", mode), extri(".yml", mode);
    for (cv::FileStorage* fs : {&intri, &extri}) {
      *fs << "names"
          << "[";
      for (const Camera& c : cameras) *fs << c.name;
      *fs << "]";
    }
    for (const Camera& c : cameras) {
      intri << "K_" + c.name << toMat(c.K);
      Eigen::VectorXd d = c.dist;
      if (d.size() == 0) d = Eigen::VectorXd::Zero(5);
      intri << "dist_" + c.name << toMat(d.transpose());
      intri << "H_" + c.name << c.height;
      intri << "W_" + c.name << c.width;
      const Eigen::AngleAxisd aa(c.R);
      const Eigen::Vector3d rvec = aa.angle() * aa.axis();
      extri << "R_" + c.name << toMat(rvec);
      extri << "Rot_" + c.name << toMat(c.R);
      extri << "T_" + c.name << toMat(c.t);
    }
    intriText = intri.releaseAndGetString();
    extriText = extri.releaseAndGetString();
  } catch (const cv::Exception& e) {
    return internalError(str("cannot format EasyMocap calibration: ", e.what()));
  }
  MC_RETURN_IF_ERROR(writeFileAtomic(intriPath, intriText));
  return writeFileAtomic(extriPath, extriText);
}

Result<std::vector<Camera>> readEasyMocap(const std::string& intriPath,
                                          const std::string& extriPath,
                                          const EasyMocapOptions& options) {
  cv::FileStorage intri, extri;
  MC_RETURN_IF_ERROR(openRead(intri, intriPath));
  MC_RETURN_IF_ERROR(openRead(extri, extriPath));
  const cv::FileNode namesNode = intri["names"];
  if (namesNode.empty() || namesNode.isNone()) {
    return notFound(str(intriPath, ": key 'names': missing"));
  }
  if (!namesNode.isSeq()) return invalidArgument(str(intriPath, ": key 'names': not a list"));
  std::vector<std::string> names;
  std::set<std::string> seen;
  for (const auto& n : namesNode) {
    std::string name;
    if (n.isString())
      name = n.string();
    else if (n.isInt())
      name = std::to_string(static_cast<int>(n));
    if (name.empty() || name.find('/') != std::string::npos) {
      return invalidArgument(
          str(intriPath, ": key 'names': entry ", names.size(), " is not a usable camera name"));
    }
    if (!seen.insert(name).second) {
      return invalidArgument(str(intriPath, ": key 'names': duplicate camera name '", name, "'"));
    }
    names.push_back(name);
  }
  if (names.empty()) return invalidArgument(str(intriPath, ": key 'names': the list is empty"));

  std::vector<Camera> cams;
  for (const std::string& name : names) {
    Camera c;
    c.name = name;
    auto ikey = [&](const std::string& k) { return str(intriPath, ": key '", k, "'"); };
    auto ekey = [&](const std::string& k) { return str(extriPath, ": key '", k, "'"); };
    auto K = readSized(intri["K_" + name], ikey("K_" + name), 3, 3);
    if (!K) return K.status();
    c.K = *K;
    if (!(c.K(0, 0) > 0.0) || !(c.K(1, 1) > 0.0)) {
      return invalidArgument(str(ikey("K_" + name), ": focal lengths must be positive (fu=",
                                 c.K(0, 0), ", fv=", c.K(1, 1), ")"));
    }
    if (!intri["dist_" + name].empty()) {
      auto d = readVector(intri["dist_" + name], ikey("dist_" + name));
      if (!d) return d.status();
      c.dist = *d;
    }
    const cv::FileNode hNode = intri["H_" + name], wNode = intri["W_" + name];
    if (!hNode.empty() || !wNode.empty()) {
      auto h = readInt(hNode, ikey("H_" + name));
      if (!h) return h.status();
      auto w = readInt(wNode, ikey("W_" + name));
      if (!w) return w.status();
      c.width = *w;
      c.height = *h;
    } else if (options.width > 0 && options.height > 0) {
      c.width = options.width;
      c.height = options.height;
    } else {
      c.width = static_cast<int>(std::lround(2.0 * c.K(0, 2)));
      c.height = static_cast<int>(std::lround(2.0 * c.K(1, 2)));
    }
    if (!extri["Rot_" + name].empty()) {
      auto R = readSized(extri["Rot_" + name], ekey("Rot_" + name), 3, 3);
      if (!R) return R.status();
      c.R = *R;
      MC_RETURN_IF_ERROR(checkRotation(c.R, ekey("Rot_" + name)));
    } else {
      auto R = readMatrix(extri["R_" + name], ekey("R_" + name));
      if (!R) {
        if (R.status().code() == StatusCode::kNotFound) {
          return notFound(str(extriPath, ": keys 'Rot_", name, "' and 'R_", name, "': missing"));
        }
        return R.status();
      }
      if (R->size() == 3 && (R->rows() == 1 || R->cols() == 1)) {
        c.R = rodrigues(Eigen::Map<const Eigen::Vector3d>(R->data()));
      } else if (R->rows() == 3 && R->cols() == 3) {
        c.R = *R;
        MC_RETURN_IF_ERROR(checkRotation(c.R, ekey("R_" + name)));
      } else {
        return invalidArgument(str(ekey("R_" + name), ": expected a 3x1 Rodrigues vector or a ",
                                   "3x3 matrix, got ", R->rows(), "x", R->cols()));
      }
    }
    auto T = readMatrix(extri["T_" + name], ekey("T_" + name));
    if (!T) return T.status();
    if (T->size() != 3 || (T->rows() != 3 && T->cols() != 3)) {
      return invalidArgument(
          str(ekey("T_" + name), ": expected a 3x1 vector, got ", T->rows(), "x", T->cols()));
    }
    c.t = Eigen::Map<const Eigen::Vector3d>(T->data());
    MC_RETURN_IF_ERROR(checkCamera(c, str(intriPath, " + ", extriPath, ": camera '", name, "'")));
    cams.push_back(std::move(c));
  }
  return cams;
}

}  // namespace modelcap
