#include "flowanything/scene/graph_segmentation.h"

#include "flowanything/io/image_codec.h"
#include "flowanything/util/plugin.h"

namespace fa {

const GraphSegmentationPluginApi* GraphSegmentationPlugin(std::string* why) {
  return OpenPluginTable<GraphSegmentationPluginApi>(kCvCodecsPluginFile, "fa_cv_segmentation_api",
                                                     kGraphSegmentationPluginVersion, why);
}

}  // namespace fa
