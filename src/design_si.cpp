// TEMPORARY: replaced by the SI solver in this same session.
#include "settle/design.hpp"
#include "settle/error.hpp"
namespace settle {
Shaper si(const SiSpec&) {
  throw NoResult("si: solver not built yet");
}
}  // namespace settle
