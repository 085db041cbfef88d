// Links every .proto of msgs/ into the modelcap command: the static library would otherwise
// only bring the files something references, and `topic pub` / `topic echo` look types up in
// the built-in descriptor pool before asking the publishers. One type per file is enough.
// A new .proto file in msgs/ gets a line here.
#include "blob.pb.h"
#include "features.pb.h"
#include "graph.pb.h"
#include "groundtruth.pb.h"
#include "header.pb.h"
#include "image.pb.h"
#include "silhouette.pb.h"

namespace modelcap::cli {

int builtInMessageFiles() {
  const google::protobuf::Descriptor* all[] = {
      msgs::Blob::descriptor(),       msgs::BodyFeatures::descriptor(),
      msgs::Envelope::descriptor(),   msgs::GroundTruthPose::descriptor(),
      msgs::Header::descriptor(),     msgs::Image::descriptor(),
      msgs::Silhouette::descriptor(),
  };
  return static_cast<int>(sizeof all / sizeof all[0]);
}

}  // namespace modelcap::cli
