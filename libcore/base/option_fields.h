// The fields and VisitOptions of an options struct from a .def file of GH_OPTION rows
// (base/options.h). Included inside the struct's body, once per struct, after defining
// GH_OPTIONS_DEF as the .def file's include path, which it undefines:
//
//   struct FitHairOptions {
//   #define GH_OPTIONS_DEF "stages/fit_hair.def"
//   #include "base/option_fields.h"
//     void Check() const;
//   };
//   GH_OPTION_JSON(FitHairOptions)
//
// No include guard: it is meant to be included again for every struct. A row other than
// GH_OPTION in the .def (GH_STAGE_DEF, base/stage.h) must be defined by the includer.
#ifndef GH_OPTIONS_DEF
#error "define GH_OPTIONS_DEF (the .def file of GH_OPTION rows) before including option_fields.h"
#endif
#ifndef GH_OPTION_FIELD_
#error "include base/options.h (outside any namespace) before base/option_fields.h"
#endif

#define GH_OPTION GH_OPTION_FIELD_
#include GH_OPTIONS_DEF
#undef GH_OPTION

template <typename Visitor>
void VisitOptions(Visitor&& visitor) {
  VisitOptionsOf(*this, visitor);
}
template <typename Visitor>
void VisitOptions(Visitor&& visitor) const {
  VisitOptionsOf(*this, visitor);
}
// visitor(field, OptionInfo) for every option of `self` (const or not), in declaration order.
template <typename Self, typename Visitor>
static void VisitOptionsOf(Self& self, Visitor& visitor) {
#define GH_OPTION GH_OPTION_VISIT_
#include GH_OPTIONS_DEF
#undef GH_OPTION
}

#undef GH_OPTIONS_DEF
