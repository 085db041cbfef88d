# The capture pipeline to files, without its camera: /camera/<view>/image and the latched
# /camera/<view>/calibration -> segmenter -> feature-detector -> avatar-builder -> exporter,
# which writes the avatar (walking, by default) as .glb, .wrl, .bvh and .obj into out_dir and
# reports them on /export/written. `make demo` and the golden test in tests/exporter_node run
# it under bag replay:
#
#   modelcap bag replay launch/export_nodes.yaml bags/studio_still.mcap \
#       --record /export/written --out /tmp/export.mcap out_dir:=/tmp/avatar_files
args:
  - name: views
    default: "front,left,back,right"
    description: camera views, comma separated
  - name: out_dir
    default: "build/export"
    description: folder the exporter writes to
  - name: motion
    default: "walk"
    description: the avatar's motion in its files (walk, run, jump, arm-raise, a .bvh file, or "" for the rest pose)
  - name: frames
    default: "50"
    description: frames of the procedural motion
  - name: texture_size
    default: "512"
    description: the avatar's atlas, texels (power of two)
nodes:
  # Downstream first, so each node is subscribed before its input starts flowing.
  - executable: modelcap-exporter
    name: exporter
    parameters:
      out_dir: $(arg out_dir)
      motion: $(arg motion)
      frames: $(arg frames)
  - executable: modelcap-avatar-builder
    name: avatar_builder
    parameters:
      views: $(arg views)
      texture_size: $(arg texture_size)
  - executable: modelcap-feature-detector
    name: feature_detector
    parameters:
      views: $(arg views)
  - executable: modelcap-segmenter
    name: segmenter
    parameters:
      views: $(arg views)
