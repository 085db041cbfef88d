# The segment pipeline without its camera: /camera/<view>/image and the latched
# /camera/<view>/calibration -> segmenter -> /silhouette/<view> -> feature-detector ->
# /features/<view>; the feature-detector takes /camera/<view>/image too (the side views' near
# arm outline). launch/segment.yaml adds the camera; bag replays (the golden test in
# tests/feature_detector_node, `make demo`) play the camera topics from a bag into it:
#
#   modelcap bag replay launch/segment_nodes.yaml bags/studio_still.mcap \
#       --record /silhouette/front /features/front --out /tmp/segment.mcap
args:
  - name: views
    default: "front,left,back,right"
    description: camera views, comma separated
nodes:
  # Downstream first, so each node is subscribed before its input starts flowing.
  - executable: modelcap-feature-detector
    name: feature_detector
    parameters:
      views: $(arg views)
  - executable: modelcap-segmenter
    name: segmenter
    parameters:
      views: $(arg views)
