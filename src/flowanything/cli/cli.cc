#include "flowanything/cli/cli.h"

#include <iostream>
#include <new>

#include <opencv2/core.hpp>

#include "flowanything/cli/commands.h"
#include "flowanything/util/error.h"

namespace fa {

std::string FlagForField(const std::string& field) {
  std::string flag = "--" + field;
  for (char& c : flag)
    if (c == '_') c = '-';
  return flag;
}

int RunCli(int argc, char** argv) {
  CLI::App app{"FlowAnything: optical-flow training pairs from single photos (MPI rendering)."};
  app.set_version_flag("--version", FLOWANYTHING_VERSION);
  app.require_subcommand(1);
  auto generate = AddGenerateCommand(app);
  auto bench = AddBenchCommand(app);
  auto eval = AddEvalCommand(app);
  auto viz = AddVizCommand(app);
  auto inspect = AddInspectCommand(app);
  auto merge = AddMergeCommand(app);
  auto flow = AddFlowCommand(app);
  auto realism = AddRealismCommand(app);
  auto inpaint = AddInpaintCommand(app);
  auto plot = AddPlotCommand(app);
  auto train = AddTrainCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const Error& e) {  // a bad value of an enum flag (cli/option_parsing.h AddEnumOption)
    std::cerr << "flowanything: error: " << e.Spelled(FlagForField) << "\n";
    return 1;
  }
  try {
    if (app.got_subcommand("generate")) return generate();
    if (app.got_subcommand("bench")) return bench();
    if (app.got_subcommand("eval")) return eval();
    if (app.got_subcommand("viz")) return viz();
    if (app.got_subcommand("inspect")) return inspect();
    if (app.got_subcommand("merge")) return merge();
    if (app.got_subcommand("flow")) return flow();
    if (app.got_subcommand("realism")) return realism();
    if (app.got_subcommand("inpaint")) return inpaint();
    if (app.got_subcommand("plot")) return plot();
    if (app.got_subcommand("train")) return train();
  } catch (const Error& e) {  // OptionError too: its field is a FieldRef
    std::cerr << "flowanything: error: " << e.Spelled(FlagForField) << "\n";
    return 1;
  } catch (const std::bad_alloc&) {
    std::cerr << "flowanything: error: out of memory (try --max-megapixels or a smaller photo)\n";
    return 1;
  } catch (const cv::Exception& e) {
    if (e.code == cv::Error::StsNoMem) {
      std::cerr << "flowanything: error: out of memory (try --max-megapixels or a smaller photo)\n";
      return 1;
    }
    std::cerr << "flowanything: internal error: " << FirstLine(e.what()) << "\n";
    return 3;
  } catch (const std::exception& e) {
    std::cerr << "flowanything: internal error: " << e.what() << "\n";
    return 3;
  }
  return 0;
}

}  // namespace fa
