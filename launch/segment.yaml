# The segment pipeline (paper sections 2.2-2.3): camera -> segmenter -> feature-detector.
#
#   modelcap launch launch/segment.yaml                                  # studio, subject 1, still
#   modelcap launch launch/segment.yaml subject:=4 motion:=arm-raise
#   modelcap launch launch/segment.yaml source:=folder path:=/data/capture views:=front,back \
#       image_subscribers:=2
#
# Topics: /camera/<view>/image and /camera/<view>/calibration (latched), /groundtruth/...
# (studio only), /silhouette/<view>, /features/<view>. Watch them with e.g.
# `modelcap topic echo /features/front --json`; the camera sends its frames once (`loop:=true`
# to keep them coming) and keeps its latched calibrations up until Ctrl-C.
args:
  - name: source
    default: studio
    description: studio (render on the fly) or folder (a capture folder, see path)
  - name: path
    default: ""
    description: the capture folder when source is folder (docs/capture-folder.md)
  - name: views
    default: "front,left,back,right"
    description: camera views, comma separated (folder views as named in its calibration)
  - name: subject
    default: "1"
    description: studio subject seed
  - name: motion
    default: still
    description: studio motion (still, arm-raise, walk, run, jump or a .bvh file)
  - name: realism
    default: clean
    description: studio realism (clean, studio, harsh)
  - name: frames
    default: "0"
    description: frame sets to send (0 = the whole clip / folder)
  - name: rate
    default: "5"
    description: frame sets per second
  - name: loop
    default: "false"
    description: start again after the last frame set
  - name: image_subscribers
    default: "6"
    description: image subscriptions the camera waits for before its first frame (the segmenter's, one per view, and the feature-detector's, one per view that may be a side view - named left or right, or of no role by name - so 8 for views cam0..cam3)
master:
  start: auto
include:
  # feature-detector and segmenter, started before the camera so they are subscribed first.
  - file: segment_nodes.yaml
    args: {views: $(arg views)}
nodes:
  - executable: modelcap-camera
    name: camera
    parameters:
      source: $(arg source)
      path: $(arg path)
      views: $(arg views)
      subject: $(arg subject)
      motion: $(arg motion)
      realism: $(arg realism)
      frames: $(arg frames)
      rate_hz: $(arg rate)
      loop: $(arg loop)
      hold: true
      wait_for_subscribers: $(arg image_subscribers)
