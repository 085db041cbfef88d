# modelcap_body: the H-Anim skeleton, twist kinematics, poses and motion (BVH, procedural).
modelcap_library(NAME modelcap_body
  SOURCES src/se3.cpp src/skeleton.cpp src/kinematics.cpp src/bvh.cpp src/motion.cpp
    src/mesh.cpp src/generic_model.cpp src/subject.cpp
  DEPS modelcap_core Eigen3::Eigen opencv_core opencv_imgproc opencv_imgcodecs)
