# Two views given as a YAML list (not a comma-separated string): the segmenter and the
# feature detector must take [front, left] as the views front and left (LaunchLists test).
nodes:
  - executable: modelcap-feature-detector
    name: feature_detector
    parameters:
      views: [front, left]
      roles: [front:front, left:left]
  - executable: modelcap-segmenter
    name: segmenter
    parameters:
      views: [front, left]
      png_compression: 1
