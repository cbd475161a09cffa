// A stage's options struct and stage struct from the stage's .def file (stages/<stage>.def):
// one row
//   GH_STAGE_DEF(Stage, Result, name, summary)
// then its options, one GH_OPTION(type, name, default, unit, help) row each (base/options.h; a
// group that several stages share is a .def of GH_OPTION rows that the stage's .def #includes).
// A stage's header defines GH_STAGE_FILE as that .def's include path and includes this file in
// the stage's namespace; this declares
//   struct <Stage>Options { the options' fields; VisitOptions; void Check() const; };
//   GH_OPTION_JSON(<Stage>Options)
//   struct <Stage> { GH_STAGE(<Stage>Options, name, summary); static Result Run(const Options&); };
// and undefines GH_STAGE_FILE. No include guard: it is included once per stage header.
#ifndef GH_STAGE_FILE
#error "define GH_STAGE_FILE (the stage's .def file) before including base/stage.h"
#endif
#ifndef GH_STAGE
#error "include base/options.h (outside any namespace) before base/stage.h"
#endif

// The options struct, opened by the GH_STAGE_DEF row; the option rows say nothing here.
#define GH_OPTION(type, name, value, unit, help)
#define GH_STAGE_DEF(Stage, Result, name, summary) struct Stage##Options {
#include GH_STAGE_FILE
#undef GH_OPTION
#undef GH_STAGE_DEF

#define GH_STAGE_DEF(Stage, Result, name, summary)
#define GH_OPTIONS_DEF GH_STAGE_FILE
// The struct opened above ends here.
// clang-format off
#include "base/option_fields.h"
  void Check() const;  // OptionError naming the field
};
// clang-format on
#undef GH_STAGE_DEF

// Its JSON, and the stage.
#define GH_OPTION(type, name, value, unit, help)
#define GH_STAGE_DEF(Stage, Result, name, summary) \
  GH_OPTION_JSON(Stage##Options)                   \
  struct Stage {                                   \
    GH_STAGE(Stage##Options, name, summary);       \
    static Result Run(const Options& options);     \
  };
#include GH_STAGE_FILE
#undef GH_OPTION
#undef GH_STAGE_DEF

#undef GH_STAGE_FILE
