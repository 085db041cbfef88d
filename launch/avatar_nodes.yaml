# The capture pipeline up to the avatar, without its camera: /camera/<view>/image and the
# latched /camera/<view>/calibration -> segmenter -> /silhouette/<view> -> feature-detector ->
# /features/<view> -> avatar-builder (with the images, for the texture) -> latched /avatar.
# Bag replays (the golden test in tests/avatar_builder_node, `make demo`) play the camera
# topics from a bag into it:
#
#   modelcap bag replay launch/avatar_nodes.yaml bags/studio_still.mcap \
#       --record /avatar --out /tmp/avatar.mcap
args:
  - name: views
    default: "front,left,back,right"
    description: camera views, comma separated
  - name: texture_size
    default: "512"
    description: the avatar's atlas, texels (power of two)
  - name: refine
    default: "true"
    description: move the surface until it fits every silhouette
nodes:
  # Downstream first, so each node is subscribed before its input starts flowing.
  - executable: modelcap-avatar-builder
    name: avatar_builder
    parameters:
      views: $(arg views)
      texture_size: $(arg texture_size)
      refine: $(arg refine)
  - executable: modelcap-feature-detector
    name: feature_detector
    parameters:
      views: $(arg views)
  - executable: modelcap-segmenter
    name: segmenter
    parameters:
      views: $(arg views)
