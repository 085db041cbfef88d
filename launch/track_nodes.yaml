# The capture pipeline to the person's motion, without its camera: /camera/<view>/image and
# the latched /camera/<view>/calibration -> segmenter -> feature-detector -> avatar-builder
# (launch/avatar_nodes.yaml) -> latched /avatar, and the tracker, which follows the person from
# the avatar's capture pose through every frame set's silhouettes and publishes /pose. The
# golden test in tests/tracker_node runs it under bag replay of the arm raise:
#
#   modelcap bag replay launch/track_nodes.yaml bags/studio_arm_raise.mcap \
#       --play /camera/front/image,... (each view's image and calibration; the bag's
#       /groundtruth topics have no subscriber here) --record /pose --out /tmp/poses.mcap
#   modelcap export avatar.binpb --motion /tmp/poses.mcap --out tracked.glb
args:
  - name: views
    default: "front,left,back,right"
    description: camera views, comma separated
  - name: dofs
    default: "paper21"
    description: degrees of freedom tracked (paper21 or full)
  - name: texture_size
    default: "512"
    description: the avatar's atlas, texels (power of two)
  - name: refine
    default: "true"
    description: move the avatar's surface until it fits every silhouette
nodes:
  # Downstream first, so each node is subscribed before its input starts flowing.
  - executable: modelcap-tracker
    name: tracker
    parameters:
      views: $(arg views)
      dofs: $(arg dofs)
include:
  - file: avatar_nodes.yaml
    args: {views: $(arg views), texture_size: $(arg texture_size), refine: $(arg refine)}
