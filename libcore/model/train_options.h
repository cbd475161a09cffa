#pragma once
// The options of `train` (one run folder's training_options.json) and the training profiles.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/fileio.h"
#include "base/options.h"

namespace gh::model {

// Every option of a run, the rows of model/train_options.def.
struct TrainOptions {
#define GH_OPTIONS_DEF "model/train_options.def"
#include "base/option_fields.h"
  void Check() const;  // OptionError naming the field
};
GH_OPTION_JSON(TrainOptions)

// Finds the config file of a training profile: `name` itself when it is a file, else
// <dir>/train/<name>.json for dir in $GH_CONFIG_DIR, then configs/ and share/3dgh/configs/ in the
// ancestors of the executable's folder and of the working directory. OptionError when not found.
std::string FindTrainProfile(const std::string& name);

}  // namespace gh::model
