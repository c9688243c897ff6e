// The interior-point SDP solver of sos/sdp.h compiled once for the NPnP Lasserre baseline
// (sos/lasserre.cc): SdpSolver<15, 66, 5>. sdp.h declares this instantiation extern, so no
// other file compiles the solver's loop again.
#include "sos/sdp.h"

namespace sospnp::detail {

template class SdpSolver<15, 66, 5>;

}  // namespace sospnp::detail
