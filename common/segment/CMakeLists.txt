# modelcap_segment: chroma-key / clean-plate silhouettes and the 8-connected border chain
# (paper sections 2.2-2.3).
modelcap_library(NAME modelcap_segment
  SOURCES src/segmenter.cpp src/chain.cpp src/key_colour.cpp
  DEPS modelcap_core opencv_core opencv_imgproc)
