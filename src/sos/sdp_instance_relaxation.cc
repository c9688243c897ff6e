// The interior-point SDP solver of sos/sdp.h compiled once for Algorithm 1 (sos/relaxation.cc):
// SdpSolver<10, 21, 10>, the image form, and SdpSolver<10, 34, 4>, the moment form. sdp.h
// declares these instantiations extern, so no other file compiles the solver's loop again.
#include "sos/sdp.h"

namespace sospnp::detail {

template class SdpSolver<10, 21, 10>;
template class SdpSolver<10, 34, 4>;

}  // namespace sospnp::detail
