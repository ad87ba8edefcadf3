#include "flowanything/estimation/cv_flow.h"

#include "flowanything/io/image_codec.h"
#include "flowanything/util/plugin.h"

namespace fa {

const CvFlowPluginApi* CvFlowPlugin(std::string* why) {
  return OpenPluginTable<CvFlowPluginApi>(kCvCodecsPluginFile, "fa_cv_flow_api", kCvFlowPluginVersion, why);
}

}  // namespace fa
