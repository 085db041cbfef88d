// Deterministic CPU z-buffer rasterizer for the synthetic studio and for model images
// (the paper's I_j^M): mesh + Camera -> colour, mask, part labels and depth.
//
// Method: vertices are projected with the ideal pinhole model (eq. 1); triangles are clipped
// against the near plane (and a +-2^19 px guard band) in camera space, then scan-converted
// with exact 24.8 fixed-point edge functions, sampling at pixel centres (OpenCV convention:
// pixel (c, r) is centred at (c, r)) with the top-left fill rule, so a shared edge is drawn
// exactly once. Visibility is a float 1/z buffer (ties: the earlier triangle wins); shading
// is deferred to the visible pixels, with perspective-correct interpolation of normals, UVs
// and colours, bilinear texture sampling and Lambert + ambient light.
// Same inputs give the same bytes on every run: no threads, no uninitialised reads, one fixed
// order of float operations.
//
// Distortion: when the camera has non-zero distortion, the view is rendered undistorted
// into a canvas large enough to hold the whole distorted frame, then warped with the
// camera's distortion (colour bilinear; mask, labels and depth nearest-neighbour, so they
// stay exact values of the geometry, to within half a canvas pixel at edges).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string_view>
#include <vector>

#include "modelcap/camera/camera.hpp"
#include "modelcap/core/status.hpp"

namespace modelcap {

// A triangle mesh in world coordinates (metres, +Y up).
struct RenderMesh {
  std::vector<Eigen::Vector3f> positions;
  std::vector<Eigen::Vector3i> triangles;  // vertex indices, counter-clockwise seen from outside
  std::vector<Eigen::Vector3f> normals;    // per vertex (unit); empty = computed, area-weighted
  // Per-vertex texture coordinates: (0,0) is the top-left corner of the texture image,
  // (1,1) the bottom-right (v points down the rows, as in glTF).
  std::vector<Eigen::Vector2f> uvs;
  std::vector<cv::Mat> textures;  // CV_8UC3 BGR albedo maps
  // Per triangle: index into `textures`, -1 = untextured. Empty = texture 0 for every
  // triangle when there is a texture and UVs.
  std::vector<int16_t> triangleTexture;
  std::vector<cv::Vec3b> vertexColours;  // per vertex BGR albedo (untextured triangles)
  // Part ids for the label image (1..255; 0 is the background). Per triangle wins over per
  // vertex; with per-vertex labels a pixel takes the label of the triangle corner nearest to
  // it (largest barycentric weight). Neither: label 1 everywhere.
  std::vector<uint8_t> triangleLabels;
  std::vector<uint8_t> vertexLabels;

  // Checks sizes, index ranges and texture types; the message names the offending field.
  Status validate() const;
};

// Area-weighted vertex normals of a mesh (unit; zero for unused vertices).
std::vector<Eigen::Vector3f> computeVertexNormals(const RenderMesh& mesh);

// Studio realism applied to the colour image only; the mask, labels and depth are computed
// before and stay the exact geometric truth. All effects are deterministic given `seed` and
// the camera name.
struct RealismOptions {
  uint64_t seed = 0;
  double noiseSigma = 0.0;            // Gaussian sensor noise, grey levels (0..255 scale)
  double unevenBackdrop = 0.0;        // relative brightness swing of the blue screen (0.1 = +-10%)
  double spillStrength = 0.0;         // 0..1: blend of the backdrop colour into the subject's rim
  double spillWidthPx = 3.0;          // 1/e width of the spill inside the silhouette, pixels
  double contactShadow = 0.0;         // 0..1: darkening of the floor right under the feet
  double contactShadowRadius = 0.15;  // metres: softness of that shadow
  double floorY = 0.0;                // floor height, metres (the backdrop covers the floor)
  bool blur = false;                  // 3x3 Gaussian lens blur

  bool enabled() const;
  Status validate() const;
  static RealismOptions clean();                    // none of the above
  static RealismOptions studio(uint64_t seed = 0);  // a good real studio
  static RealismOptions harsh(uint64_t seed = 0);   // a bad day: strong noise, spill, blotches
  // "clean", "studio" or "harsh".
  static Result<RealismOptions> preset(std::string_view name, uint64_t seed = 0);
};

enum class TextureWrap { kClamp, kRepeat };

struct RenderOptions {
  cv::Vec3b background{190, 80, 30};       // blue screen, BGR
  cv::Vec3b defaultAlbedo{170, 170, 170};  // BGR, for triangles without texture or colours
  // Direction towards the light. In the camera frame (a light beside each camera, so every
  // view is lit alike) when lightInCameraFrame, else in the world frame. Normalised on use.
  Eigen::Vector3f lightDirection{0.3f, -0.5f, -1.0f};
  bool lightInCameraFrame = true;
  float ambient = 0.35f;
  float diffuse = 0.65f;
  bool cullBackFaces = true;  // skip triangles seen from behind (closed meshes)
  double nearPlane = 0.01;    // metres
  TextureWrap wrap = TextureWrap::kClamp;
  RealismOptions realism;  // default: clean
  // false: the geometry alone (mask, labels, depth; colour is the background, no realism):
  // what a tracker compares, at a fraction of the cost.
  bool shade = true;

  Status validate() const;
};

// One rendered view; every image has the camera's size.
struct RenderOutput {
  cv::Mat colour;  // CV_8UC3 BGR, with realism effects
  cv::Mat mask;    // CV_8U, 255 where the subject covers the pixel centre, else 0
  cv::Mat labels;  // CV_8U part id, 0 = background
  cv::Mat depth;   // CV_32F camera z (distance along the optical axis), metres, 0 = background
};

// Holds the scratch buffers (z-buffer, primitives, distortion maps) so repeated renders
// allocate nothing. Not thread-safe: one Renderer per thread.
class Renderer {
 public:
  Renderer();
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Renders `mesh` seen by `camera` into `out` (its Mats are reused when they already have
  // the right size and type).
  Status render(const RenderMesh& mesh, const Camera& camera, const RenderOptions& options,
                RenderOutput* out);

  struct Stats {
    int primitives = 0;     // triangles scan-converted (after culling and clipping)
    int clipped = 0;        // triangles that needed clipping
    int coveredPixels = 0;  // pixels with a visible surface
  };
  const Stats& lastStats() const { return stats_; }

 private:
  struct Impl;
  Impl* impl_;
  Stats stats_;
};

// One-shot convenience around Renderer.
Result<RenderOutput> renderView(const RenderMesh& mesh, const Camera& camera,
                                const RenderOptions& options = {});

}  // namespace modelcap
