# One capture studio: synthetic camera -> segmenter -> feature detector -> avatar builder,
# tracker and exporter. Run it alone (`modelcap launch launch/examples/studio.yaml`) or
# include it inside a group, as two_studios.yaml does.
args:
  - name: views
    default: "front,left,back,right"
    description: camera views, comma separated
  - name: source
    default: synthetic
    description: synthetic, folder or video
  - name: out_dir
    default: $(env MODELCAP_OUT /tmp/modelcap)
    description: where the exporter writes
master:
  start: auto
nodes:
  - executable: modelcap-camera
    name: camera
    parameters:
      source: $(arg source)
      views: $(arg views)
      fps: 25
    respawn: {delay: 0.5, backoff: 2.0, max_restarts: 5}
  - executable: modelcap-segmenter
    name: segmenter
    parameters:
      views: $(arg views)
  - executable: modelcap-feature-detector
    name: features
  - executable: modelcap-avatar-builder
    name: avatar_builder
  - executable: modelcap-tracker
    name: tracker
  - executable: modelcap-exporter
    name: exporter
    required: true
    parameters:
      out_dir: $(arg out_dir)
      formats: [glb, bvh, wrl]
